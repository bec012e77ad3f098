"""mecanum_record and BagRecorder: every published message ends up in a readable bag, over DDS."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.bags import independent_messages, odom_x, read_back
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

from mecanum_bringup.recorder import BagSink

STORE = get_typestore(Stores.ROS2_JAZZY)

import helpers.ros as ros_helpers  # noqa: E402 (skips the module without rclpy)
from geometry_msgs.msg import Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from mecanum_bringup.recorder_node import BagRecorder, RecorderNode  # noqa: E402

pytestmark = pytest.mark.ros


def _publish_when_matched(harness, publisher, messages, recorder_counts, topic) -> None:
    assert harness.spin_until(lambda: publisher.get_subscription_count() > 0, 15.0), (
        f"the recorder never subscribed to {topic}"
    )
    for msg in messages:
        publisher.publish(msg)
        harness.executor.spin_once(timeout_sec=0)
    assert harness.spin_until(lambda: recorder_counts().get(topic, 0) >= len(messages), 15.0)


def test_recorded_equals_published_and_late_topics_join(tmp_path):
    bag = tmp_path / "bag"
    with ros_helpers.ros_harness() as h:
        rec_node = h.node("recorder_host")
        recorder = BagRecorder(
            rec_node, ["/odom", "/cmd_vel", "/imu", "/trajectory/status"], bag, poll_period_s=0.1
        )
        pub_node = h.node("publisher")
        qos = QoSProfile(depth=2000)
        odom_pub = pub_node.create_publisher(Odometry, "/odom", qos)
        cmd_pub = pub_node.create_publisher(TwistStamped, "/cmd_vel", qos)
        other_pub = pub_node.create_publisher(String, "/not_recorded", qos)
        recorder.start()
        odoms = []
        for i in range(1500):
            m = Odometry()
            m.header.frame_id = "odom"
            m.header.stamp.sec = i
            m.pose.pose.position.x = float(i)
            odoms.append(m)
        cmds = [TwistStamped() for _ in range(300)]
        for i, c in enumerate(cmds):
            c.twist.linear.x = i * 0.01
        _publish_when_matched(h, odom_pub, odoms, recorder.counts, "/odom")
        _publish_when_matched(h, cmd_pub, cmds, recorder.counts, "/cmd_vel")
        other_pub.publish(String(data="x"))
        # a topic that appears only now is picked up by the graph poll
        h.spin_for(0.3)
        imu_pub = pub_node.create_publisher(Imu, "/imu", qos)
        imus = [Imu() for _ in range(200)]
        _publish_when_matched(h, imu_pub, imus, recorder.counts, "/imu")
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        status_pub = pub_node.create_publisher(String, "/trajectory/status", latched)
        status_pub.publish(String(data='{"state": "done"}'))  # before the recorder subscribes
        assert h.spin_until(lambda: recorder.counts().get("/trajectory/status", 0) == 1, 15.0)
        counts = recorder.stop()
        assert recorder.stop() == {}  # idempotent
    assert counts == {"/odom": 1500, "/cmd_vel": 300, "/imu": 200, "/trajectory/status": 1}
    back = read_back(bag)
    assert [m.pose.pose.position.x for m in back["/odom"]] == [float(i) for i in range(1500)]
    assert [m.header.stamp.sec for m in back["/odom"]] == list(range(1500))
    assert back["/cmd_vel"][-1].twist.linear.x == pytest.approx(2.99)
    assert back["__types__"][0]["/cmd_vel"] == "geometry_msgs/msg/TwistStamped"
    assert "/not_recorded" not in back
    assert back["/trajectory/status"][0].data == '{"state": "done"}'


def test_recorder_node_parameters_and_plain_twist(tmp_path):
    bag = tmp_path / "bag2"
    with ros_helpers.ros_harness() as h:
        node = h.add(
            RecorderNode(
                context=h.context,
                parameter_overrides=[
                    Parameter("topics", value=["/cmd_vel"]),
                    Parameter("output", value=str(bag)),
                    Parameter("storage", value="sqlite3"),
                    Parameter("poll_period_s", value=0.1),
                ],
            )
        )
        pub = h.node("pub").create_publisher(Twist, "/cmd_vel", 100)
        msgs = [Twist() for _ in range(50)]
        _publish_when_matched(h, pub, msgs, node.recorder.counts, "/cmd_vel")
    # leaving the harness destroyed the node, which closed the bag
    back = read_back(bag)
    assert len(back["/cmd_vel"]) == 50
    assert back["__types__"][0]["/cmd_vel"] == "geometry_msgs/msg/Twist"
    assert "sqlite3" in (bag / "metadata.yaml").read_text()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_to_mecanum_record_leaves_every_message_in_a_readable_bag(tmp_path, sig):
    bag = tmp_path / "bag"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mecanum_bringup.recorder_node",
            "/odom",
            "-o",
            str(bag),
            "--poll-period",
            "0.1",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    try:
        with ros_helpers.ros_harness() as h:
            pub = h.node("pub").create_publisher(Odometry, "/odom", QoSProfile(depth=1000))
            assert h.spin_until(lambda: pub.get_subscription_count() > 0, 30.0), "no recorder"
            for i in range(800):
                m = Odometry()
                m.pose.pose.position.y = float(i)
                pub.publish(m)
                if i % 100 == 0:
                    time.sleep(0.01)
            # reliable delivery: wait until the recorder acknowledged everything
            assert pub.wait_for_all_acked(timeout=Duration(seconds=10.0))
            proc.send_signal(sig)
            _, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert "800 messages" in stderr
    back = read_back(bag)
    assert [m.pose.pose.position.y for m in back["/odom"]] == [float(i) for i in range(800)]


def _recorder(bag: Path, storage: str) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "mecanum_bringup.recorder_node", "/odom", "-o", str(bag)]
    command += ["--storage", storage, "--poll-period", "0.1"]
    return subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ)
    )


@pytest.mark.parametrize(("storage", "seed"), [("mcap", 1), ("mcap", 2), ("sqlite3", 3)])
def test_sigkill_loses_at_most_the_last_second_and_reindex_repairs(tmp_path, storage, seed):
    """Kill -9 at a seeded random moment: everything published over 1 s before is on disk."""
    rng = random.Random(seed)
    run_s = rng.uniform(1.5, 4.0)
    bag = tmp_path / "bag"
    proc = _recorder(bag, storage)
    sent: list[float] = []  # wall time of publishing message i (its x)
    try:
        with ros_helpers.ros_harness() as h:
            latched = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            pub = h.node("pub").create_publisher(Odometry, "/odom", latched)
            assert h.spin_until(lambda: pub.get_subscription_count() > 0, 30.0), "no recorder"
            start = time.monotonic()
            while time.monotonic() - start < run_s:
                m = Odometry()
                m.pose.pose.position.x = float(len(sent))
                pub.publish(m)
                sent.append(time.monotonic())
                time.sleep(0.004)
            proc.send_signal(signal.SIGKILL)
            killed_at = time.monotonic()
            proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not (bag / "metadata.yaml").exists()  # killed: nothing was closed
    on_disk = [odom_x(d) for _, d in independent_messages(bag).get("/odom", [])]
    must_have = sum(1 for t in sent if t <= killed_at - 1.0)
    assert on_disk == [float(i) for i in range(len(on_disk))]  # a gap-free prefix
    assert len(on_disk) >= must_have, (len(on_disk), must_have, len(sent))
    # mecanum_record --reindex makes it a bag every reader opens, with the same messages.
    done = subprocess.run(
        [sys.executable, "-m", "mecanum_bringup.recorder_node", "--reindex", str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert f"/odom: {len(on_disk)}" in done.stdout
    with RosbagsReader(bag) as reader:
        assert reader.message_count == len(on_disk)
        (qos,) = reader.connections[0].ext.offered_qos_profiles  # the publisher's, as offered
        assert (qos.reliability.name, qos.durability.name) == ("RELIABLE", "TRANSIENT_LOCAL")
    if storage == "mcap":
        from mcap.reader import make_reader  # noqa: PLC0415

        with next(bag.glob("*.mcap")).open("rb") as file:
            summary = make_reader(file).get_summary()
        assert summary is not None
        assert summary.statistics.message_count == len(on_disk)


def test_reindex_of_nothing_recoverable_is_one_line_and_exit_1(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    done = subprocess.run(
        [sys.executable, "-m", "mecanum_bringup.recorder_node", "--reindex", str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 1
    assert done.stderr.strip().count("\n") == 0
    assert "nothing recoverable" in done.stderr


def test_mecanum_record_help():
    done = subprocess.run(
        [sys.executable, "-m", "mecanum_bringup.recorder_node", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0
    assert "--storage" in done.stdout and "--output" in done.stdout


def test_topic_of_a_type_unknown_to_the_typestore_is_skipped(tmp_path, monkeypatch):
    known = BagSink.knows_type
    monkeypatch.setattr(
        BagSink, "knows_type", staticmethod(lambda t: t != "sensor_msgs/msg/Imu" and known(t))
    )
    with ros_helpers.ros_harness() as h:
        node = h.node("recorder_host")
        recorder = BagRecorder(node, ["/imu", "/odom"], tmp_path / "bag", poll_period_s=0.1)
        pub = h.node("pub")
        imu_pub = pub.create_publisher(Imu, "/imu", 10)
        odom_pub = pub.create_publisher(Odometry, "/odom", 10)
        recorder.start()
        _publish_when_matched(h, odom_pub, [Odometry() for _ in range(5)], recorder.counts, "/odom")
        h.spin_for(0.5)  # several graph polls
        assert imu_pub.get_subscription_count() == 0
        counts = recorder.stop()
    assert counts == {"/odom": 5}
