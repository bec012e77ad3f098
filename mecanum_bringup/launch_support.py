"""What the launch files share: the launch ends with the trajectory tracker; tracker overrides.

``trajectory_tracker`` with ``exit_when_done`` exits 0 when the trajectory is done and 2 when it
aborted (``mecanum_trajectory.tracker_node``). Its exit shuts the whole launch down (every other
node gets SIGINT; ``mecanum_record`` closes its bag), as ``mecanum-bringup`` does. A non-zero
status of the tracker makes ``ros2 launch`` itself end with status 1 (launch turns an error raised
in an event handler into its exit status), so a script or CI sees an aborted run.

Imports ``launch`` (a ROS 2 install's); only the launch files use this module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from launch.actions import RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit

from mecanum_bringup.errors import BringupError

#: Exit statuses of ``trajectory_tracker`` and what they mean.
TRACKER_STATUS = {0: "done", 1: "bad configuration", 2: "aborted"}


class TrackerFailedError(BringupError):
    """The tracker ended with a non-zero status: the launched run did not finish."""


def tracker_end_message(returncode: int | None) -> str | None:
    """None for a finished run, else the reason the launch fails with.

    Args:
        returncode: The tracker's exit status (negative: killed by that signal).
    """
    if returncode == 0:
        return None
    if returncode is None or returncode < 0:
        return f"trajectory_tracker was killed (status {returncode}): the run did not finish"
    meaning = TRACKER_STATUS.get(returncode, "failed")
    return f"trajectory_tracker exited with status {returncode} ({meaning}): the run did not finish"


def end_with(tracker: Any) -> Any:
    """An event handler: when ``tracker`` (a launch_ros ``Node``) exits, shut the launch down.

    Args:
        tracker: The ``trajectory_tracker`` action of the launch description.

    Returns:
        A ``RegisterEventHandler`` action to put into the launch description after it.
    """

    def on_exit(event: Any, _context: Any) -> list[Any]:
        problem = tracker_end_message(event.returncode)
        if problem is not None:
            raise TrackerFailedError(problem)
        return [Shutdown(reason="trajectory done")]

    return RegisterEventHandler(OnProcessExit(target_action=tracker, on_exit=on_exit))


def tracker_overrides(path: str) -> dict[str, Any]:
    """The ``tracker_params`` launch argument: a YAML mapping of extra tracker parameters.

    Args:
        path: The YAML file (``circle_radius: 0.2``, ``peak_speed: 0.1``...); empty: none.

    Returns:
        Parameter name -> value (checked against the tracker's table by the run plan).

    Raises:
        TrackerParamsError: The file is missing, not YAML, or not a mapping of names.
    """
    if not path:
        return {}
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        msg = f"tracker_params {path}: {err}"
        raise TrackerParamsError(msg) from err
    if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
        msg = f"tracker_params {path}: not a mapping of parameter names to values"
        raise TrackerParamsError(msg)
    return data


class TrackerParamsError(BringupError, ValueError):
    """The ``tracker_params`` file of a launch cannot be used."""
