"""``mecanum_teleop``: the key and joystick mapping (pure), and the node driven by a person in a
real terminal (tmux: send-keys, capture-pane) steering the simulated robot."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from mecanum_bringup.run_plan import robot_description, usable_wheel_speed_rad_s
from mecanum_bringup.teleop import (
    JoyMapping,
    KeyTeleop,
    TeleopError,
    TeleopLimits,
    joy_twist,
    limits_for,
)

ROBOT, GEOMETRY = robot_description(None)
LIMITS = TeleopLimits(0.22, 2.84, usable_wheel_speed_rad_s(ROBOT), GEOMETRY)


def test_limits_come_from_robot_yaml_and_parameters_only_lower_them():
    lim = ROBOT.limits
    wheel = usable_wheel_speed_rad_s(ROBOT)
    robot = limits_for(lim.max_linear_speed_m_s, lim.max_angular_speed_rad_s, wheel, GEOMETRY)
    assert (robot.max_linear_speed_m_s, robot.max_angular_speed_rad_s) == (0.22, 2.84)
    slower = limits_for(0.22, 2.84, wheel, GEOMETRY, linear_m_s=0.1)
    assert (slower.max_linear_speed_m_s, slower.max_angular_speed_rad_s) == (0.1, 2.84)
    with pytest.raises(TeleopError, match="'max_angular_speed' = 5 exceeds the robot's limit"):
        limits_for(0.22, 2.84, wheel, GEOMETRY, angular_rad_s=5.0)


def test_keys_give_holonomic_motions_at_one_speed():
    keys = KeyTeleop(LIMITS, speed_fraction=0.5)
    expected = {"i": (1, 0), ",": (-1, 0), "j": (0, 1), "l": (0, -1)}
    for key, (sx, sy) in expected.items():
        assert keys.press(key, 0.0)
        vx, vy, wz = keys.twist(0.1)
        assert (np.sign(vx), np.sign(vy), wz) == (sx, sy, 0.0), key
        assert math.hypot(vx, vy) == pytest.approx(0.11)
    keys.press("u", 0.0)
    vx, vy, _ = keys.twist(0.0)
    assert vx == pytest.approx(vy) and math.hypot(vx, vy) == pytest.approx(0.11)  # diagonal
    keys.press("q", 0.0)
    # Turn left = counter-clockwise; half of 2.84 rad/s asks the wheels for more than they have
    # (wz L / R), so the turn is scaled down to the wheel-speed limit.
    wheel_bound = LIMITS.max_wheel_speed_rad_s * GEOMETRY.wheel_radius / (GEOMETRY.lx + GEOMETRY.ly)
    assert keys.twist(0.0) == (0.0, 0.0, pytest.approx(min(1.42, wheel_bound)))
    assert keys.press("e", 0.0) == "turn right" and keys.twist(0.0)[2] < 0.0


def test_release_timeout_stop_keys_and_speed_steps():
    keys = KeyTeleop(LIMITS, speed_fraction=0.5, key_timeout_s=0.5)
    keys.press("j", 10.0)
    assert keys.twist(10.4)[1] > 0.0
    assert keys.twist(10.6) == (0.0, 0.0, 0.0) and keys.motion(10.6) == "stopped"
    keys.press("j", 11.0)
    assert keys.press(" ", 11.1) == "stop" and keys.twist(11.1) == (0.0, 0.0, 0.0)
    for _ in range(20):
        keys.press("+", 0.0)
    assert keys.speed_fraction == 1.0
    for _ in range(20):
        keys.press("-", 0.0)
    assert keys.speed_fraction == pytest.approx(0.1)
    assert keys.press("z", 0.0) == ""
    with pytest.raises(TeleopError, match="key_timeout"):
        KeyTeleop(LIMITS, key_timeout_s=0.0)


def test_full_speed_keeps_every_wheel_within_its_limit_and_the_direction():
    keys = KeyTeleop(LIMITS, speed_fraction=1.0)
    for key in "iujlomq.":
        keys.press(key, 0.0)
        twist = np.array(keys.twist(0.0))
        wheels = GEOMETRY.wheel_speeds_from_twist(twist)
        assert np.abs(wheels).max() <= LIMITS.max_wheel_speed_rad_s + 1e-9, key
    keys.press("u", 0.0)
    vx, vy, _ = keys.twist(0.0)
    assert vx == pytest.approx(vy)  # scaled as a whole: still 45 degrees


def test_joy_needs_the_deadman_button_and_maps_the_axes():
    mapping = JoyMapping()
    axes = [0.5, 1.0, 0.0, -0.25, 0.0, 0.0]
    buttons = [0] * 8
    assert joy_twist(axes, buttons, mapping, LIMITS) == (0.0, 0.0, 0.0)
    buttons[4] = 1
    vx, vy, wz = joy_twist(axes, buttons, mapping, LIMITS)
    assert vx > 0.0 and vy > 0.0 and wz < 0.0  # up = forward, left = strafe left
    assert vx == pytest.approx(2 * vy)
    with pytest.raises(TeleopError, match="axes"):
        joy_twist([0.0], [1] * 8, mapping, LIMITS)


# ---------------------------------------------------------------------------------------------
# A person at a terminal: tmux runs mecanum_teleop; keys drive the simulated robot.

BIN = Path(sys.executable).parent


def _status(socket: str) -> str:
    """The teleop's status line: the last non-empty line of the terminal."""
    lines = [line for line in _tmux(socket, "capture-pane", "-p", "-t", "teleop").splitlines()]
    return next((line.strip() for line in reversed(lines) if line.strip()), "")


def _tmux(socket: str, *args: str) -> str:
    done = subprocess.run(
        ["tmux", "-L", socket, *args], capture_output=True, text=True, timeout=20, check=False
    )
    return done.stdout


@pytest.fixture
def robot_in_sim(tmp_path):
    """``mecanum_sim`` (paced) and ``mecanum_drive`` as processes, parameters as a launch has."""
    pytest.importorskip("rclpy")
    from mecanum_bringup.run_plan import SimRunOptions, plan_sim_run  # noqa: PLC0415
    from mecanum_sim.stepper import SIM_PARAMS  # noqa: PLC0415

    params = plan_sim_run(SimRunOptions(lockstep=False), sim_specs=SIM_PARAMS)
    drive = {**params["mecanum_drive"], "use_sim_time": True, "use_stamped_cmd_vel": False}
    files = {}
    for name, values in (("mecanum_sim", params["mecanum_sim"]), ("mecanum_drive", drive)):
        files[name] = tmp_path / f"{name}.yaml"
        files[name].write_text(yaml.safe_dump({name: {"ros__parameters": values}}))
    processes = [
        subprocess.Popen(
            [str(BIN / name), "--ros-args", "--params-file", str(path)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for name, path in files.items()
    ]
    yield
    for process in processes:
        process.terminate()
    for process in processes:
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()


@pytest.mark.slow
@pytest.mark.ros
def test_a_person_strafes_the_robot_left_then_stops_it(robot_in_sim, tmp_path):
    if shutil.which("tmux") is None:
        pytest.fail("tmux is not installed (apt-get install tmux; .ci/run installs it)")
    import helpers.ros as ros_helpers  # noqa: PLC0415
    from geometry_msgs.msg import Twist  # noqa: PLC0415
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    from mecanum_description.interfaces import CMD_VEL, GROUND_TRUTH_ODOM  # noqa: PLC0415
    from mecanum_kinematics.ros_convert import qos_profile  # noqa: PLC0415

    socket = f"mecanum-teleop-{os.getpid()}"
    command = f"{BIN / 'mecanum_teleop'} --ros-args -p key_timeout:=5.0; sleep 30"
    _tmux(socket, "new-session", "-d", "-s", "teleop", "-x", "110", "-y", "30", command)
    try:
        with ros_helpers.ros_harness() as ros:
            poses: list[tuple[float, float, float]] = []
            commands: list[tuple[float, float]] = []
            node = ros.node("teleop_watcher")
            node.create_subscription(
                Odometry,
                GROUND_TRUTH_ODOM.absolute,
                lambda m: poses.append(
                    (m.pose.pose.position.x, m.pose.pose.position.y, m.twist.twist.linear.y)
                ),
                qos_profile(GROUND_TRUTH_ODOM.qos),  # the contract's (best effort)
            )
            node.create_subscription(
                Twist,
                CMD_VEL.absolute,
                lambda m: commands.append((time.monotonic(), m.linear.y)),
                qos_profile(CMD_VEL.qos),
            )
            assert ros.spin_until(lambda: len(poses) > 10, 60.0), "no simulated robot"
            assert ros.spin_until(lambda: _status(socket).startswith("stopped"), 30), _status(
                socket
            )
            x0, y0, _ = poses[-1]
            _tmux(socket, "send-keys", "-t", "teleop", "j")
            ros.spin_for(3.0)
            assert _status(socket).startswith("strafe left"), _status(socket)
            x1, y1, _ = poses[-1]
            assert y1 - y0 > 0.05, f"moved {y1 - y0:.3f} m left"
            assert abs(x1 - x0) < 0.3 * (y1 - y0), f"drifted {x1 - x0:.3f} m in x"
            _tmux(socket, "send-keys", "-t", "teleop", " ")
            ros.spin_for(1.5)
            assert _status(socket).startswith("stopped"), _status(socket)
            assert abs(poses[-1][2]) < 0.01, "still moving after space"
            # Dead-man: moving again (key_timeout 5 s), then the terminal disappears.
            _tmux(socket, "send-keys", "-t", "teleop", "j")
            assert ros.spin_until(lambda: commands and commands[-1][1] > 0.0, 5.0)
            closed = time.monotonic()
            _tmux(socket, "kill-server")
            assert ros.spin_until(lambda: commands[-1][1] == 0.0, 3.0), "no stop on hang-up"
            assert commands[-1][0] - closed < 1.0
    finally:
        _tmux(socket, "kill-server")
