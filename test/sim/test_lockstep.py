"""LockstepWatch: wait, publish the first state, publish it again once, then step on."""

from __future__ import annotations

from mecanum_sim.lockstep import LockstepAction, LockstepWatch


def test_first_state_waits_for_the_graph_but_not_forever() -> None:
    watch = LockstepWatch(1.0, created_s=0.0)
    assert watch.check(0.5, graph_ready=False) is LockstepAction.WAIT
    assert watch.check(0.6, graph_ready=True) is LockstepAction.PUBLISH_FIRST
    assert LockstepWatch(1.0, created_s=0.0).check(1.5, graph_ready=False) is (
        LockstepAction.PUBLISH_FIRST
    )


def test_a_missing_command_gives_one_republish_then_a_step() -> None:
    watch = LockstepWatch(1.0, created_s=0.0)
    watch.published(0.0, stepped=True)
    assert watch.check(0.9, graph_ready=True) is LockstepAction.WAIT
    assert watch.check(1.1, graph_ready=True) is LockstepAction.REPUBLISH
    watch.published(1.1, stepped=False)
    assert watch.check(1.5, graph_ready=True) is LockstepAction.WAIT
    assert watch.check(2.2, graph_ready=True) is LockstepAction.STEP_ON
    watch.published(2.2, stepped=True)  # a new state: the next silence republishes first again
    assert watch.check(3.3, graph_ready=True) is LockstepAction.REPUBLISH
