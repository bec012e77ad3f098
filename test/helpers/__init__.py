"""Helpers shared by the tests: in-process ROS harnesses, the real ROS tools, bags, fake and
virtual OpenCR boards, the firmware build, network namespaces and the figures the reliability
benchmark collects. ``test/`` is on ``sys.path`` (pytest puts the folder of the root
``conftest.py`` there), so a test imports ``from helpers.ros import ros_harness``."""
