"""The tracker's wall-clock odometry watch: a silence is reported once, then its end."""

from __future__ import annotations

from mecanum_trajectory.odometry_watch import OdometryWatch, StartGate


def test_silence_is_reported_once_and_its_end_with_the_gap():
    watch = OdometryWatch("odom", 0.5, now_s=0.0)
    assert watch.on_message(1.0, now_s=0.1) == ((), ())
    assert watch.check(now_s=0.5, expecting=True) == ((), ())  # 0.4 s: within the time-out
    first = watch.check(now_s=1.0, expecting=True)
    assert "no odometry on odom for 0.9 s" in first.warnings[0]
    assert watch.check(now_s=2.0, expecting=True) == ((), ())  # once per silence
    back = watch.on_message(1.02, now_s=3.1)
    assert back.info == ("odometry on odom again after 3.0 s",)


def test_no_warning_when_nothing_is_expected():
    watch = OdometryWatch("odom", 0.5, now_s=0.0)
    assert watch.check(now_s=10.0, expecting=False) == ((), ())


def test_stamps_going_back_are_a_restarted_source():
    watch = OdometryWatch("odom", 0.5, now_s=0.0)
    watch.on_message(5.0, now_s=0.1)
    lines = watch.on_message(1.0, now_s=0.2)
    assert "went back from 5.000 s to 1.000 s" in lines.warnings[0]


def test_start_gate_holds_the_newest_sample_until_ready_then_lets_all_through():
    """Paced: the trajectory starts from the newest pose once the robot hears the tracker."""
    ready = False
    gate: StartGate[str] = StartGate(lambda: ready)
    assert gate.offer("pose 0") == []
    assert gate.offer("pose 1") == []
    assert gate.poll() == []  # not ready: still held
    ready = True
    assert gate.poll() == ["pose 1"]  # the newest
    assert gate.open
    assert gate.poll() == []  # given once
    assert gate.offer("pose 2") == ["pose 2"]


def test_start_gate_in_lockstep_hands_over_every_held_state_in_order():
    """Lockstep: each held state must be answered, and the run starts from the first."""
    ready = False
    gate: StartGate[int] = StartGate(lambda: ready, keep_all=True)
    assert gate.offer(0) == [] and gate.offer(1) == []
    ready = True
    assert gate.offer(2) == [0, 1, 2]  # ready at an arrival: the held ones first
    assert gate.offer(3) == [3]


def test_start_gate_ready_on_the_first_sample_takes_it_at_once():
    gate: StartGate[int] = StartGate(lambda: True)
    assert gate.offer(1) == [1]
    assert gate.poll() == []
