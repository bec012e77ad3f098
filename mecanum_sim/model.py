"""The MuJoCo model of the robot, built from its URDF with ``mujoco.MjSpec``.

No hand-written second model: MuJoCo parses the URDF (links, joints, inertias, roller collision
cylinders) into an ``MjSpec``; this module only adds what a URDF cannot say: the floor, the free
joint of ``base_link``, the wheel servos, the IMU sensors, contact filtering and solver settings.

Wheel servo (XL430 in velocity mode) as a DC motor behind a saturated PI velocity loop. The servo
commands a voltage fraction ``u = clip(w_cmd / w0 + Kp (w_cmd - w) + Ki (int w_cmd - q), -1, 1)``
(feed-forward, proportional, integral) and the motor gives ``tau = tau_stall (u - w / w0)``.
In MuJoCo, per wheel:

- an affine actuator ``tau_stall ((1/w0 + Kp) ctrl - Kp w)`` with ``forcerange`` = +-(stall
  torque - hold torque) (its share of the voltage clamp) and ``ctrlrange = +-velocity_limit``
  (the Velocity Limit register);
- a "hold" actuator with an integrator state ``act' = ctrl`` and force ``k_hold (act - q)``,
  clamped to +-hold torque: the integral term, which keeps a stopped wheel from creeping. The
  simulator clamps ``act - q`` to the hold clamp's reach whenever it applies a command
  (anti-windup, see :func:`mecanum_sim.core.MecanumSim.step`);
- joint damping ``tau_stall / w0`` (the back-EMF) and armature (the reflected rotor inertia).

So a command within reach is tracked without steady-state error, and a demand beyond the servo
saturates on its speed-torque line: stall torque at rest, zero torque at the 57 rpm no-load
speed. The velocity terms are linear in velocity, so the ``implicitfast`` integrator treats them
implicitly, and no Python runs per physics step. A plain velocity actuator with a force limit
would let the wheel reach the velocity limit (6.35 rad/s) under full load, which the real
servo cannot.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from mecanum_description.realism import PlantDraw
from mecanum_description.robot import RobotConfig
from mecanum_kinematics.urdf import WHEEL_JOINT_NAMES
from mecanum_sim.errors import SimError

FREE_JOINT_NAME = "base_free"
IMU_SITE_NAME = "imu"
GYRO_SENSOR, ACCEL_SENSOR, QUAT_SENSOR = "imu_gyro", "imu_accel", "imu_quat"
ROLLER_PREFIX = "roller_"

# Contact filter bits: rollers (type 1) touch only the floor (affinity 1); nothing else collides.
_ROLLER_CONTYPE, _FLOOR_CONAFFINITY = 1, 1


@dataclass(frozen=True)
class ModelIndex:
    """Addresses into ``qpos``/``qvel``/``sensordata`` for fast reads.

    Attributes:
        base_body: Body id of ``base_link``.
        free_qpos: First qpos address of the free joint (x, y, z, qw, qx, qy, qz).
        free_qvel: First qvel address of the free joint (world linear, local angular).
        wheel_qpos: qpos addresses of the wheel joints, FL FR RL RR, shape (4,).
        wheel_qvel: qvel addresses of the wheel joints, shape (4,).
        gyro: Slice of ``sensordata`` for the gyro.
        accel: Slice for the accelerometer.
        quat: Slice for the orientation (w, x, y, z).
        imu_site: Site id of the IMU.
        roller_count: Rollers per wheel.
        hold_lag_rad: Largest useful lag of a hold actuator's state behind its wheel, rad.
    """

    base_body: int
    free_qpos: int
    free_qvel: int
    wheel_qpos: NDArray[np.intp]
    wheel_qvel: NDArray[np.intp]
    gyro: slice
    accel: slice
    quat: slice
    imu_site: int
    roller_count: int
    hold_lag_rad: float


def _sensor_slice(model: mujoco.MjModel, name: str) -> slice:
    sensor = model.sensor(name)
    start = int(sensor.adr[0])
    return slice(start, start + int(sensor.dim[0]))


def build_spec(
    urdf_xml: str,
    config: RobotConfig,
    *,
    timestep_s: float | None = None,
    source: str | Path = "URDF",
) -> mujoco.MjSpec:
    """The robot's ``MjSpec``: the URDF plus floor, free joint, servos, IMU, contact filtering.

    Args:
        urdf_xml: The robot's URDF (expanded xacro).
        config: The robot YAML the URDF was expanded from (servo, simulation settings).
        timestep_s: Physics step, s; default ``config.simulation.timestep_s``.
        source: Where the URDF came from, for error messages.

    Raises:
        SimError: MuJoCo cannot parse the URDF (the message has MuJoCo's words and the source).
    """
    try:
        spec = mujoco.MjSpec.from_string(urdf_xml)
    except ValueError as err:
        msg = f"MuJoCo cannot load the robot description {source}: {err}"
        raise SimError(msg) from err
    sim = config.simulation
    spec.compiler.fusestatic = False  # keep imu_link as its own body
    spec.compiler.discardvisual = False  # keep the non-colliding plates and floor material
    option = spec.option
    option.timestep = sim.timestep_s if timestep_s is None else timestep_s
    option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    option.cone = (
        mujoco.mjtCone.mjCONE_PYRAMIDAL
        if sim.cone == "pyramidal"
        else mujoco.mjtCone.mjCONE_ELLIPTIC
    )
    option.iterations = sim.solver_iterations
    option.ls_iterations = 10

    _add_scenery(spec, sim.friction)
    base = spec.body("base_link")
    if base is None:
        msg = f"the robot description {source} has no link 'base_link'"
        raise SimError(msg)
    base.add_freejoint(name=FREE_JOINT_NAME)
    base.pos = [0.0, 0.0, config.wheel.radius_m]
    if _configure_rollers(spec, config) == 0:
        msg = f"the robot description {source} has no roller collision cylinders ({ROLLER_PREFIX}*)"
        raise SimError(msg)
    _add_servos(spec, config, source)
    _add_imu(spec, source)
    return spec


def _configure_rollers(spec: mujoco.MjSpec, config: RobotConfig) -> int:
    """Rollers: capsules that touch the floor only; every other robot geom collides with nothing.

    Returns:
        The number of roller geoms found.
    """
    sim = config.simulation
    roller_geoms = 0
    for geom in spec.geoms:
        if geom.name.startswith(ROLLER_PREFIX) and geom.type == mujoco.mjtGeom.mjGEOM_CYLINDER:
            # Rounded ends, same radius and overall length: a cylinder's rim would make the
            # contact jump as the roller's edge reaches the floor.
            radius, half_length = float(geom.size[0]), float(geom.size[1])
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            geom.size = [radius, max(half_length - radius, 1e-6), 0.0]
            geom.contype, geom.conaffinity = _ROLLER_CONTYPE, 0
            geom.condim = 3
            # The stiffest contact MuJoCo keeps stable (time constant 2 steps): softer contacts
            # creep sideways under the wheels' opposing forces and cost strafing accuracy.
            geom.solref = [2.0 * spec.option.timestep, 1.0]
            geom.friction = [sim.friction, 0.005, 0.0001]
            geom.rgba = [0.95, 0.55, 0.10, 1.0]
            roller_geoms += 1
        elif geom.name != "floor":
            # Plates and hubs: seen in renders, never in contact (the rollers carry the robot).
            geom.contype, geom.conaffinity = 0, 0
            is_hub = geom.type == mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.rgba = [0.15, 0.15, 0.17, 1.0] if is_hub else [0.85, 0.85, 0.82, 1.0]
    for joint in spec.joints:
        if joint.name.startswith(ROLLER_PREFIX):
            joint.armature = sim.roller_armature_kg_m2
    return roller_geoms


def _add_servos(spec: mujoco.MjSpec, config: RobotConfig, source: str | Path) -> None:
    """One XL430 servo per wheel joint (see the module docstring for the model)."""
    servo = config.servo
    back_emf_nm_s = servo.stall_torque_nm / servo.no_load_speed_rad_s
    for joint_name in WHEEL_JOINT_NAMES:
        joint = spec.joint(joint_name)
        if joint is None:
            msg = f"the robot description {source} has no joint '{joint_name}'"
            raise SimError(msg)
        joint.damping = [back_emf_nm_s, 0.0, 0.0]
        joint.armature = servo.reflected_inertia_kg_m2
        actuator = spec.add_actuator(
            name=joint_name.replace("_joint", "_servo"),
            target=joint_name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        gain = servo.stall_torque_nm * (
            1.0 / servo.no_load_speed_rad_s + servo.velocity_gain_per_rad_s
        )
        actuator.gainprm[0] = gain
        actuator.biasprm[:3] = [0.0, 0.0, -servo.stall_torque_nm * servo.velocity_gain_per_rad_s]
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = [-servo.velocity_limit_rad_s, servo.velocity_limit_rad_s]
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        drive_share = servo.stall_torque_nm - servo.hold_torque_nm
        actuator.forcerange = [-drive_share, drive_share]
    for joint_name in WHEEL_JOINT_NAMES:
        hold = spec.add_actuator(
            name=joint_name.replace("_joint", "_hold"),
            target=joint_name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        hold.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
        hold.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        hold.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        hold.gainprm[0] = servo.hold_stiffness_nm_per_rad
        hold.biasprm[:3] = [0.0, -servo.hold_stiffness_nm_per_rad, 0.0]
        hold.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        hold.ctrlrange = [-servo.velocity_limit_rad_s, servo.velocity_limit_rad_s]
        hold.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        hold.forcerange = [-servo.hold_torque_nm, servo.hold_torque_nm]


def _add_imu(spec: mujoco.MjSpec, source: str | Path) -> None:
    """Gyro, accelerometer and orientation sensors at a site on ``imu_link``."""
    imu_body = spec.body("imu_link")
    if imu_body is None:
        msg = f"the robot description {source} has no link 'imu_link'"
        raise SimError(msg)
    imu_body.add_site(name=IMU_SITE_NAME, size=[0.005, 0.005, 0.005])
    for name, sensor_type in (
        (GYRO_SENSOR, mujoco.mjtSensor.mjSENS_GYRO),
        (ACCEL_SENSOR, mujoco.mjtSensor.mjSENS_ACCELEROMETER),
        (QUAT_SENSOR, mujoco.mjtSensor.mjSENS_FRAMEQUAT),
    ):
        spec.add_sensor(
            name=name,
            type=sensor_type,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=IMU_SITE_NAME,
        )


def _add_scenery(spec: mujoco.MjSpec, friction: float) -> None:
    """Floor (the only thing the rollers touch), a light and a checker texture for renders."""
    texture = spec.add_texture(
        name="floor_checker",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.30, 0.33, 0.38],
        rgb2=[0.22, 0.24, 0.28],
        width=256,
        height=256,
    )
    material = spec.add_material(name="floor", texrepeat=[8.0, 8.0], reflectance=0.1)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[5.0, 5.0, 0.05],
        contype=0,
        conaffinity=_FLOOR_CONAFFINITY,
        friction=[friction, 0.005, 0.0001],
        material="floor",
    )
    spec.worldbody.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960


def apply_plant(spec: mujoco.MjSpec, plant: PlantDraw, *, source: str | Path = "URDF") -> None:
    """Build this robot as drawn: scale each wheel, move the wheels, change mass and friction.

    Per wheel, the roller bodies' distance from the axle and the roller geoms scale with the
    wheel's radius factor (a similar, slightly larger or smaller wheel); ``lx``/``ly`` offsets
    move the wheel joints; the chassis mass scales and its centre of mass moves; roller-floor
    friction and roller damping scale. Call after :func:`build_spec`, before compiling.

    Raises:
        SimError: The description lacks a wheel link.
    """
    signs = {"fl": (1.0, 1.0), "fr": (1.0, -1.0), "rl": (-1.0, 1.0), "rr": (-1.0, -1.0)}
    for (wheel, (sx, sy)), scale in zip(signs.items(), plant.wheel_radius_scale, strict=True):
        body = spec.body(f"wheel_{wheel}_link")
        if body is None:
            msg = f"the robot description {source} has no link 'wheel_{wheel}_link'"
            raise SimError(msg)
        body.pos = [
            body.pos[0] + sx * plant.lx_offset_m,
            body.pos[1] + sy * plant.ly_offset_m,
            body.pos[2],
        ]
        prefix = f"{ROLLER_PREFIX}{wheel}_"
        for roller in spec.bodies:
            if roller.name.startswith(prefix):
                roller.pos = [float(v) * scale for v in roller.pos]
        for geom in spec.geoms:
            if geom.name.startswith(prefix) and geom.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
                geom.size = [float(geom.size[0]) * scale, float(geom.size[1]) * scale, 0.0]
    base = spec.body("base_link")
    base.mass = float(base.mass) * plant.mass_scale
    base.inertia = [float(v) * plant.mass_scale for v in base.inertia]
    base.ipos = [
        base.ipos[0] + plant.com_offset_m[0],
        base.ipos[1] + plant.com_offset_m[1],
        base.ipos[2],
    ]
    for geom in spec.geoms:
        if geom.name.startswith(ROLLER_PREFIX) or geom.name == "floor":
            friction = [float(v) for v in geom.friction]
            # MuJoCo takes the larger of two geoms' friction: scale both.
            geom.friction = [friction[0] * plant.friction_scale, *friction[1:]]
    for joint in spec.joints:
        if joint.name.startswith(ROLLER_PREFIX):
            joint.damping = [float(joint.damping[0]) * plant.roller_damping_scale, 0.0, 0.0]


def compile_model(
    spec: mujoco.MjSpec, config: RobotConfig, *, source: str | Path = "URDF"
) -> tuple[mujoco.MjModel, ModelIndex]:
    """Compile the spec and look up the addresses the simulator reads.

    Raises:
        SimError: MuJoCo refuses the model (its message and the source are in the error).
    """
    try:
        model = spec.compile()
    except ValueError as err:
        msg = f"MuJoCo cannot compile the model from {source}: {err}"
        raise SimError(msg) from err
    free = model.joint(FREE_JOINT_NAME)
    wheels = [model.joint(name) for name in WHEEL_JOINT_NAMES]
    rollers = sum(1 for j in range(model.njnt) if model.joint(j).name.startswith(ROLLER_PREFIX))
    index = ModelIndex(
        base_body=int(model.body("base_link").id),
        free_qpos=int(free.qposadr[0]),
        free_qvel=int(free.dofadr[0]),
        wheel_qpos=np.array([int(w.qposadr[0]) for w in wheels], dtype=np.intp),
        wheel_qvel=np.array([int(w.dofadr[0]) for w in wheels], dtype=np.intp),
        gyro=_sensor_slice(model, GYRO_SENSOR),
        accel=_sensor_slice(model, ACCEL_SENSOR),
        quat=_sensor_slice(model, QUAT_SENSOR),
        imu_site=int(model.site(IMU_SITE_NAME).id),
        roller_count=rollers // 4,
        hold_lag_rad=config.servo.hold_torque_nm / config.servo.hold_stiffness_nm_per_rad,
    )
    return model, index


def mirror_rollers(urdf_xml: str) -> str:
    """The URDF with every wheel's rollers mirrored: X rollers become O rollers (and back).

    What swapping the wheels left-right on assembly does: each roller's axis is reflected in
    its wheel's plane (``y -> -y`` in the roller frame; the rollers sit in that plane, so only
    their axes and the orientation of their cylinders change).
    """
    import xml.etree.ElementTree as ET  # noqa: PLC0415 (only for miswired plants)

    root = ET.fromstring(urdf_xml)
    for link in root.iter("link"):
        if not link.get("name", "").startswith(ROLLER_PREFIX):
            continue
        for origin in link.iter("origin"):
            rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
            # Reflection in y of R = Rz(yaw) Ry(pitch) Rx(roll): roll and yaw change sign.
            origin.set("rpy", f"{-rpy[0]!r} {rpy[1]!r} {-rpy[2]!r}")
    for joint in root.iter("joint"):
        if not joint.get("name", "").startswith(ROLLER_PREFIX):
            continue
        axis = joint.find("axis")
        if axis is not None:
            a = [float(v) for v in axis.get("xyz", "1 0 0").split()]
            axis.set("xyz", f"{a[0]!r} {-a[1]!r} {a[2]!r}")
    return ET.tostring(root, encoding="unicode")
