"""setuptools shim for colcon (``ament_python``): the pyproject install plus the ament layout.

Everything about the Python packages is in ``pyproject.toml``; this file only adds the data files
that make the install prefix a ROS 2 one (ament index markers for ``mecanum`` and its five
packages, ``lib/<package>/<executable>`` launchers for ``ros2 run``, the launch files). The logic
is in ``mecanum_bringup/ament_layout.py`` (standard library only), loaded from its file so that
building needs none of the suite's dependencies. See docs/ros.md.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from setuptools import setup
from setuptools.dist import Distribution

ROOT = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location(
    "mecanum_ament_layout", ROOT / "mecanum_bringup" / "ament_layout.py"
)
assert _spec is not None and _spec.loader is not None
_layout = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_layout)


class LiteralMetadataDistribution(Distribution):
    """A Distribution whose settings are Python literals after the config files are read.

    colcon-python-setup-py (``ament_python`` builds) runs this file up to the config stage, prints
    the distribution's attributes with ``repr`` and reads them back with ``ast.literal_eval``.
    setuptools turns pyproject's ``requires-python`` into a ``SpecifierSet`` object, whose repr
    is no literal (``SyntaxError``: ``colcon build`` fails). The string says the same thing to
    setuptools, pip and the wheel metadata.
    """

    def parse_config_files(self, *args: object, **kwargs: object) -> None:
        """Read setup.cfg/pyproject.toml as setuptools does, then make the settings literals."""
        super().parse_config_files(*args, **kwargs)  # type: ignore[arg-type]
        for holder in (self, self.metadata):
            value = getattr(holder, "python_requires", None)
            if value is not None and not isinstance(value, str):
                holder.python_requires = str(value)


# Generated launchers and markers go to build/ament (git-ignored); tests choose another place.
_generated = Path(os.environ.get("MECANUM_AMENT_GENERATED", "build/ament"))
os.chdir(ROOT)  # setuptools wants data-file paths relative to this directory
setup(
    distclass=LiteralMetadataDistribution,
    data_files=_layout.data_files(ROOT, _generated),
)
