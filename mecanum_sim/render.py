"""Offscreen rendering: one frame, or a whole run to MP4/GIF, with a camera following the robot.

This module sits above :mod:`mecanum_sim.core` (it films a :class:`~mecanum_sim.core.MecanumSim`);
the core does not import it, so the simulator runs where there is no OpenGL. Needs an OpenGL
backend; on a machine without a display use OSMesa (CPU): ``MUJOCO_GL=osmesa
PYOPENGL_PLATFORM=osmesa``. Videos need ``imageio`` (the ``render`` extra; ``imageio-ffmpeg``
for MP4).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_sim.errors import SimError

if TYPE_CHECKING:
    from mecanum_sim.core import MecanumSim


def follow_camera(
    sim: MecanumSim, *, distance_m: float, azimuth_deg: float, elevation_deg: float
) -> mujoco.MjvCamera:
    """A camera that tracks ``base_link`` from a fixed distance and direction (degrees)."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = sim.index.base_body
    camera.distance = distance_m
    camera.azimuth = azimuth_deg
    camera.elevation = elevation_deg
    return camera


def offscreen_renderer(sim: MecanumSim, width: int, height: int) -> mujoco.Renderer:
    """An offscreen renderer for the sim's model, or a :class:`SimError` saying how to get GL."""
    try:
        return mujoco.Renderer(sim.model, height=height, width=width)
    except Exception as err:  # MuJoCo raises several types when no GL context can be made
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        msg = (
            f"cannot create an offscreen renderer (MUJOCO_GL={backend}): {err}; "
            "on a machine without a display set MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa"
        )
        raise SimError(msg) from err


# The names other modules used before these were public.
_follow_camera = follow_camera
_renderer = offscreen_renderer


def render_frame(
    sim: MecanumSim,
    *,
    width: int = 640,
    height: int = 480,
    distance_m: float = 0.65,
    azimuth_deg: float = 135.0,
    elevation_deg: float = -28.0,
) -> NDArray[np.uint8]:
    """One RGB frame of the robot from a camera that looks at ``base_link``.

    Returns:
        The image, shape (height, width, 3), uint8.

    Raises:
        SimError: No OpenGL context can be created.
    """
    with offscreen_renderer(sim, width, height) as renderer:
        camera = follow_camera(
            sim, distance_m=distance_m, azimuth_deg=azimuth_deg, elevation_deg=elevation_deg
        )
        renderer.update_scene(sim.data, camera=camera)
        frame: NDArray[np.uint8] = renderer.render().copy()
    return frame


class FrameRecorder:
    """Collects frames from a following camera while a simulation runs, then writes a video.

    Call :meth:`capture_due` after every step (cheap when no frame is due) and :meth:`write`
    at the end. The file type comes from the suffix: ``.mp4`` (needs imageio-ffmpeg) or
    ``.gif``.

    Args:
        sim: The simulation to film.
        path: Output file.
        fps: Frames per simulated second.
        width: Frame width, px.
        height: Frame height, px.
        distance_m: Camera distance from ``base_link``, m.

    Raises:
        SimError: imageio missing, a bad suffix, or no OpenGL context.
    """

    def __init__(
        self,
        sim: MecanumSim,
        path: str | Path,
        *,
        fps: float = 25.0,
        width: int = 320,
        height: int = 240,
        distance_m: float = 0.8,
    ) -> None:
        try:
            import imageio.v2 as imageio  # noqa: PLC0415 (optional: the render extra)
        except ImportError as err:
            msg = f"writing a video needs imageio (pip install 'mecanum[render]'): {err}"
            raise SimError(msg) from err
        self.path = Path(path)
        if self.path.suffix not in (".gif", ".mp4"):
            msg = f"video file {self.path} must end in .gif or .mp4"
            raise SimError(msg)
        if not fps > 0.0:
            msg = f"fps must be > 0, got {fps!r}"
            raise SimError(msg)
        self._imageio = imageio
        self.sim = sim
        self.frame_s = 1.0 / fps
        self.frames: list[ArrayLike] = []
        self._next_s = sim.time_s
        self._renderer = offscreen_renderer(sim, width, height)
        self._camera = follow_camera(
            sim, distance_m=distance_m, azimuth_deg=135.0, elevation_deg=-30.0
        )

    def capture_due(self) -> bool:
        """Take a frame if one is due at the simulation's current time; True if one was taken."""
        if self.sim.time_s < self._next_s - self.frame_s:  # the simulation was reset
            self._next_s = self.sim.time_s
        if self.sim.time_s + 1e-9 < self._next_s:
            return False
        self._renderer.update_scene(self.sim.data, camera=self._camera)
        self.frames.append(self._renderer.render().copy())
        self._next_s += self.frame_s
        return True

    def write(self) -> Path:
        """Write the frames taken so far and release the renderer.

        Raises:
            SimError: No frame was taken, or the file cannot be written.
        """
        self._renderer.close()
        if not self.frames:
            msg = f"no frame to write to {self.path}"
            raise SimError(msg)
        # GIF frame durations are in milliseconds for imageio's Pillow plugin.
        options: dict[str, Any] = (
            {"fps": 1.0 / self.frame_s}
            if self.path.suffix == ".mp4"
            else {"duration": 1000.0 * self.frame_s, "loop": 0}
        )
        try:
            self._imageio.mimwrite(self.path, self.frames, **options)
        except (OSError, ValueError, RuntimeError) as err:
            msg = f"cannot write the video {self.path}: {err}"
            raise SimError(msg) from err
        return self.path


def record_run(
    sim: MecanumSim,
    command: Callable[[float], ArrayLike],
    seconds: float,
    path: str | Path,
    *,
    fps: int = 25,
    width: int = 320,
    height: int = 240,
    distance_m: float = 0.8,
) -> Path:
    """Simulate ``seconds`` under ``command(t)`` (wheel speeds, rad/s) and write a video.

    The camera follows the robot. The file type comes from the suffix: ``.mp4`` (needs
    imageio-ffmpeg) or ``.gif``.

    Returns:
        The path written.

    Raises:
        SimError: No OpenGL context, imageio missing, or the file cannot be written.
    """
    recorder = FrameRecorder(sim, path, fps=fps, width=width, height=height, distance_m=distance_m)
    frame_s = 1.0 / fps
    for _ in range(max(1, round(seconds / frame_s))):
        sim.step(command(sim.time_s), frame_s)
        recorder.capture_due()
    return recorder.write()
