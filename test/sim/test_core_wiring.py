"""A simulated robot wired and assembled wrong: servo order, servo sense, O rollers."""

from __future__ import annotations

import numpy as np
import pytest

from mecanum_description.wiring import Wiring
from mecanum_sim.core import MecanumSim
from mecanum_sim.errors import SimValueError


@pytest.fixture(scope="module")
def sim_x() -> MecanumSim:
    return MecanumSim.from_config()


def test_servo_drives_the_wheel_of_the_wiring(sim_x: MecanumSim) -> None:
    # Servo FR (index 1) drives the rear-left wheel, backwards.
    sim_x.rewire(Wiring(("FL", "RL", "FR", "RR"), (1, -1, 1, 1)))
    sim_x.reset()
    sim_x.step([0.0, 2.0, 0.0, 0.0], 0.3)
    joints = np.array(sim_x.data.qpos[sim_x.index.wheel_qpos])
    assert joints[2] < -0.3  # the RL joint turned backwards
    assert abs(joints[1]) < 0.05  # the FR joint barely moved
    # The servo's own encoder reads its turn in its own sense.
    assert sim_x.wheel_positions[1] > 0.3
    assert sim_x.wheel_positions[1] == pytest.approx(-joints[2])
    sim_x.rewire(Wiring())


def test_rewire_refuses_another_roller_layout(sim_x: MecanumSim) -> None:
    with pytest.raises(SimValueError, match="rollers"):
        sim_x.rewire(Wiring(roller_layout="O"))


def test_o_rollers_reverse_the_strafe(sim_x: MecanumSim) -> None:
    """Left strafe wheel speeds (-, +, +, -) move an X robot left and an O robot right."""
    sim_o = MecanumSim.from_config(wiring=Wiring(roller_layout="O"))
    strafe = [-3.0, 3.0, 3.0, -3.0]
    for sim, sense in ((sim_x, 1.0), (sim_o, -1.0)):
        sim.reset()
        sim.step(strafe, 1.0)
        assert sense * sim.pose.y > 0.05
    # The controller's geometry stays the described one.
    assert sim_o.geometry == sim_x.geometry
