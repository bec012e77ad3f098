"""MuJoCo simulation of a Mecanum robot with passive rollers, built from the URDF.

Pure core (no rclpy): ``from mecanum_sim import MecanumSim``; ``MecanumSim.from_config()`` builds
the default robot from ``mecanum_bringup/config/robot.yaml`` and the xacro. The ROS node is
``mecanum_sim.sim_node`` (console script ``mecanum_sim``).
"""

from __future__ import annotations

from mecanum_sim.core import ImuReading, MecanumSim
from mecanum_sim.errors import SimError, SimValueError

__all__ = ["ImuReading", "MecanumSim", "SimError", "SimValueError"]
