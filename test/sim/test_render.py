"""Offscreen rendering (OSMesa on the CPU): a frame of the robot, and a short run to GIF/MP4."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from mecanum_description.interfaces import JOINT_STATES
from mecanum_kinematics.ros_convert import qos_profile
from mecanum_sim import MecanumSim
from mecanum_sim.render import record_run, render_frame


def _osmesa_available() -> bool:
    if os.environ.get("MUJOCO_GL") != "osmesa":
        return True  # another backend chosen on purpose: let the test say if it fails
    try:
        import ctypes.util  # noqa: PLC0415

        return ctypes.util.find_library("OSMesa") is not None
    except ImportError:
        return False


pytestmark = pytest.mark.skipif(not _osmesa_available(), reason="libOSMesa not installed")


@pytest.fixture(scope="module")
def sim() -> MecanumSim:
    return MecanumSim.from_config()


def test_a_frame_shows_the_robot_against_the_floor(sim: MecanumSim) -> None:
    sim.reset()
    frame = render_frame(sim, width=160, height=120)
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    # The orange rollers are in the picture (the floor is grey-blue).
    orange = (frame[..., 0] > 180) & (frame[..., 1] > 80) & (frame[..., 2] < 80)
    assert orange.sum() > 50


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_run_is_written_as_a_video_with_a_following_camera(
    sim: MecanumSim, tmp_path: Path, suffix: str
) -> None:
    imageio = pytest.importorskip("imageio.v2", reason="the render extra is not installed")
    sim.reset()
    wheels = sim.geometry.wheel_speeds_from_twist((0.2, 0.0, 0.0))
    path = record_run(
        sim, lambda _t: wheels, 2.0, tmp_path / f"run{suffix}", fps=5, width=96, height=72
    )
    frames = [np.asarray(f)[..., :3] for f in imageio.mimread(path)]
    assert len(frames) == 10
    assert sim.pose.x > 0.3  # the robot drove 0.4 m, about half the camera distance
    # The camera follows: the robot (orange) stays in the same place in the picture.
    centres = []
    for rgb in (frames[0], frames[-1]):
        orange = (rgb[..., 0] > 180) & (rgb[..., 1] > 80) & (rgb[..., 2] < 80)
        assert orange.sum() > 10
        rows, cols = np.nonzero(orange)
        centres.append((rows.mean(), cols.mean()))
    assert np.hypot(*np.subtract(*centres)) < 0.1 * 96


def test_the_node_writes_a_video_of_its_run_on_shutdown(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    imageio = pytest.importorskip("imageio.v2", reason="the render extra is not installed")
    from helpers.ros import ros_harness  # noqa: PLC0415
    from rclpy.parameter import Parameter  # noqa: PLC0415 (ROS only for this one test)
    from sensor_msgs.msg import JointState  # noqa: PLC0415

    from mecanum_sim.sim_node import MecanumSimNode  # noqa: PLC0415

    target = tmp_path / "node_run.gif"
    overrides = [
        Parameter("lockstep", value=True),
        Parameter("render_file", value=str(target)),
        Parameter("render_fps", value=20.0),
        Parameter("render_width", value=64),
        Parameter("render_height", value=48),
    ]
    with ros_harness() as h:
        h.add(MecanumSimNode(context=h.context, parameter_overrides=overrides))
        helper = h.node("responder")
        pub = helper.create_publisher(JointState, "/wheel_commands", 10)
        states: list[JointState] = []

        def answer(msg: JointState) -> None:
            states.append(msg)
            cmd = JointState(name=list(msg.name), velocity=[4.0] * 4)
            cmd.header.stamp = msg.header.stamp
            pub.publish(cmd)

        helper.create_subscription(
            JointState, "/joint_states", answer, qos_profile(JOINT_STATES.qos)
        )
        assert h.spin_until(lambda: len(states) > 50, timeout_s=20.0)
    # Leaving the harness destroyed the node, which wrote the video: 0.5 s at 20 frames/s.
    frames = imageio.mimread(target)
    assert 10 <= len(frames) <= 12
