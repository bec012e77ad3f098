"""The one entry-point shape every node of the suite shares (Jazzy style), and its executor."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.task import Future
from rclpy.utilities import ok, try_shutdown

from mecanum_description.dds import use_profile
from mecanum_description.errors import MecanumError
from mecanum_kinematics.params import ParamSpec, node_help, wants_help

N = TypeVar("N", bound=Node)

#: Environment variable that picks the executor of every node process: ``events`` (default)
#: or ``single``.
EXECUTOR_VARIABLE = "MECANUM_EXECUTOR"
EXECUTORS = ("single", "events")


def make_executor(context: Context | None = None) -> Executor:
    """The executor of a node process: rclpy's ``SingleThreadedExecutor``, or ``EventsExecutor``.

    The default is rclpy's ``EventsExecutor`` (``rclpy.experimental`` in Jazzy), which hands
    each message to its callback without rebuilding a wait set: on the robot side
    (``mecanum_hw``, ``mecanum_drive``, ``trajectory_tracker`` at 100 Hz) it takes about 0.6x
    the CPU of the classic one (``bench/robot_cpu.py``), which matters on a Raspberry Pi.
    ``$MECANUM_EXECUTOR=single`` picks the classic ``SingleThreadedExecutor``. (The spoilt
    ``ros2 launch`` runs that once held this default back happened on both; their cause was a
    simulator that had not matched the drive yet, see ``ros_convert.subscribe_once_heard``.)

    Raises:
        MecanumError: ``$MECANUM_EXECUTOR`` names no executor.
    """
    choice = os.environ.get(EXECUTOR_VARIABLE, "events").strip().lower() or "events"
    if choice not in EXECUTORS:
        msg = f"{EXECUTOR_VARIABLE}={choice!r}: expected one of {', '.join(EXECUTORS)}"
        raise MecanumError(msg)
    if choice == "single":
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]  # noqa: PLC0415

    executor: Executor = EventsExecutor(context=context)
    return executor


@contextmanager
def node_executor(node: Node) -> Iterator[Executor]:
    """:func:`make_executor`'s executor with ``node`` added; shut down after the block."""
    executor = make_executor(node.context)
    executor.add_node(node)
    try:
        yield executor
    finally:
        executor.remove_node(node)
        executor.shutdown()


def spin_while(executor: Executor, context: Context, keep_going: Callable[[], bool]) -> None:
    """Run callbacks one at a time while ``keep_going()`` holds and ``context`` is up.

    One ``spin_once`` at a time, on either executor: Jazzy's ``EventsExecutor.spin()`` and
    ``spin_until_future_complete()`` busy-loop and run no callback (measured with the PyPI
    wheels: a full core, no timer fired in 3 s), while its ``spin_once`` works.
    """
    while context.ok() and keep_going():
        executor.spin_once(timeout_sec=0.1)


def spin_until_done(node: Node, done: Future, *, settle_spins: int = 0) -> None:
    """Spin ``node`` until ``done`` completes (or the context shuts down).

    Then ``settle_spins`` more spins of up to 50 ms each, to let the last messages go out.
    """
    with node_executor(node) as executor:
        spin_while(executor, node.context, lambda: not done.done())
        for _ in range(settle_spins if node.context.ok() else 0):
            executor.spin_once(timeout_sec=0.05)


def _spin_forever(node: Node) -> int:
    with node_executor(node) as executor:
        spin_while(executor, node.context, lambda: True)
    return 0


def spin_node(
    factory: Callable[[], N],
    args: Sequence[str] | None = None,
    *,
    run: Callable[[N], int] = _spin_forever,
    usage: Sequence[ParamSpec] | None = None,
) -> int:
    """Use the suite's Fast DDS profile, init rclpy, build the node, run it until done, clean up.

    A configuration error while building the node (a bad parameter, a model that fails to
    load) is printed as one line on stderr and gives exit status 1, not a traceback.

    Args:
        factory: Builds the node.
        args: Command-line arguments (ROS arguments after ``--ros-args``).
        run: Spins the node and returns the exit status (default: spin until shutdown, 0).
        usage: The node's parameter table: with ``-h``/``--help`` on the command line the node
            prints its usage (the docstring of the factory's module) and parameters and exits 0
            without starting.

    Returns:
        The process exit status.
    """
    argv = list(args) if args is not None else sys.argv
    if usage is not None and wants_help(argv):
        doc = getattr(sys.modules.get(factory.__module__), "__doc__", None) or ""
        print(node_help(Path(argv[0]).name if argv else "node", doc, usage), end="")
        return 0
    use_profile()  # the suite's Fast DDS profile, unless the user chose one (before rclpy.init)
    rclpy.init(args=list(args) if args is not None else None)
    node: N | None = None
    try:
        node = factory()
        return run(node)
    except MecanumError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # SIGINT/SIGTERM shut the context down while the executor was building its wait set:
        # that is the shutdown asked for, not an error. Anything else is raised.
        if ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        try_shutdown()
    return 0


def log_at_level(node: Node, level: int, message: str) -> None:
    """Log a line at a diagnostic level: 0 OK as info, 1 WARN as warning, else error.

    One call site per severity, as rclpy's logger insists.
    """
    log = node.get_logger()
    if level == 0:
        log.info(message)
    elif level == 1:
        log.warning(message)
    else:
        log.error(message)
