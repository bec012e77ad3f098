"""Shared test set-up: every pytest process gets a ROS graph of its own.

Several test runs (and a demo, and the runs of a sweep) may share a machine; DDS would join them
into one graph. Each pytest process leases a ``ROS_DOMAIN_ID`` for its lifetime, from the same
host-wide set of locks as ``mecanum-bringup sweep`` runs (``mecanum_bringup.sweep.domain``), so no
two of them ever share a domain; discovery stays on the machine.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

if "ROS_DOMAIN_ID" not in os.environ:
    from mecanum_bringup.sweep.domain import leased_domain

    _DOMAIN_LEASE = leased_domain()  # held (its lock file open) until this process ends
    _DOMAIN_LEASE.__enter__()
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

# Property tests check behaviour, not speed: on a shared, loaded machine one example may take
# longer than Hypothesis's 200 ms deadline, which would fail a correct test.
settings.register_profile("shared_machine", deadline=None)
settings.load_profile("shared_machine")


@pytest.fixture(scope="session")
def ros_tools(tmp_path_factory):
    """colcon and the ros2 command line (real: test/helpers/ros_tools.py), built once a session."""
    from helpers.ros_tools import build_ros_tools  # noqa: PLC0415

    return build_ros_tools(tmp_path_factory.mktemp("ros-tools"))


@pytest.fixture(scope="session")
def colcon_workspace(ros_tools, tmp_path_factory):
    """A colcon workspace holding a clean copy of the repository, built with ``colcon build``."""
    from helpers.ros_tools import clean_copy  # noqa: PLC0415

    ws = tmp_path_factory.mktemp("ws")
    clean_copy(ws / "src" / "mecanum")
    done = ros_tools.run(["colcon", "build"], cwd=ws)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return ws
