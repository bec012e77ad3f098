"""Validation of ``check-wiring --sim``: a seeded sample of miswired robots, realistic sensors.

X rollers: every sampled miswiring (servo order x servo senses) named exactly and
confidently, none ever named wrong with confidence, the correctly built robot ``ok``. O rollers:
named, and their servo order reported as not determined (never guessed). 100 cases in all;
the full 24 x 16 x 2 matrix is ``bench/wiring.py``.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from mecanum_bringup.runner_cli import main
from mecanum_bringup.wiring_check import CONFIDENT, WiringFindings
from mecanum_bringup.wiring_run import SimRobot, run_check
from mecanum_description.robot import DEFAULT_ROBOT_CONFIG, load_robot_config
from mecanum_description.wiring import WHEELS, Wiring

SAMPLE_X = 84
SAMPLE_O = 16


def _sample(rng: random.Random, layout: str, n: int) -> list[Wiring]:
    out = [Wiring(roller_layout=layout)]
    while len(out) < n:
        perm = list(WHEELS)
        rng.shuffle(perm)
        signs = tuple(rng.choice((1, -1)) for _ in range(4))
        out.append(Wiring((perm[0], perm[1], perm[2], perm[3]), signs, layout))  # type: ignore[arg-type]
    return out


def _check(robot: SimRobot, wiring: Wiring) -> WiringFindings:
    cfg = load_robot_config(None)
    robot.sim.rewire(wiring)
    robot.reset()
    return run_check(
        robot, radius_m=cfg.wheel.radius_m, lx_m=cfg.chassis.lx_m, ly_m=cfg.chassis.ly_m
    )


def _plant(tmp_path: Path, section: str) -> Path:
    path = tmp_path / "plant.yaml"
    path.write_text(DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8") + section, encoding="utf-8")
    return path


@pytest.mark.timeout(1800)
def test_sampled_x_miswirings_are_named_and_never_guessed_wrong() -> None:
    """Every one named exactly and confidently; no finding ever confidently wrong."""
    rng = random.Random(18)
    robots = [SimRobot(None, realistic=True, seed=s) for s in (1, 2)]
    missed, wrong = [], []
    for k, wiring in enumerate(_sample(rng, "X", SAMPLE_X)):
        f = _check(robots[k % 2], wiring)
        if f.wiring != wiring or not f.certain:
            missed.append((wiring, f.wiring, f.confidence))
        truth = wiring.to_dict()
        found = f.wiring.to_dict()
        if any(found[key] != truth[key] and f.confidence[key] >= CONFIDENT for key in truth):
            wrong.append((wiring, f.wiring, f.confidence))
        assert robots[k % 2].max_travel_m < 0.3
        if wiring.is_nominal:
            assert f.ok, f
        else:
            assert not f.ok
    assert not wrong, wrong
    assert not missed, missed


@pytest.mark.timeout(900)
def test_o_rollers_are_named_and_the_order_not_guessed(tmp_path: Path) -> None:
    rng = random.Random(19)
    robot = SimRobot(_plant(tmp_path, "\nwiring:\n  roller_layout: O\n"), realistic=True, seed=1)
    for wiring in _sample(rng, "O", SAMPLE_O):
        f = _check(robot, wiring)
        assert f.wiring.roller_layout == "O"
        assert f.confidence["roller_layout"] >= CONFIDENT
        assert f.confidence["servo_to_wheel"] < CONFIDENT
        assert not f.ok


def test_cli_names_the_fix_and_writes_wiring_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plant = _plant(
        tmp_path, "\nwiring:\n  servo_to_wheel: [FL, RL, FR, RR]\n  wheel_sign: [1, -1, 1, 1]\n"
    )
    out = tmp_path / "out"
    rc = main(["check-wiring", "--sim", "--plant", str(plant), "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == 1
    assert "will now move" in text.splitlines()[0]
    assert (
        "wheel_joint_names: [wheel_fl_joint, wheel_rl_joint, wheel_fr_joint, wheel_rr_joint]"
        in text
    )
    assert "REVERSED on RL" in text
    data = json.loads((out / "wiring.json").read_text(encoding="utf-8"))
    assert set(data) == {
        "ok",
        "servo_to_wheel",
        "wheel_sign",
        "roller_layout",
        "radius_scale",
        "lx_plus_ly_scale",
        "confidence",
    }
    assert data["ok"] is False
    assert data["servo_to_wheel"] == ["FL", "RL", "FR", "RR"]
    assert data["wheel_sign"] == [1, -1, 1, 1]
    assert data["roller_layout"] == "X"
    assert set(data["confidence"]) == set(data) - {"ok", "confidence"}


def test_cli_correct_robot_is_ok(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["check-wiring", "--sim", "-o", str(tmp_path)])
    assert rc == 0, capsys.readouterr().out
    assert json.loads((tmp_path / "wiring.json").read_text(encoding="utf-8"))["ok"] is True


@pytest.mark.parametrize("scale", [1.05, 0.95])
def test_a_wheel_radius_5_percent_off_is_found(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], scale: float
) -> None:
    """Wheels 5 % larger (smaller) than configured: measured from the accelerometer, not OK."""
    text = DEFAULT_ROBOT_CONFIG.read_text(encoding="utf-8")
    nominal_m = load_robot_config(None).wheel.radius_m
    assert f"  radius_m: {nominal_m:g}\n" in text
    plant = tmp_path / "plant.yaml"
    plant.write_text(
        text.replace(f"  radius_m: {nominal_m:g}\n", f"  radius_m: {nominal_m * scale:.5f}\n", 1),
        encoding="utf-8",
    )
    rc = main(["check-wiring", "--sim", "--plant", str(plant), "--seed", "4", "-o", str(tmp_path)])
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "wiring.json").read_text(encoding="utf-8"))
    assert rc == 1, out
    assert data["ok"] is False
    assert data["confidence"]["radius_scale"] >= CONFIDENT
    # The seeded robot's own wheels are within +-1 % of the plant's, its rollers add ~0.5 %.
    assert data["radius_scale"] == pytest.approx(scale, abs=0.02)
    assert "(more than 3 % off)" in out
    assert data["servo_to_wheel"] == ["FL", "FR", "RL", "RR"]
