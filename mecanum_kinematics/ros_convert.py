"""Conversions between this suite's core types and ROS messages: the one place messages are built.

Stamps, quaternions, planar covariances, ``nav_msgs/Odometry``, ``sensor_msgs/Imu``, the TF of an
odometry, and QoS profiles from the contract (:mod:`mecanum_description.interfaces`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Pose,
    PoseStamped,
    Quaternion,
    TransformStamped,
    Twist,
    TwistStamped,
    Vector3,
)
from nav_msgs.msg import Odometry, Path
from numpy.typing import NDArray
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from sensor_msgs.msg import BatteryState, Imu, JointState

from mecanum_description.interfaces import Durability, QosSpec, Reliability, Topic
from mecanum_kinematics import cdr
from mecanum_kinematics.cdr import JointStateFields, odometry_planar_pose
from mecanum_kinematics.estimator import ImuSample, OdometrySample
from mecanum_kinematics.frames import yaw_from_quaternion


def stamp_to_seconds(stamp: Time) -> float:
    """ROS time stamp -> seconds."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def seconds_to_stamp(seconds: float) -> Time:
    """Seconds -> ROS time stamp (rounded to the nanosecond)."""
    total_ns = round(seconds * 1e9)
    return Time(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


class PlanarSample(NamedTuple):
    """The stamp and planar pose of an odometry message."""

    stamp_s: float
    x_m: float
    y_m: float
    yaw_rad: float


def odometry_planar_sample(raw: bytes) -> PlanarSample:
    """The stamp and planar pose of a serialized ``nav_msgs/Odometry`` (a raw subscription's).

    Read in place (:func:`mecanum_kinematics.cdr.odometry_planar_pose`), which costs a fraction
    of rclpy's conversion of the whole message; deserialized when it is not little-endian CDR.
    """
    fast = odometry_planar_pose(raw)
    if fast is not None:
        return PlanarSample(*fast)
    msg = deserialize_message(raw, Odometry)
    return PlanarSample(stamp_to_seconds(msg.header.stamp), *planar_pose(msg.pose.pose))


def joint_state_fields(raw: bytes) -> JointStateFields:
    """Stamp, names, positions, velocities of a serialized ``sensor_msgs/JointState`` (raw).

    Read in place (:func:`mecanum_kinematics.cdr.joint_state_fields`), else deserialized.
    """
    fast = cdr.joint_state_fields(raw)
    if fast is not None:
        return fast
    msg = deserialize_message(raw, JointState)
    stamp_s = stamp_to_seconds(msg.header.stamp)
    return JointStateFields(stamp_s, tuple(msg.name), tuple(msg.position), tuple(msg.velocity))


def planar_pose(pose: Pose) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a ``geometry_msgs/Pose`` (m, m, rad)."""
    q = pose.orientation
    return pose.position.x, pose.position.y, yaw_from_quaternion(q.x, q.y, q.z, q.w)


def planar_covariance_6x6(cov3: NDArray[np.float64], *, fixed_var: float = 1e-9) -> list[float]:
    """Embed an ``(x, y, yaw)`` covariance into ROS's row-major 6x6 ``(x, y, z, roll, pitch, yaw)``.

    z, roll and pitch of a ground robot are fixed, so they get a tiny variance, not "unknown".
    """
    return _planar_covariance_36(cov3, fixed_var).tolist()


# Row-major indices of (x, y, yaw) x (x, y, yaw) in the 6x6, and of z, roll and pitch.
_PLANAR_INDEX = np.array([0, 1, 5, 6, 7, 11, 30, 31, 35])
_FIXED_INDEX = np.array([14, 21, 28])


def _planar_covariance_36(cov3: NDArray[np.float64], fixed_var: float) -> NDArray[np.float64]:
    """:func:`planar_covariance_6x6` as an array (what a message's covariance field holds)."""
    full = np.zeros(36)
    full[_FIXED_INDEX] = fixed_var
    full[_PLANAR_INDEX] = np.asarray(cov3, dtype=np.float64).reshape(9)
    return full


def fill_odometry(
    msg: Odometry,
    *,
    stamp: Time,
    frame_id: str,
    child_frame_id: str,
    pose_xyyaw: Sequence[float] | NDArray[np.float64],
    twist_body: Sequence[float] | NDArray[np.float64],
    pose_covariance: NDArray[np.float64] | None = None,
    twist_covariance: NDArray[np.float64] | None = None,
) -> Odometry:
    """Fill a planar ``nav_msgs/Odometry``: pose in ``frame_id``, twist in ``child_frame_id``."""
    x, y, yaw = (float(v) for v in pose_xyyaw)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = x
    msg.pose.pose.position.y = y
    msg.pose.pose.position.z = 0.0
    msg.pose.pose.orientation = quaternion_from_yaw(yaw)
    vx, vy, wz = np.asarray(twist_body, dtype=np.float64).tolist()
    msg.twist.twist.linear.x = vx
    msg.twist.twist.linear.y = vy
    msg.twist.twist.angular.z = wz
    if pose_covariance is not None:
        msg.pose.covariance = _planar_covariance_36(pose_covariance, 1e-9)
    if twist_covariance is not None:
        msg.twist.covariance = _planar_covariance_36(twist_covariance, 1e-9)
    return msg


def odometry_from_sample(
    sample: OdometrySample, *, frame_id: str, child_frame_id: str, msg: Odometry | None = None
) -> Odometry:
    """A ``nav_msgs/Odometry`` of one odometry sample, with its pose and twist covariance.

    ``msg``: a message to fill (every field this function sets is set again), e.g. one a
    publisher reuses; building a new one costs more than filling it. None: a new message.
    """
    return fill_odometry(
        Odometry() if msg is None else msg,
        stamp=seconds_to_stamp(sample.stamp_s),
        frame_id=frame_id,
        child_frame_id=child_frame_id,
        pose_xyyaw=sample.pose,
        twist_body=sample.twist,
        pose_covariance=sample.pose_covariance,
        twist_covariance=sample.twist_covariance,
    )


def qos_profile(spec: QosSpec) -> QoSProfile:
    """The rclpy profile of a contract QoS (:mod:`mecanum_description.interfaces`)."""
    return QoSProfile(
        depth=spec.depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE
        if spec.reliability is Reliability.RELIABLE
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if spec.durability is Durability.TRANSIENT_LOCAL
        else DurabilityPolicy.VOLATILE,
    )


def twist_message(
    twist_body: Sequence[float] | NDArray[np.float64],
    *,
    stamp: Time,
    frame_id: str = "base_link",
    stamped: bool = False,
) -> Twist | TwistStamped:
    """A planar body twist ``(vx, vy, wz)`` as ``Twist``, or ``TwistStamped`` when ``stamped``."""
    twist = Twist()
    twist.linear.x, twist.linear.y, twist.angular.z = (float(v) for v in twist_body)
    if not stamped:
        return twist
    out = TwistStamped(twist=twist)
    out.header.stamp, out.header.frame_id = stamp, frame_id
    return out


def path_message(poses_xyyaw: NDArray[np.float64], *, stamp: Time, frame_id: str) -> Path:
    """A ``nav_msgs/Path`` through planar poses ``(x, y, yaw)``, shape (N, 3)."""
    path = Path()
    path.header.frame_id, path.header.stamp = frame_id, stamp
    for x, y, yaw in poses_xyyaw:
        pose = PoseStamped(header=path.header)
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.z = math.sin(float(yaw) / 2.0)
        pose.pose.orientation.w = math.cos(float(yaw) / 2.0)
        path.poses.append(pose)
    return path


def quaternion_from_yaw(yaw_rad: float) -> Quaternion:
    """The rotation about z by ``yaw_rad`` as a quaternion."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2.0), w=math.cos(yaw_rad / 2.0))


def transform_from_odometry(odom: Odometry) -> TransformStamped:
    """The ``frame_id -> child_frame_id`` transform of an odometry message (for TF)."""
    t = TransformStamped()
    t.header = odom.header
    t.child_frame_id = odom.child_frame_id
    t.transform.translation.x = odom.pose.pose.position.x
    t.transform.translation.y = odom.pose.pose.position.y
    t.transform.translation.z = odom.pose.pose.position.z
    t.transform.rotation = odom.pose.pose.orientation
    return t


def diagonal_3x3(variance: float) -> list[float]:
    """A row-major 3x3 covariance with ``variance`` on the diagonal (an IMU message's)."""
    return [float(v) for v in np.diag([variance] * 3).reshape(9)]


def fill_imu(
    msg: Imu,
    *,
    stamp: Time,
    orientation_xyzw: Sequence[float] | NDArray[np.float64] | None,
    gyro_rad_s: Sequence[float] | NDArray[np.float64],
    accel_m_s2: Sequence[float] | NDArray[np.float64],
    orientation_var: float | None = None,
    gyro_var: float | None = None,
    accel_var: float | None = None,
) -> Imu:
    """Fill a ``sensor_msgs/Imu`` (frame id left as it is).

    Args:
        msg: The message to fill (reused by publishers that send at a high rate).
        stamp: Time of the measurement.
        orientation_xyzw: The IMU's orientation estimate, or None when it has none (then
            ``orientation_covariance[0] = -1``, as the message definition asks).
        gyro_rad_s: Angular velocity, rad/s, shape (3,).
        accel_m_s2: Specific force, m/s^2, shape (3,).
        orientation_var: Variance of each orientation angle, rad^2 (None: leave as it is).
        gyro_var: Variance of each gyro axis, (rad/s)^2 (None: leave as it is).
        accel_var: Variance of each accelerometer axis, (m/s^2)^2 (None: leave as it is).
    """
    msg.header.stamp = stamp
    if orientation_xyzw is None:
        msg.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        msg.orientation_covariance = [-1.0] + [0.0] * 8
    else:
        qx, qy, qz, qw = (float(v) for v in orientation_xyzw)
        msg.orientation = Quaternion(x=qx, y=qy, z=qz, w=qw)
        if msg.orientation_covariance[0] == -1.0:  # a reused message that had none
            msg.orientation_covariance = [0.0] * 9
    gx, gy, gz = (float(v) for v in gyro_rad_s)
    msg.angular_velocity = Vector3(x=gx, y=gy, z=gz)
    ax, ay, az = (float(v) for v in accel_m_s2)
    msg.linear_acceleration = Vector3(x=ax, y=ay, z=az)
    for name, variance in (
        ("orientation_covariance", orientation_var if orientation_xyzw is not None else None),
        ("angular_velocity_covariance", gyro_var),
        ("linear_acceleration_covariance", accel_var),
    ):
        if variance is not None:
            setattr(msg, name, diagonal_3x3(variance))
    return msg


def imu_sample_from_msg(msg: Imu, *, fallback_stamp_s: float) -> ImuSample:
    """The odometry's view of an IMU message: stamp, z rate and (if it has one) the yaw.

    A zero stamp (an unstamped message) takes ``fallback_stamp_s``.
    """
    stamp = stamp_to_seconds(msg.header.stamp) or fallback_stamp_s
    q = msg.orientation
    has_orientation = msg.orientation_covariance[0] != -1.0
    yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w) if has_orientation else None
    return ImuSample(stamp, float(msg.angular_velocity.z), yaw)


class DiagnosticLike(Protocol):
    """What :func:`diagnostic_array` needs of one item (``mecanum_hw.diagnostics`` has them)."""

    @property
    def level(self) -> int:
        """0 OK, 1 WARN, 2 ERROR, 3 STALE."""

    @property
    def name(self) -> str:
        """The item's name."""

    @property
    def message(self) -> str:
        """One line for a person."""

    @property
    def values(self) -> Sequence[tuple[str, str]]:
        """Key-value pairs."""


def diagnostic_array(
    items: Sequence[DiagnosticLike], *, stamp: Time, hardware_id: str
) -> DiagnosticArray:
    """A ``diagnostic_msgs/DiagnosticArray`` of items of one piece of hardware."""
    array = DiagnosticArray()
    array.header.stamp = stamp
    for item in items:
        status = DiagnosticStatus(
            level=bytes([int(item.level)]),
            name=item.name,
            message=item.message,
            hardware_id=hardware_id,
        )
        status.values = [KeyValue(key=k, value=v) for k, v in item.values]
        array.status.append(status)
    return array


def battery_message(
    *, stamp: Time, voltage_v: float, fraction: float, low: bool, design_capacity_ah: float
) -> BatteryState:
    """A ``sensor_msgs/BatteryState`` of a LiPo pack of which only the voltage is measured."""
    battery = BatteryState(
        voltage=float(voltage_v),
        current=math.nan,
        charge=math.nan,
        capacity=math.nan,
        design_capacity=design_capacity_ah,
        percentage=float(fraction),
        power_supply_status=BatteryState.POWER_SUPPLY_STATUS_DISCHARGING,
        power_supply_health=BatteryState.POWER_SUPPLY_HEALTH_DEAD
        if low
        else BatteryState.POWER_SUPPLY_HEALTH_GOOD,
        power_supply_technology=BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO,
        present=True,
    )
    battery.header.stamp = stamp
    return battery


def joint_state_message(
    *,
    stamp: Time,
    names: Sequence[str],
    position_rad: Sequence[float] | NDArray[np.float64],
    velocity_rad_s: Sequence[float] | NDArray[np.float64],
    effort_nm: Sequence[float] | NDArray[np.float64] = (),
) -> JointState:
    """A ``sensor_msgs/JointState`` of the wheels (positions not wrapped)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in position_rad]
    msg.velocity = [float(v) for v in velocity_rad_s]
    msg.effort = [float(v) for v in effort_nm]
    return msg


def tf_broadcaster(node: Node) -> Any | None:
    """A ``tf2_ros.TransformBroadcaster`` of the node, or None (logged) where tf2_ros is missing.

    tf2_ros comes with a full ROS 2 install, not with the PyPI wheels.
    """
    try:
        from tf2_ros import TransformBroadcaster  # noqa: PLC0415
    except ImportError as missing:
        node.get_logger().info(f"TF is off: tf2_ros missing ({missing})")
        return None
    return TransformBroadcaster(node)


def contract_publisher(node: Node, msg_type: Any, topic: Topic, **kwargs: Any) -> Publisher:
    """A publisher on a contract topic, with its name and its QoS (the contract's)."""
    return node.create_publisher(msg_type, topic.name, qos_profile(topic.qos), **kwargs)


def contract_subscription(
    node: Node, msg_type: Any, topic: Topic, callback: Callable[[Any], None], **kwargs: Any
) -> Subscription:
    """A subscription to a contract topic: its name and its QoS."""
    return node.create_subscription(
        msg_type, topic.name, callback, qos_profile(topic.qos), **kwargs
    )


#: Nodes that subscribe to commands to record them, not to act on them (rosbag2's and ours).
COMMAND_OBSERVERS = frozenset({"mecanum_record", "rosbag2_recorder"})


def is_command_consumer(node_name: str) -> bool:
    """True for a subscriber that may act on commands: a named node that is not a recorder.

    Hidden nodes (``_ros2cli_*`` of ``ros2 topic echo``) and endpoints whose node is not known
    yet (rmw reports ``_NODE_NAME_UNKNOWN_`` until the node's discovery data arrives) are not.
    """
    return bool(node_name) and not node_name.startswith("_") and node_name not in COMMAND_OBSERVERS


class CommandHandshake:
    """Whether a consumer of a reliable command publisher hears it: one acknowledged probe.

    Seeing a subscriber means this end matched it; over a lossy link, or when a participant's
    discovery data is lost on a loaded machine (resent up to 3 s later), the subscriber may not
    have matched this publisher yet and drops every command meanwhile. A recorder on this host
    does not count: it matches at once and would acknowledge for a drive that cannot hear us
    yet. :meth:`check` publishes one zero command (the probe) once a consumer
    (:func:`is_command_consumer`) is matched, then is true once every matched subscriber
    acknowledged it: a reliable subscriber acknowledges only a publisher it has matched, and the
    probe is resent until it does. A fresh probe is published every :attr:`REPROBE_S` until then:
    a subscriber that matched after the probe was written (a recorder on the other host, over a
    slow link) never received it, and a two-host run once waited 30 s for its acknowledgement
    (CI, 2026-12-22, 50 ms delay each way); a new probe is sent to every subscriber matched now.

    Args:
        node: The node of the publisher (its graph tells who subscribes).
        publisher: The command publisher (reliable).
        probe: The probe, a zero command of the publisher's type. None: no probe, heard once a
            consumer is matched (lockstep, where each command answers a state and a reliable
            writer resends what the consumer missed).
    """

    REPROBE_S = 1.0
    """Seconds without every acknowledgement after which a fresh probe is published."""

    def __init__(self, node: Node, publisher: Publisher, probe: Any | None) -> None:
        self._node = node
        self._publisher = publisher
        self._probe = probe
        self._sent = False
        self._sent_at_s = 0.0
        self.heard = False

    def consumer_matched(self) -> bool:
        """True when the graph shows a consumer and this publisher matched every subscriber."""
        subscribers = self._node.get_subscriptions_info_by_topic(self._publisher.topic_name)
        if not any(is_command_consumer(info.node_name) for info in subscribers):
            return False
        return self._publisher.get_subscription_count() >= len(subscribers)

    def check(self) -> bool:
        """True once a consumer acknowledged the probe (call as often as needed)."""
        if self.heard:
            return True
        if not self._sent:
            # A probe sent before the consumer matched would never reach it (volatile), and an
            # acknowledgement by the others alone would say nothing about it.
            if not self.consumer_matched():
                return False
            if self._probe is None:
                self.heard = True
                return True
            self._publisher.publish(self._probe)
            self._sent, self._sent_at_s = True, time.monotonic()
            return False
        self.heard = self._publisher.wait_for_all_acked(Duration(seconds=0))
        if not self.heard and time.monotonic() - self._sent_at_s >= self.REPROBE_S:
            self._sent = False  # the next check publishes a fresh probe to whoever is matched
        return self.heard


def subscribe_once_heard(
    node: Node,
    handshake: CommandHandshake,
    subscribe: Callable[[], Subscription],
    *,
    waiting: str,
    period_s: float = 0.02,
) -> None:
    """Create a subscription only once ``handshake`` is heard: readiness passed up a chain.

    ``mecanum_drive`` takes ``/cmd_vel`` only once the consumer of its ``/wheel_commands`` (the
    simulator, ``mecanum_hw``) acknowledged a probe, so a tracker that waits for a consumer of
    ``/cmd_vel`` starts only when the whole chain to the wheels hears it. Until then commands
    would move nothing while the reference moved on (a simulator whose discovery of the drive
    came 2.3 s late left a paced run 50 mm behind). Polled on the steady clock (simulated time
    may not run yet); ``waiting`` is logged every few seconds meanwhile.
    """
    steady = Clock(clock_type=ClockType.STEADY_TIME)

    def poll() -> None:
        if not handshake.check():
            node.get_logger().info(waiting, throttle_duration_sec=3.0)
            return
        timer.cancel()
        subscribe()

    timer = node.create_timer(period_s, poll, clock=steady)
