"""The pure simulation core: the robot in MuJoCo, stepped by wheel-speed commands.

No rclpy. ``MecanumSim.from_config()`` builds the default robot from
``mecanum_bringup/config/robot.yaml`` and the xacro; ``step`` applies a wheel command for a
duration; properties read the ground truth, the wheel encoders and the IMU.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mecanum_description.realism import PlantDraw
from mecanum_description.robot import DEFAULT_XACRO, RobotConfig, load_robot_config
from mecanum_description.urdf import urdf_text
from mecanum_description.wiring import Wiring
from mecanum_kinematics.geometry import MecanumGeometry
from mecanum_kinematics.odometry import Pose2D
from mecanum_kinematics.urdf import geometry_from_urdf
from mecanum_sim.errors import SimError, SimValueError
from mecanum_sim.model import ModelIndex, apply_plant, build_spec, compile_model, mirror_rollers

FloatArray = NDArray[np.float64]

SETTLE_S = 0.3
"""Time the robot is let settle on its rollers, once, when the model is built, s."""


class ImuReading(NamedTuple):
    """One IMU sample in ``imu_link``.

    Attributes:
        gyro: Angular velocity, rad/s, shape (3,).
        accel: Specific force (gravity included: +9.81 on z at rest), m/s^2, shape (3,).
        orientation: Orientation in the world as a quaternion ``(x, y, z, w)``, shape (4,).
    """

    gyro: FloatArray
    accel: FloatArray
    orientation: FloatArray


def _yaw_of(qw: float, qx: float, qy: float, qz: float) -> float:
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class MecanumSim:
    """A Mecanum robot with passive rollers on a flat floor.

    Args:
        model: The compiled MuJoCo model.
        index: Addresses into the model's state (from :func:`~mecanum_sim.model.compile_model`).
        geometry: The kinematic geometry read from the same URDF.
        config: The robot YAML the model was built from.
        wiring: How the servos are wired to the wheels (default: as configured). Commands
            and wheel readings are in servo order; servo ``i`` drives the wheel
            ``wiring.servo_to_wheel[i]`` in the sense ``wiring.wheel_sign[i]``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        index: ModelIndex,
        *,
        geometry: MecanumGeometry,
        config: RobotConfig,
        wiring: Wiring | None = None,
    ) -> None:
        self.wiring = Wiring(roller_layout=wiring.roller_layout if wiring else "X")
        self._servo_wheel = np.arange(4)
        self._servo_sign = np.ones(4)
        self._rewired = False
        self._step_start: tuple[float, FloatArray] | None = None  # of the last step()
        if wiring is not None:
            self.rewire(wiring)
        self.model = model
        self.data = mujoco.MjData(model)
        self.index = index
        self.geometry = geometry
        self.config = config
        self._dt = float(model.opt.timestep)
        self._settled_qpos = self._settle()
        self.reset()

    @classmethod
    def from_config(
        cls,
        config_path: str | Path | None = None,
        *,
        xacro_path: str | Path | None = None,
        timestep_s: float | None = None,
        plant: PlantDraw | None = None,
        wiring: Wiring | None = None,
    ) -> MecanumSim:
        """Build the robot described by a robot YAML and the xacro.

        Args:
            config_path: Robot YAML; default ``mecanum_bringup/config/robot.yaml``.
            xacro_path: Robot description; default
                ``mecanum_bringup/description/mecanum.urdf.xacro``.
            timestep_s: Physics step override, s (default from the YAML).
            plant: Build this robot as drawn from the tolerances (default: as described).
            wiring: Wire and assemble it this way (default: as configured).

        Raises:
            RobotConfigError: The YAML has a missing or bad field.
            SimError: The description does not expand or MuJoCo cannot load it.
        """
        config = load_robot_config(config_path)
        xacro_file = Path(xacro_path) if xacro_path is not None else DEFAULT_XACRO
        try:
            urdf = urdf_text(xacro_file, xacro_args={"config_file": str(config.path.resolve())})
            geometry = geometry_from_urdf(urdf)
        except ValueError as err:
            msg = f"cannot build the robot from {xacro_file} with {config.path}: {err}"
            raise SimError(msg) from err
        return cls.from_urdf(
            urdf,
            config,
            timestep_s=timestep_s,
            source=xacro_file,
            geometry=geometry,
            plant=plant,
            wiring=wiring,
        )

    @classmethod
    def from_urdf(
        cls,
        urdf_xml: str,
        config: RobotConfig,
        *,
        timestep_s: float | None = None,
        source: str | Path = "URDF",
        geometry: MecanumGeometry | None = None,
        plant: PlantDraw | None = None,
        wiring: Wiring | None = None,
    ) -> MecanumSim:
        """Build from URDF text and its robot config (servo and solver settings).

        ``plant`` builds the robot as drawn (see :func:`mecanum_sim.model.apply_plant`);
        ``geometry`` stays the described (nominal) one, also when ``wiring`` mirrors the
        rollers (O layout).
        """
        if timestep_s is not None and not (0.0 < timestep_s <= 0.02):
            msg = f"timestep_s must be in (0, 0.02] s, got {timestep_s!r}"
            raise SimValueError(msg)
        described = urdf_xml
        if wiring is not None and wiring.roller_layout == "O":
            urdf_xml = mirror_rollers(urdf_xml)
        spec = build_spec(urdf_xml, config, timestep_s=timestep_s, source=source)
        if plant is not None and not plant.is_nominal_build:
            apply_plant(spec, plant, source=source)
        model, index = compile_model(spec, config, source=source)
        return cls(
            model,
            index,
            geometry=geometry if geometry is not None else geometry_from_urdf(described),
            config=config,
            wiring=wiring,
        )

    def rewire(self, wiring: Wiring) -> None:
        """Connect the servos to the wheels another way (the rollers stay as built).

        Raises:
            SimValueError: ``wiring`` has the other roller layout (that needs a new model).
        """
        if wiring.roller_layout != self.wiring.roller_layout:
            msg = (
                f"this robot was built with {self.wiring.roller_layout} rollers; "
                f"build a new one for {wiring.roller_layout}"
            )
            raise SimValueError(msg)
        self.wiring = wiring
        self._servo_wheel = np.array(wiring.wheel_index)
        self._servo_sign = np.array(wiring.wheel_sign, dtype=np.float64)
        self._rewired = wiring.servo_to_wheel != Wiring().servo_to_wheel or any(
            s < 0 for s in wiring.wheel_sign
        )

    # --- stepping -------------------------------------------------------------------------

    def _settle(self) -> FloatArray:
        """Let the robot sink onto its rollers with zero command; return that resting qpos."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_step(self.model, self.data, nstep=max(1, round(SETTLE_S / self._dt)))
        return np.array(self.data.qpos)

    def reset(self, pose: Pose2D | None = None) -> None:
        """Put the robot at rest at ``pose`` (default: the origin), wheel angles zero, time 0.

        The resting height and roller angles come from the settle done when the model was
        built, so every reset starts from the same state: runs are reproducible.
        """
        x, y, yaw = pose if pose is not None else Pose2D(0.0, 0.0, 0.0)
        for name, value in (("x", x), ("y", y), ("yaw", yaw)):
            if not math.isfinite(value):
                msg = f"reset pose {name} must be finite, got {value!r}"
                raise SimValueError(msg)
        mujoco.mj_resetData(self.model, self.data)
        qpos = self._settled_qpos.copy()
        a = self.index.free_qpos
        qpos[a] += x
        qpos[a + 1] += y
        turn = np.array([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])
        rotated = np.empty(4)
        mujoco.mju_mulQuat(rotated, turn, qpos[a + 3 : a + 7])
        qpos[a + 3 : a + 7] = rotated
        qpos[self.index.wheel_qpos] = 0.0
        self.data.qpos[:] = qpos
        self.data.act[:] = 0.0  # the hold loops start at the wheels' (zero) angles
        mujoco.mj_forward(self.model, self.data)
        self._step_start = None

    def step(self, wheel_speeds: ArrayLike, seconds: float, *, imu_window: bool = True) -> None:
        """Command the wheel speeds and simulate for ``seconds``.

        Args:
            wheel_speeds: Commanded wheel speeds, rad/s, FL FR RL RR, shape (4,). The servos
                clamp them to their velocity limit and follow within their torque.
            seconds: Duration, s; rounded to a whole number of physics steps (``time_s`` says
                where the simulation is).
            imu_window: The accelerometer of :attr:`imu` reads its mean over this step. False
                for a caller that keeps its own window with :meth:`specific_force_since` (the
                realistic chain, which steps one physics step at a time): it saves a velocity
                read per step, and :attr:`imu` then reports MuJoCo's own sensor.

        Raises:
            SimValueError: Wrong shape, a non-finite speed, or a negative duration.
        """
        if not seconds >= 0.0:
            msg = f"seconds must be >= 0, got {seconds!r}"
            raise SimValueError(msg)
        self.set_command(wheel_speeds)
        steps = round(seconds / self._dt)
        if steps > 0:
            self._step_start = (self.time_s, self.imu_velocity_world) if imu_window else None
            mujoco.mj_step(self.model, self.data, nstep=steps)

    def set_command(self, wheel_speeds: ArrayLike) -> None:
        """Command the wheel servos without stepping (``step`` calls this first).

        Args:
            wheel_speeds: Commanded wheel speeds, rad/s, FL FR RL RR, shape (4,).

        Raises:
            SimValueError: Wrong shape or a non-finite speed.
        """
        command = np.asarray(wheel_speeds, dtype=np.float64)
        if command.shape != (4,) or not np.isfinite(command).all():
            msg = f"wheel_speeds must be 4 finite numbers (rad/s), got {wheel_speeds!r}"
            raise SimValueError(msg)
        if self._rewired:  # servo order -> the wheel joints they drive
            physical = np.zeros(4)
            physical[self._servo_wheel] = self._servo_sign * command
            command = physical
        data = self.data
        data.ctrl[:4] = command  # velocity loop
        data.ctrl[4:] = command  # integral ("hold") loop: its state integrates the command
        # Anti-windup: the integral state may lead or lag its wheel by no more than the hold
        # clamp's reach; past that its force is saturated anyway and the excess would only
        # make the wheel overshoot once the command drops.
        q = data.qpos[self.index.wheel_qpos]
        lag = self.index.hold_lag_rad
        data.act[:] = q + np.clip(data.act - q, -lag, lag)

    # --- readings -------------------------------------------------------------------------

    @property
    def timestep_s(self) -> float:
        """Physics step, s."""
        return self._dt

    @property
    def time_s(self) -> float:
        """Simulation time since the last reset, s."""
        return float(self.data.time)

    @property
    def pose(self) -> Pose2D:
        """Ground-truth planar pose of ``base_link`` in the world (m, m, rad)."""
        q = self.data.qpos
        a = self.index.free_qpos
        return Pose2D(float(q[a]), float(q[a + 1]), _yaw_of(q[a + 3], q[a + 4], q[a + 5], q[a + 6]))

    @property
    def height_m(self) -> float:
        """Height of ``base_link`` above the floor, m."""
        return float(self.data.qpos[self.index.free_qpos + 2])

    @property
    def wheel_positions(self) -> FloatArray:
        """Wheel angles as the servos read them, rad, continuous, servo order, shape (4,)."""
        q = np.array(self.data.qpos[self.index.wheel_qpos])
        return q if not self._rewired else self._servo_sign * q[self._servo_wheel]

    @property
    def wheel_velocities(self) -> FloatArray:
        """Wheel speeds as the servos read them, rad/s, servo order, shape (4,)."""
        v = np.array(self.data.qvel[self.index.wheel_qvel])
        return v if not self._rewired else self._servo_sign * v[self._servo_wheel]

    @property
    def body_twist(self) -> FloatArray:
        """Ground-truth ``(vx, vy, wz)`` of ``base_link`` in its own frame, m/s and rad/s."""
        a = self.index.free_qvel
        v_world = self.data.qvel[a : a + 3]
        rotation = self.data.xmat[self.index.base_body].reshape(3, 3)
        v_body = rotation.T @ v_world
        # A free joint's angular velocity is already in the body frame.
        return np.array([v_body[0], v_body[1], self.data.qvel[a + 5]])

    @property
    def imu(self) -> ImuReading:
        """Gyro, accelerometer and orientation at ``imu_link``.

        The accelerometer reads the mean specific force over the last :meth:`step` (see
        :meth:`specific_force_since`); before the first step, or after one without
        ``imu_window``, MuJoCo's own sensor.
        """
        s = self.data.sensordata
        w, x, y, z = s[self.index.quat]
        start = self._step_start
        accel = None if start is None else self.specific_force_since(*start)
        return ImuReading(
            np.array(s[self.index.gyro]),
            np.array(s[self.index.accel]) if accel is None else accel,
            np.array([x, y, z, w]),
        )

    @property
    def imu_velocity_world(self) -> FloatArray:
        """Linear velocity of the IMU site in the world frame, m/s, shape (3,)."""
        velocity = np.zeros(6)  # (angular, linear)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.index.imu_site, velocity, 0
        )
        return velocity[3:]

    def specific_force_since(self, time_s: float, velocity_world: FloatArray) -> FloatArray | None:
        """Mean specific force at the IMU since ``(time_s, velocity_world)``, in ``imu_link``.

        What a band-limited accelerometer read at that interval reports: the change of the
        site's velocity over the interval, less gravity, in the site's current frame. MuJoCo's
        own accelerometer is not that: it reads the explicit ``qacc``, which with the implicit
        integrator and the servos' stiff velocity loops overstates the acceleration the
        integrator applies (by 2-3 % on a speed ramp), and at one physics step it carries the
        rigid rollers' contact impulses, which sampling at the state rate aliases. None when
        no time has passed (a reset since).
        """
        dt = self.time_s - time_s
        if not dt > 0.0:
            return None
        accel_world = (self.imu_velocity_world - velocity_world) / dt - self.model.opt.gravity
        rotation = self.data.site_xmat[self.index.imu_site].reshape(3, 3)
        return np.asarray(rotation.T @ accel_world, dtype=np.float64)

    @property
    def roller_count(self) -> int:
        """Rollers per wheel."""
        return self.index.roller_count
