"""Render a recorded run: the true poses and wheel angles of a bag, replayed in MuJoCo.

The replay places the model at each recorded state (``/ground_truth/odom`` for the body,
``/joint_states`` for the wheels) instead of simulating again, so the video shows exactly what
was recorded. Rendering runs offscreen (``MUJOCO_GL=osmesa`` on a machine without a display).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO, cast

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys.stores.ros2_jazzy import sensor_msgs__msg__JointState as JointStateMsg

from mecanum_bringup import bagio
from mecanum_bringup.errors import BagError
from mecanum_bringup.progress import ProgressBar
from mecanum_description.interfaces import GROUND_TRUTH_ODOM, JOINT_STATES
from mecanum_kinematics.odometry import Pose2D
from mecanum_sim.errors import SimError

JOINT_NAMES = ("wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint")


def _wheel_angles(raw: bagio.RawMessages) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Stamps (s) and wheel angles (rad, FL FR RL RR) of the /joint_states messages."""
    store = bagio.typestore()
    times, angles = [], []
    for i in range(len(raw)):
        msg = cast(JointStateMsg, store.deserialize_cdr(raw.message(i), raw.msgtype))
        try:
            angles.append([msg.position[list(msg.name).index(n)] for n in JOINT_NAMES])
        except ValueError:
            continue
        times.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
    return np.asarray(times), np.asarray(angles).reshape(-1, 4)


def render_bag(
    bag: Path,
    config_path: Path | None,
    out: Path,
    *,
    fps: int = 10,
    width: int = 320,
    height: int = 240,
    stream: TextIO = sys.stderr,
) -> Path:
    """Render the run in ``bag`` to ``out`` (MP4; GIF when the suffix says so or without ffmpeg).

    Args:
        bag: A bag with ``/ground_truth/odom`` and ``/joint_states``.
        config_path: Robot YAML of the run (None: the default robot).
        out: Video path.
        fps: Frames per second of recorded time.
        width: Frame width, px.
        height: Frame height, px.
        stream: Where progress goes.

    Returns:
        The path written.

    Raises:
        BagError: The bag lacks the topics.
        SimError: No OpenGL context, or the video cannot be written.
    """
    import mujoco  # noqa: PLC0415 (heavy; rendering is optional)

    from mecanum_sim import MecanumSim  # noqa: PLC0415
    from mecanum_sim.render import follow_camera, offscreen_renderer  # noqa: PLC0415

    try:
        import imageio.v2 as imageio  # noqa: PLC0415 (the render extra)
    except ImportError as err:
        msg = f"rendering needs imageio (pip install 'mecanum[render]'): {err}"
        raise SimError(msg) from err
    with bagio.open_bag(bag) as reader:
        topics = bagio.list_topics(reader)
        for topic in (GROUND_TRUTH_ODOM.absolute, JOINT_STATES.absolute):
            if topic not in topics:
                msg = f"{bag}: no {topic} to render"
                raise BagError(msg)
        odom = bagio.decode_odometry(bagio.read_raw(reader, GROUND_TRUTH_ODOM.absolute))
        joint_t, joint_q = _wheel_angles(bagio.read_raw(reader, JOINT_STATES.absolute))
    t = odom.stamp_ns * 1e-9
    yaw = np.unwrap(odom.yaw_rad)
    frame_times = np.arange(t[0], t[-1], 1.0 / fps)
    sim = MecanumSim.from_config(config_path)
    camera = follow_camera(sim, distance_m=0.9, azimuth_deg=135.0, elevation_deg=-35.0)
    frames = []
    progress = ProgressBar(
        stream, float(frame_times[-1] - frame_times[0]) if len(frame_times) else 0.0
    )
    with offscreen_renderer(sim, width, height) as renderer:
        for ft in frame_times:
            x = float(np.interp(ft, t, odom.position[:, 0]))
            y = float(np.interp(ft, t, odom.position[:, 1]))
            sim.reset(Pose2D(x, y, float(np.interp(ft, t, yaw))))
            if len(joint_t):
                q = [np.interp(ft, joint_t, joint_q[:, k]) for k in range(4)]
                sim.data.qpos[sim.index.wheel_qpos] = q
                mujoco.mj_forward(sim.model, sim.data)
            renderer.update_scene(sim.data, camera=camera)
            frames.append(renderer.render().copy())
            progress.update(float(ft - frame_times[0]), "rendering")
    progress.finish(
        float(frame_times[-1] - frame_times[0]) if len(frame_times) else 0.0, "rendered"
    )
    return _write_video(imageio, frames, out, fps)


def _write_video(imageio: object, frames: list[NDArray[np.uint8]], out: Path, fps: int) -> Path:
    write = getattr(imageio, "mimwrite")  # noqa: B009 (imageio has no type stubs)
    if out.suffix == ".mp4":
        try:
            write(out, frames, fps=fps, macro_block_size=1)
            return out
        except (ImportError, OSError, ValueError, RuntimeError):
            out = out.with_suffix(".gif")  # no ffmpeg: fall back to a GIF
    try:
        write(out, frames, duration=1000.0 / fps, loop=0)
    except (OSError, ValueError, RuntimeError) as err:
        msg = f"cannot write the video {out}: {err}"
        raise SimError(msg) from err
    return out
