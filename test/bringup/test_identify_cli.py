"""``mecanum-bringup identify --poses``: the robot as built from runs between measured poses."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers.bags import STORE, T, write_bag

from mecanum_bringup.identify import SIDE, TURN, IdentifyError, body_increment
from mecanum_bringup.identify_cli import load_pose_runs
from mecanum_bringup.runner_cli import main
from mecanum_kinematics.drive import JOINT_NAMES_DEFAULT

RADII = np.array([0.0398, 0.0402, 0.0401, 0.0399])
L_TRUE = 0.2213
#: Documented runs: (name, start (x, y, yaw deg), end): straight at constant heading, turns.
RUNS = (
    ("forward", (0.0, 0.0, 0.0), (1.2, 0.0, 0.0)),
    ("left", (0.0, 0.0, 0.0), (0.0, 1.1, 0.0)),
    ("diagonal", (0.1, 0.2, 30.0), (0.1 + 0.8 * math.cos(math.radians(50)),
                                    0.2 + 0.8 * math.sin(math.radians(50)), 30.0)),
    ("turn_left", (0.0, 0.0, 0.0), (0.0, 0.0, 360.0)),
    ("turn_right", (0.0, 0.0, 90.0), (0.0, 0.0, -270.0)),
)  # fmt: skip


def _wheels(body: np.ndarray) -> np.ndarray:
    return np.array(
        [(body[0] + SIDE[i] * body[1] + TURN[i] * L_TRUE * body[2]) / RADII[i] for i in range(4)]
    )


def _rad(pose: tuple[float, float, float]) -> tuple[float, float, float]:
    return pose[0], pose[1], math.radians(pose[2])


def _joint_bag(path: Path, total_rad: np.ndarray) -> Path:
    """A still start, a ramp of the wheel angles to ``total_rad``, a still end (100 Hz)."""
    n = 300
    ramp = np.concatenate([np.zeros(50), np.linspace(0.0, 1.0, n - 100), np.ones(50)])
    messages = []
    for k, share in enumerate(ramp):
        t_ns = 10**9 + k * 10**7
        msg = T["sensor_msgs/msg/JointState"](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                frame_id="",
            ),
            name=list(JOINT_NAMES_DEFAULT),
            position=np.asarray(share * total_rad, dtype=np.float64),
            velocity=np.zeros(4),
            effort=np.zeros(4),
        )
        messages.append(("/joint_states", "sensor_msgs/msg/JointState", t_ns, msg))
    assert STORE is not None
    return write_bag(path, messages)


def _poses_file(tmp_path: Path, *, pose_noise_m: float = 0.0) -> Path:
    rng = np.random.default_rng(7)
    runs = []
    for name, start, end in RUNS:
        _joint_bag(tmp_path / name, _wheels(body_increment(_rad(start), _rad(end))))
        measured = [
            e + (rng.normal(0.0, pose_noise_m) if i < 2 else 0.0) for i, e in enumerate(end)
        ]
        runs.append(
            f"  - bag: {name}\n"
            f"    start: {{x_m: {start[0]!r}, y_m: {start[1]!r}, yaw_deg: {start[2]!r}}}\n"
            f"    end: {{x_m: {measured[0]!r}, y_m: {measured[1]!r}, yaw_deg: {measured[2]!r}}}\n"
        )
    path = tmp_path / "poses.yaml"
    path.write_text("runs:\n" + "".join(runs))
    return path


def test_body_increment_of_straight_runs_and_turns():
    heading = math.radians(30.0)
    d = body_increment(
        (1.0, 2.0, heading), (1.0 + math.cos(heading), 2.0 + math.sin(heading), heading)
    )
    assert d == pytest.approx([1.0, 0.0, 0.0])
    d = body_increment((0.0, 0.0, 0.0), (0.0, 0.0, 2 * math.pi))
    assert d == pytest.approx([0.0, 0.0, 2 * math.pi])


def test_radii_and_l_from_runs_between_measured_poses(tmp_path, capsys):
    poses = _poses_file(tmp_path, pose_noise_m=0.001)  # tape-measure poses: 1 mm
    assert main(["identify", "--poses", str(poses), "-o", str(tmp_path / "out")]) == 0
    found = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert found["wheel_radius_m"] == pytest.approx(RADII, rel=3e-3)
    assert found["lx_plus_ly_m"] == pytest.approx(L_TRUE, rel=3e-3)
    assert all(0.0 < s < 1e-3 for s in found["wheel_radius_m_std"])
    assert found["gyro_bias_rad_s"] is None  # not fitted from poses
    assert len(found["bags"]) == len(RUNS)
    assert "identified from 5 runs between measured poses" in capsys.readouterr().out


def test_exact_poses_give_the_exact_robot(tmp_path):
    result_dir = tmp_path / "out"
    assert main(["identify", "--poses", str(_poses_file(tmp_path)), "-o", str(result_dir)]) == 0
    found = json.loads((result_dir / "identified.json").read_text())
    assert found["wheel_radius_m"] == pytest.approx(RADII, rel=1e-9)
    assert found["lx_plus_ly_m"] == pytest.approx(L_TRUE, rel=1e-9)


@pytest.mark.parametrize(
    ("text", "complaint"),
    [
        ("runs: []\n", "non-empty list 'runs:'"),
        ("runs:\n  - bag: nowhere\n    start: {x_m: 0, y_m: 0, yaw_deg: 0}\n"
         "    end: {x_m: 1, y_m: 0, yaw_deg: 0}\n", "no bag at"),
        ("runs:\n  - bag: forward\n    start: {x_m: 0, y_m: 0}\n"
         "    end: {x_m: 1, y_m: 0, yaw_deg: 0}\n", r"runs\[0\]\.start: expected a mapping"),
        ("runs:\n  - bag: forward\n    start: {x_m: 0, y_m: .nan, yaw_deg: 0}\n"
         "    end: {x_m: 1, y_m: 0, yaw_deg: 0}\n", "y_m: expected a finite number"),
        ("runs: [unclosed\n", "is not valid YAML"),
    ],
)  # fmt: skip
def test_a_bad_poses_file_is_one_line_naming_the_place(tmp_path, text, complaint):
    (tmp_path / "forward").mkdir()
    path = tmp_path / "poses.yaml"
    path.write_text(text)
    with pytest.raises(IdentifyError, match=complaint):
        load_pose_runs(path)


def test_poses_without_sideways_runs_name_the_missing_axis(tmp_path, capsys):
    poses = _poses_file(tmp_path)
    lines = poses.read_text().splitlines(keepends=True)
    poses.write_text("".join(lines[:1] + lines[1:4] + lines[10:]))  # forward and the turns only
    assert main(["identify", "--poses", str(poses), "-o", str(tmp_path / "out")]) == 1
    assert "no motion on the sideways (y) axis" in capsys.readouterr().err


def test_a_bag_and_poses_together_are_refused(tmp_path, capsys):
    assert main(["identify", str(tmp_path), "--poses", str(tmp_path / "p.yaml")]) == 2
    assert "a BAG or --poses" in capsys.readouterr().err
    assert main(["identify"]) == 2
