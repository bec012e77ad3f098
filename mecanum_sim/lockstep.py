"""When a lockstep simulator waits, publishes its state again, or steps on (pure).

In lockstep the simulator publishes the state for t_k and steps only when the wheel command
stamped t_k arrives. Without it within ``timeout_s`` (wall clock) it publishes the same state
once more (the state topics are best effort: the state, or the odometry made from it, may have
been lost), and after a second ``timeout_s`` it steps on with the last command. Before the first
state it waits, bounded by ``timeout_s``, until someone listens and someone commands.
"""

from __future__ import annotations

import enum


class LockstepAction(enum.Enum):
    """What the node does on a lockstep check."""

    WAIT = "wait"
    PUBLISH_FIRST = "publish the first state"
    REPUBLISH = "publish that state again"
    STEP_ON = "step on with the last command"


class LockstepWatch:
    """The wall-clock side of lockstep.

    Args:
        timeout_s: Wall seconds to wait for the command stamped like the last state.
        created_s: Wall time the node started, s.
    """

    def __init__(self, timeout_s: float, *, created_s: float) -> None:
        self.timeout_s = timeout_s
        self._created_s = created_s
        self.published_s: float | None = None
        self._republished = False

    def published(self, now_s: float, *, stepped: bool) -> None:
        """A state went out at ``now_s``: a new one (``stepped``) or the same one again."""
        self.published_s = now_s
        if stepped:
            self._republished = False

    def check(self, now_s: float, *, graph_ready: bool) -> LockstepAction:
        """The action due now (``graph_ready``: a subscriber and a commander are there)."""
        if self.published_s is None:
            late = now_s - self._created_s > self.timeout_s
            return LockstepAction.PUBLISH_FIRST if graph_ready or late else LockstepAction.WAIT
        if now_s - self.published_s <= self.timeout_s:
            return LockstepAction.WAIT
        if self._republished:
            return LockstepAction.STEP_ON
        self._republished = True
        return LockstepAction.REPUBLISH
