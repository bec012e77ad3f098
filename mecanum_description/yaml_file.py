"""Reading a YAML file of the suite (robot, sweep, measured poses) with one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from mecanum_description.errors import MecanumError


def load_yaml(path: Path, what: str, error: type[MecanumError]) -> Any:
    """The document of a YAML file.

    Args:
        path: The file.
        what: What the file is, for the messages ("robot config", "sweep file").
        error: The error to raise.

    Raises:
        error: The file cannot be read, or is not YAML; the message names the file.
    """
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        msg = f"cannot read {what} {path}: {err}"
        raise error(msg) from err
    except yaml.YAMLError as err:
        msg = f"{what} {path} is not valid YAML: {err}"
        raise error(msg) from err
