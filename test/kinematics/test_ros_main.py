"""The entry point every node process shares: its executor, signals, configuration errors."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")

from helpers.ros import ros_harness
from rcl_interfaces.srv import GetParameters

from mecanum_description.errors import MecanumError
from mecanum_kinematics.ros_main import EXECUTOR_VARIABLE, make_executor

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent


@pytest.fixture
def context():
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415

    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize(
    ("value", "kind"), [("", "EventsExecutor"), ("events", "EventsExecutor"), ("single", "Single")]
)
def test_the_executor_is_chosen_by_the_environment(monkeypatch, context, value, kind):
    monkeypatch.setenv(EXECUTOR_VARIABLE, value)
    executor = make_executor(context)
    try:
        assert kind in type(executor).__name__
    finally:
        executor.shutdown()


def test_an_unknown_executor_is_a_clear_error(monkeypatch, context):
    monkeypatch.setenv(EXECUTOR_VARIABLE, "multi")
    with pytest.raises(MecanumError, match="expected one of single, events"):
        make_executor(context)
    monkeypatch.delenv(EXECUTOR_VARIABLE)
    executor = make_executor(context)
    assert type(executor).__name__ == "EventsExecutor"  # the default
    executor.shutdown()


@pytest.mark.parametrize("executor", ["events", "single"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_node_process_serves_then_ends_cleanly_on_a_signal(executor, sig, tmp_path):
    """On both executors the drive answers its parameter service (callbacks run) and a signal
    ends it at once with status 0."""
    env = {**os.environ, EXECUTOR_VARIABLE: executor, "ROS_LOG_DIR": str(tmp_path)}
    drive = subprocess.Popen(
        [str(BIN / "mecanum_drive")], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    try:
        with ros_harness() as ros:
            node = ros.node("probe")
            client = node.create_client(GetParameters, "/mecanum_drive/get_parameters")
            assert client.wait_for_service(timeout_sec=20.0), "the drive never served"
            future = client.call_async(GetParameters.Request(names=["cmd_timeout"]))
            assert ros.spin_until(future.done, timeout_s=10.0), f"no callback ran ({executor})"
            assert future.result().values[0].double_value > 0.0
        drive.send_signal(sig)
        assert drive.wait(timeout=5.0) == 0
    finally:
        if drive.poll() is None:
            drive.kill()
            drive.wait()
