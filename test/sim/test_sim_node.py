"""The mecanum_sim node over DDS: topics, stamps, lockstep, time-outs, reset, bad models."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.ros import ros_harness

from mecanum_description.errors import MecanumError
from mecanum_description.interfaces import CLOCK, GROUND_TRUTH_ODOM, IMU, JOINT_STATES
from mecanum_kinematics.ros_convert import qos_profile, seconds_to_stamp, stamp_to_seconds

pytestmark = pytest.mark.ros

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from mecanum_sim.sim_node import MecanumSimNode, main  # noqa: E402

NAMES = ["wheel_fl_joint", "wheel_fr_joint", "wheel_rl_joint", "wheel_rr_joint"]


def _params(**values: object) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Responder:
    """Answers each /joint_states with a /wheel_commands stamped alike (reversed name order)."""

    def __init__(self, node, speeds: list[float]) -> None:
        self.speeds = speeds
        self.pub = node.create_publisher(JointState, "/wheel_commands", 10)
        self.states: list[JointState] = []
        node.create_subscription(
            JointState, "/joint_states", self._on_state, qos_profile(JOINT_STATES.qos)
        )

    def _on_state(self, msg: JointState) -> None:
        self.states.append(msg)
        cmd = JointState()
        cmd.header.stamp = msg.header.stamp
        cmd.name = list(reversed(NAMES))
        cmd.velocity = list(reversed(self.speeds))
        self.pub.publish(cmd)


def _run_lockstep(
    steps: int, speeds: list[float], **extra: object
) -> tuple[list[JointState], list[Odometry]]:
    with ros_harness() as h:
        h.add(
            MecanumSimNode(
                context=h.context,
                parameter_overrides=_params(lockstep=True, lockstep_timeout=5.0, **extra),
            )
        )
        helper = h.node("responder")
        responder = Responder(helper, speeds)
        odoms: list[Odometry] = []
        helper.create_subscription(
            Odometry, "/ground_truth/odom", odoms.append, qos_profile(GROUND_TRUTH_ODOM.qos)
        )
        assert h.spin_until(lambda: len(responder.states) > steps, timeout_s=30.0)
        h.spin_for(0.1)
        return responder.states[: steps + 1], odoms


def test_lockstep_steps_once_per_command_and_is_deterministic() -> None:
    speeds = [4.0, 4.0, 4.0, 4.0]
    states_a, odoms = _run_lockstep(60, speeds)
    stamps = [stamp_to_seconds(s.header.stamp) for s in states_a]
    np.testing.assert_allclose(stamps, np.arange(len(stamps)) * 0.01, atol=1e-9)
    assert [s.name for s in states_a[:1]] == [NAMES]
    # The robot moved forward: all wheels turned at the commanded speed after the spin-up.
    np.testing.assert_allclose(states_a[-1].velocity, speeds, rtol=0.02)
    odom_stamps = {stamp_to_seconds(o.header.stamp) for o in odoms}
    assert set(stamps) <= odom_stamps
    assert odoms[-1].pose.pose.position.x > 0.05
    assert odoms[-1].header.frame_id == "odom" and odoms[-1].child_frame_id == "base_link"
    states_b, _ = _run_lockstep(60, speeds)
    for a, b in zip(states_a, states_b, strict=True):
        assert a.header.stamp == b.header.stamp
        assert list(a.position) == list(b.position)


def test_realistic_robot_reports_register_units_and_is_reproducible_from_its_seed() -> None:
    speeds = [3.0, 3.0, 3.0, 3.0]
    states_a, _ = _run_lockstep(40, speeds, realism="realistic", seed=4)
    tick, unit = 2.0 * math.pi / 4096.0, 0.229 * 2.0 * math.pi / 60.0
    positions = np.array([s.position for s in states_a])
    velocities = np.array([s.velocity for s in states_a])
    np.testing.assert_allclose(positions / tick, np.round(positions / tick), atol=1e-6)
    np.testing.assert_allclose(velocities / unit, np.round(velocities / unit), atol=1e-6)
    states_b, _ = _run_lockstep(40, speeds, realism="realistic", seed=4)
    assert [list(s.position) for s in states_a] == [list(s.position) for s in states_b]
    states_c, _ = _run_lockstep(40, speeds, realism="realistic", seed=5)
    assert [list(s.position) for s in states_a] != [list(s.position) for s in states_c]


def test_lockstep_ignores_stale_commands_and_times_out_with_a_warning() -> None:
    with ros_harness() as h:
        h.add(
            MecanumSimNode(
                context=h.context,
                parameter_overrides=_params(lockstep=True, lockstep_timeout=0.3),
            )
        )
        helper = h.node("stale")
        pub = helper.create_publisher(JointState, "/wheel_commands", 10)
        states: list[JointState] = []
        helper.create_subscription(
            JointState, "/joint_states", states.append, qos_profile(JOINT_STATES.qos)
        )
        assert h.spin_until(lambda: len(states) >= 1, timeout_s=10.0)
        t0 = time.monotonic()
        # A command stamped in the future (not the current state) must not release a step.
        stale = JointState(name=NAMES, velocity=[1.0] * 4)
        stale.header.stamp = seconds_to_stamp(5.0)
        for _ in range(5):
            pub.publish(stale)
            h.spin_for(0.03)
        assert len(states) == 1
        # After one time-out the same state again (it may have been lost: best effort), after a
        # second one the next step, released by the time-outs, not by the stale commands.
        assert h.spin_until(lambda: len(states) >= 2, timeout_s=5.0)
        assert time.monotonic() - t0 >= 0.25
        assert stamp_to_seconds(states[1].header.stamp) == 0.0
        assert h.spin_until(lambda: len(states) >= 3, timeout_s=5.0)
        assert time.monotonic() - t0 >= 0.55
        assert stamp_to_seconds(states[2].header.stamp) == pytest.approx(0.01)


def test_lockstep_answers_a_state_published_again() -> None:
    # A state answered only on its second publication (the first was "lost") releases the step.
    with ros_harness() as h:
        h.add(
            MecanumSimNode(
                context=h.context,
                parameter_overrides=_params(lockstep=True, lockstep_timeout=1.0),
            )
        )
        helper = h.node("late")
        pub = helper.create_publisher(JointState, "/wheel_commands", 10)
        states: list[JointState] = []
        helper.create_subscription(
            JointState, "/joint_states", states.append, qos_profile(JOINT_STATES.qos)
        )
        assert h.spin_until(lambda: len(states) >= 2, timeout_s=10.0)
        assert states[0].header.stamp == states[1].header.stamp
        answer = JointState(name=NAMES, velocity=[0.0] * 4)
        answer.header.stamp = states[1].header.stamp
        pub.publish(answer)
        assert h.spin_until(lambda: len(states) >= 3, timeout_s=0.8)  # before the 2nd time-out
        assert stamp_to_seconds(states[2].header.stamp) == pytest.approx(0.01)


def test_paced_mode_publishes_every_topic_stamped_alike_and_zeroes_after_cmd_timeout() -> None:
    with ros_harness() as h:
        h.add(
            MecanumSimNode(
                context=h.context,
                parameter_overrides=_params(real_time_factor=2.0, cmd_timeout=0.3),
            )
        )
        helper = h.node("listener")
        got: dict[str, list] = {"joint": [], "odom": [], "imu": [], "clock": []}
        helper.create_subscription(
            JointState, "/joint_states", got["joint"].append, qos_profile(JOINT_STATES.qos)
        )
        helper.create_subscription(
            Odometry, "/ground_truth/odom", got["odom"].append, qos_profile(GROUND_TRUTH_ODOM.qos)
        )
        helper.create_subscription(Imu, "/imu", got["imu"].append, qos_profile(IMU.qos))
        helper.create_subscription(Clock, "/clock", got["clock"].append, qos_profile(CLOCK.qos))
        pub = helper.create_publisher(JointState, "/wheel_commands", 10)
        assert h.spin_until(lambda: all(len(v) >= 3 for v in got.values()), timeout_s=10.0)
        cmd = JointState(name=NAMES, velocity=[3.0] * 4)
        pub.publish(cmd)
        assert h.spin_until(
            lambda: got["joint"] and got["joint"][-1].velocity[0] > 2.5, timeout_s=5.0
        )
        # No further command: after cmd_timeout (sim time) the wheels stop.
        assert h.spin_until(lambda: abs(got["joint"][-1].velocity[0]) < 0.05, timeout_s=5.0)
        h.spin_for(0.5)  # let the chassis stop rocking after the stop
        imu = got["imu"][-1]
        assert imu.header.frame_id == "imu_link"
        assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.2)
        stamps = {
            k: {stamp_to_seconds(m.header.stamp if k != "clock" else m.clock) for m in v}
            for k, v in got.items()
        }
        common = stamps["joint"] & stamps["odom"] & stamps["imu"] & stamps["clock"]
        assert len(common) >= 3
        period_ms = np.diff(sorted(stamps["joint"])) * 1e3
        np.testing.assert_allclose(period_ms, 10.0, atol=1e-6)


def test_reset_service_puts_the_robot_back_at_the_initial_pose() -> None:
    with ros_harness() as h:
        h.add(
            MecanumSimNode(
                context=h.context,
                parameter_overrides=_params(
                    real_time_factor=5.0, initial_x=1.0, initial_y=-0.5, initial_yaw=math.pi / 2
                ),
            )
        )
        helper = h.node("client")
        odoms: list[Odometry] = []
        helper.create_subscription(
            Odometry, "/ground_truth/odom", odoms.append, qos_profile(GROUND_TRUTH_ODOM.qos)
        )
        pub = helper.create_publisher(JointState, "/wheel_commands", 10)
        assert h.spin_until(lambda: len(odoms) >= 2, timeout_s=10.0)
        assert odoms[-1].pose.pose.position.x == pytest.approx(1.0, abs=1e-3)
        assert odoms[-1].pose.pose.position.y == pytest.approx(-0.5, abs=1e-3)
        for _ in range(20):
            pub.publish(JointState(name=NAMES, velocity=[5.0] * 4))
            h.spin_for(0.02)
        assert odoms[-1].pose.pose.position.y > -0.5 + 0.01  # heading +y: drove along +y
        client = helper.create_client(Trigger, "/mecanum_sim/reset")
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(Trigger.Request())
        assert h.spin_until(future.done, timeout_s=5.0)
        assert future.result().success
        count = len(odoms)
        assert h.spin_until(lambda: len(odoms) > count, timeout_s=5.0)
        first_after = next(o for o in odoms[count - 1 :] if stamp_to_seconds(o.header.stamp) < 0.05)
        assert first_after.pose.pose.position.y == pytest.approx(-0.5, abs=1e-3)


def test_a_model_that_fails_to_load_exits_1_with_the_file_and_mujocos_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "broken.urdf.xacro"
    bad.write_text(
        '<robot name="r"><link name="base_link"><inertial><mass value="-1"/>'
        "</inertial></link></robot>"
    )
    status = main(["mecanum_sim", "--ros-args", "-p", f"xacro_file:={bad}"])
    err = capsys.readouterr().err
    assert status == 1
    assert str(bad) in err
    assert err.startswith("error: ")
    assert len(err.strip().splitlines()) == 1


def test_bad_parameter_is_a_clear_error() -> None:
    with ros_harness() as h, pytest.raises(MecanumError, match="publish_rate"):
        MecanumSimNode(context=h.context, parameter_overrides=_params(publish_rate=-5.0))
