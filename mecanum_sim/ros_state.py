"""The simulator's state as ROS messages: /clock, joint_states, ground_truth/odom and imu.

The messages are built once and refilled for every state (at lockstep speed, building messages
costs more than the physics); the publishers have no QoS-event handlers, each of which would be
one more waitable for the executor to poll on every spin.
"""

from __future__ import annotations

from nav_msgs.msg import Odometry
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState

from mecanum_description.interfaces import CLOCK, GROUND_TRUTH_ODOM, IMU, JOINT_STATES
from mecanum_kinematics.noise import ImuNoise
from mecanum_kinematics.ros_convert import (
    contract_publisher,
    fill_imu,
    fill_odometry,
    seconds_to_stamp,
)
from mecanum_sim.stepper import SimNodeConfig, SimState


class SimStatePublisher:
    """Publishes one :class:`~mecanum_sim.stepper.SimState` on the simulator's topics."""

    def __init__(self, node: Node, config: SimNodeConfig) -> None:
        events = PublisherEventCallbacks(use_default_callbacks=False)
        self.joint_pub = contract_publisher(node, JointState, JOINT_STATES, event_callbacks=events)
        self._odom_pub = contract_publisher(
            node, Odometry, GROUND_TRUTH_ODOM, event_callbacks=events
        )
        self._imu_pub = contract_publisher(node, Imu, IMU, event_callbacks=events)
        self._clock_pub = contract_publisher(node, ClockMsg, CLOCK, event_callbacks=events)
        self._joint = JointState(name=list(config.joint_names))
        self._odom = Odometry()
        # The gyro's variance as robot.yaml's estimation: section states it (robot_localization
        # and the drive's filter weigh the rate by it).
        self._imu = Imu(
            angular_velocity_covariance=ImuNoise().rate_covariance_3x3(config.publish_rate_hz)
        )
        self._imu.header.frame_id = config.frame(config.imu_frame_id)
        self._clock = ClockMsg()
        self._odom_frame = config.frame(config.odom_frame_id)
        self._base_frame = config.frame(config.base_frame_id)

    def publish(self, s: SimState) -> None:
        """Publish the state for ``s.time_s``, every message stamped with it."""
        stamp = seconds_to_stamp(s.time_s)
        self._clock.clock = stamp
        self._clock_pub.publish(self._clock)
        self._joint.header.stamp = stamp
        self._joint.position = s.wheel_positions.tolist()
        self._joint.velocity = s.wheel_velocities.tolist()
        self.joint_pub.publish(self._joint)
        self._odom_pub.publish(
            fill_odometry(
                self._odom,
                stamp=stamp,
                frame_id=self._odom_frame,
                child_frame_id=self._base_frame,
                pose_xyyaw=s.pose,
                twist_body=s.body_twist,
            )
        )
        self._imu_pub.publish(
            fill_imu(
                self._imu,
                stamp=stamp,
                orientation_xyzw=s.imu.orientation,
                gyro_rad_s=s.imu.gyro,
                accel_m_s2=s.imu.accel,
            )
        )
