"""The launch-free graph: every node of a run in one process, one context, one executor.

All nodes (simulator or hardware driver, ``mecanum_drive``, ``trajectory_tracker`` and the bag
recorder) run in this process on rclpy's ``EventsExecutor``, which delivers a message several
times faster than the classic executors; the messages still cross real DDS, exactly as between
processes. One process keeps lockstep simulation fast (the chain state -> command -> step is
serial anyway) and makes shutdown easy to get right: on Ctrl-C or SIGTERM the loop stops
between two callbacks, the robot is sent a zero command, and the bag is closed.
"""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import try_shutdown

from mecanum_bringup.errors import RunError
from mecanum_bringup.progress import ProgressBar
from mecanum_bringup.recorder import DEFAULT_TOPICS
from mecanum_bringup.recorder_graph import BagRecorder
from mecanum_description.dds import use_profile
from mecanum_description.interfaces import CMD_VEL
from mecanum_kinematics.drive_node import MecanumDriveNode
from mecanum_kinematics.params import ParamValue
from mecanum_kinematics.ros_convert import qos_profile
from mecanum_trajectory.tracker_node import TrajectoryTrackerNode


class StopRequest:
    """Set by SIGINT/SIGTERM; the run loop polls it between callbacks (nothing is cut mid-write).

    A second Ctrl-C while stopping raises ``KeyboardInterrupt`` as usual.
    """

    def __init__(self) -> None:
        self.requested: str | None = None
        # Completed by a request: the EventsExecutor's spin_until_future_complete does not
        # return on its time-out while messages keep coming (lockstep never idles), so the run
        # loop waits on this future too, else a signal would be seen only at the end of the run.
        self.wake: Future | None = None

    def __call__(self, signum: int, _frame: FrameType | None) -> None:
        """The signal handler."""
        if self.requested is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name
        if self.wake is not None and not self.wake.done():
            self.wake.set_result(self.requested)


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Route SIGINT and SIGTERM to a :class:`StopRequest` for the duration of the block."""
    request = StopRequest()
    previous = {s: signal.signal(s, request) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield request
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@dataclass(frozen=True)
class GraphOutcome:
    """How a run ended.

    Attributes:
        state: The tracker's final state (done, aborted, running if interrupted, ...).
        interrupted: Name of the signal that stopped the run early, or None.
        wall_duration_s: Wall time from the first state to the end, s.
        sim_duration_s: Trajectory time reached, s.
        recorded: Messages recorded per topic.
        bag: The bag directory.
        tracker_status: The tracker's last status (``trajectory/status``'s JSON object).
        stalls: Odometry stalls of the tracker (robot stopped, reference held).
        stalled_s: Their total time, s.
    """

    state: str
    interrupted: str | None
    wall_duration_s: float
    sim_duration_s: float
    recorded: dict[str, int]
    bag: Path
    tracker_status: dict[str, object] = field(default_factory=dict)
    stalls: int = 0
    stalled_s: float = 0.0


def _overrides(values: dict[str, ParamValue], *, sim_time: bool) -> list[Parameter]:
    params = [Parameter(name, value=value) for name, value in values.items()]
    if sim_time:
        params.append(Parameter("use_sim_time", value=True))
    return params


@dataclass(frozen=True)
class GraphSpec:
    """What to start.

    Attributes:
        parameters: Node name -> parameter values (``mecanum_drive``, ``trajectory_tracker``, and
            the name the robot factory uses).
        robot_factory: Builds the robot node (simulator or hardware driver) given node keyword
            arguments (``context``, ``parameter_overrides``).
        robot_name: Key of the robot node in ``parameters``.
        sim_time: The graph runs on the simulator's ``/clock``.
        bag: Bag directory to create.
        storage: ``mcap`` or ``sqlite3``.
        wall_timeout_s: Give up (error) after this much wall time.
        namespace: Namespace of every node (``/r1``; empty: none). ``/clock`` moves with it, so
            two simulated robots on one ROS domain keep their own time.
    """

    parameters: dict[str, dict[str, ParamValue]]
    robot_factory: Callable[..., Node]
    robot_name: str
    sim_time: bool
    bag: Path
    storage: str
    wall_timeout_s: float
    namespace: str = ""


def run_graph(
    spec: GraphSpec,
    *,
    progress: Callable[[float], ProgressBar] | None,
    stop: StopRequest,
    log_level: str = "warn",
) -> GraphOutcome:
    """Start the graph, follow the trajectory to its end (or a stop request), close the bag.

    Args:
        spec: What to start.
        progress: Makes the progress bar, given the trajectory's duration in s (None: none).
        stop: Polled between callbacks; set by SIGINT/SIGTERM.
        log_level: Least severity of the nodes' log lines shown (``info`` shows every step).

    Raises:
        RunError: The run did not finish within ``spec.wall_timeout_s``.
    """
    use_profile()  # the suite's Fast DDS profile, unless the user chose one (before rclpy.init)
    context = Context()
    remaps = ["-r", f"__ns:={spec.namespace}", "-r", f"/clock:={spec.namespace}/clock"]
    rclpy.init(
        args=["--ros-args", "--log-level", log_level, *(remaps if spec.namespace else [])],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    executor = EventsExecutor(context=context)
    nodes: list[Node] = []

    def add(node: Node) -> Any:
        nodes.append(node)
        executor.add_node(node)
        return node

    try:
        drive = add(
            MecanumDriveNode(
                parameter_overrides=_overrides(
                    spec.parameters["mecanum_drive"], sim_time=spec.sim_time
                ),
                context=context,
            )
        )
        recorder_node = add(Node("mecanum_record", context=context))
        recorder = BagRecorder(
            recorder_node, DEFAULT_TOPICS, spec.bag, storage=spec.storage, clock=drive.get_clock()
        )
        recorder.start()
        tracker: TrajectoryTrackerNode = add(
            TrajectoryTrackerNode(
                parameter_overrides=_overrides(
                    spec.parameters["trajectory_tracker"], sim_time=spec.sim_time
                ),
                context=context,
            )
        )
        stopper = add(Node("mecanum_bringup", context=context))
        zero_pub = stopper.create_publisher(TwistStamped, CMD_VEL.name, qos_profile(CMD_VEL.qos))
        _wait_for_topics(executor, recorder, drive, timeout_s=10.0)
        robot = add(
            spec.robot_factory(
                parameter_overrides=_overrides(spec.parameters[spec.robot_name], sim_time=False),
                context=context,
            )
        )
        _wait_for_matches((robot, drive), (drive, tracker), timeout_s=10.0)
        # Subscribe to the robot's topics now, before anything spins: its first state goes out
        # as soon as the drive listens, long before the recorder's next graph poll.
        recorder.poll()
        bar = progress(tracker.core.trajectory.duration_s) if progress is not None else None
        outcome = _follow(spec, executor, tracker, progress=bar, stop=stop)
        # Stop the robot: a zero command through the drive, whatever the tracker last said.
        # Nodes are only destroyed once nothing spins any more: the executor may still hold
        # events for a node it no longer serves.
        executor.remove_node(tracker)
        _spin_for(executor, 0.05)
        zero = TwistStamped()
        zero.header.stamp = drive.get_clock().now().to_msg()  # the graph's clock (sim time)
        zero_pub.publish(zero)
        _spin_for(executor, 0.1)
        _drain(executor, recorder)
        recorded = recorder.stop()
        return GraphOutcome(
            state=outcome[0],
            interrupted=stop.requested,
            wall_duration_s=outcome[1],
            sim_duration_s=outcome[2],
            recorded=recorded,
            bag=spec.bag,
            tracker_status=tracker.core.status(),
            stalls=tracker.core.stalls,
            stalled_s=tracker.core.stalled_s,
        )
    finally:
        executor.shutdown()
        for node in nodes:
            with contextlib.suppress(Exception):  # a node that failed half-way through its init
                node.destroy_node()
        try_shutdown(context=context)


def _wait_for_topics(
    executor: Executor, recorder: BagRecorder, drive: Node, *, timeout_s: float
) -> None:
    """Let discovery settle: the tracker's command reaches the drive before the robot starts."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
        recorder.poll()
        if drive.count_publishers(CMD_VEL.name) >= 2:
            return
    msg = f"the tracker's {CMD_VEL.name} did not reach mecanum_drive within {timeout_s:g} s"
    raise RunError(msg)


def _wait_for_matches(
    producers: tuple[Node, ...], consumers: tuple[Node, ...], *, timeout_s: float
) -> None:
    """Wait, without spinning, until each consumer's reader of a producer's topic is matched.

    Nothing is published before the executor spins, so the robot's first state, and the
    drive's first odometry, reach the drive and the tracker. Without this a lockstep run could
    start one state late under load: the simulator publishes its first state as soon as any
    reader (the recorder's) is matched, the drive's reader could still be matching and miss it,
    and the drive's start-up command answered that state; the trajectory then began a period
    later (one circle run read 1.65 mm instead of 1.50 mm). DDS matches in its own threads.
    """
    published = {pub.topic_name for node in producers for pub in node.publishers}
    readers = [
        sub for node in consumers for sub in node.subscriptions if sub.topic_name in published
    ]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        waiting = [sub.topic_name for sub in readers if sub.get_publisher_count() < 1]
        if not waiting:
            return
        time.sleep(0.002)
    msg = f"no publisher matched {', '.join(sorted(set(waiting)))} within {timeout_s:g} s"
    raise RunError(msg)


def _follow(
    spec: GraphSpec,
    executor: Executor,
    tracker: TrajectoryTrackerNode,
    *,
    progress: ProgressBar | None,
    stop: StopRequest,
) -> tuple[str, float, float]:
    start = time.monotonic()
    status: dict[str, object] = tracker.core.status()
    wake = Future()  # done when the tracker is done or a stop is requested
    stop.wake = wake
    tracker.done_future.add_done_callback(lambda _f: wake.done() or wake.set_result("done"))
    while not tracker.done and stop.requested is None:
        # Spin in the executor's own (C++) loop for a while: returning to Python after every
        # message would cost more than some callbacks do.
        executor.spin_until_future_complete(wake, timeout_sec=0.05)
        now = time.monotonic()
        status = tracker.core.status()
        # Topics that appear later are picked up by the recorder's own (wall-clock) poll timer.
        if progress is not None:
            progress.update(_sim_s(status), str(status["state"]))
        if now - start > spec.wall_timeout_s:
            msg = (
                f"the run did not finish within {spec.wall_timeout_s:g} s of wall time "
                f"(tracker state {status['state']}, {_sim_s(status):.1f} s of trajectory)"
            )
            raise RunError(msg)
    status = tracker.core.status()
    if progress is not None:
        progress.finish(
            _sim_s(status), str(status["state"]) if stop.requested is None else "stopped"
        )
    return str(status["state"]), time.monotonic() - start, _sim_s(status)


def _sim_s(status: dict[str, object]) -> float:
    value = status.get("t_s", 0.0)
    return float(value) if isinstance(value, (int, float)) else 0.0


def _spin_for(executor: Executor, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)


def _drain(
    executor: Executor, recorder: BagRecorder, *, quiet_s: float = 0.3, max_s: float = 2.0
) -> None:
    """Spin until no message has reached the recorder for ``quiet_s`` (at most ``max_s``).

    A hardware driver never goes quiet (it polls the board on): ``max_s`` bounds the wait.
    """
    deadline = time.monotonic() + max_s
    last = sum(recorder.counts().values())
    quiet_since = time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        total = sum(recorder.counts().values())
        if total != last:
            last, quiet_since = total, time.monotonic()
        elif time.monotonic() - quiet_since > quiet_s:
            return
