"""Two hosts on one machine: the robot (sim + drive) and the PC (tracker + recorder) talk DDS over
a veth pair between two network namespaces; link faults are injected with iptables.

Every node is its console script in a real process. The sim runs paced at real time (not
lockstep): a real robot does not wait for the PC, and the command time-outs under test are about
wall time passing while the link is down. A recorder on each host writes a bag; the PC's bag
holds what the PC saw, the robot's bag what the robot did while the link was down.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="needs the ROS 2 Python packages: pip install -e '.[ros]'")
sys.path.insert(0, str(Path(__file__).resolve().parent))

from netns_helpers import (
    Graph,
    Host,
    NodeProcess,
    TwoHosts,
    bag_series,
    lone_host,
    netns_available,
    report,
    two_hosts,
)

from mecanum_bringup.analyze import BagAnalysis, analyze_bag

_WHY_NOT = netns_available()
pytestmark = [
    pytest.mark.skipif(_WHY_NOT is not None, reason=_WHY_NOT or ""),
    # Several processes on real time over real DDS on a shared 2-core machine: one scheduling
    # stall (or, across the lossy link, a sample repaired only at the writer's next heartbeat)
    # can spoil one run. One rerun, reported by pytest as such; a second failure fails the test.
    pytest.mark.flaky(reruns=1, reruns_delay=2),
]

HERE = Path(__file__).resolve().parent
CMD_TIMEOUT_S = 0.5  # mecanum_drive's and the sim's default
CIRCLE = {
    "trajectory": "circle",
    "circle_radius": 0.2,
    "ramp_time": 0.5,
    "odom_topic": "/ground_truth/odom",
    "start_delay": 1.0,
    "exit_when_done": True,
    "use_sim_time": True,
}
RUN_TIMEOUT_S = 60.0
LOSS = 0.05
OUTAGE_S = 2.0
STOPPED_M_S = 0.01
TOLERANCE_M = 0.2 * 0.02  # peak speed x control period
BASELINE_SANE_M = 0.01  # a clean circle tracks to about 1 mm; 10 mm means a stalled run
HICCUP_M = 0.2 * 0.075  # peak speed x a scheduling hiccup
LOSS_MAX_EXTRA_M = 5 * TOLERANCE_M


def _domain(offset: int) -> int:
    """A domain of this test process (conftest picked ROS_DOMAIN_ID), shifted by ``offset``."""
    return (int(os.environ.get("ROS_DOMAIN_ID", "0")) + offset) % 102


def _tag() -> int:
    return os.getpid() % 200 + 20


@pytest.fixture(scope="module")
def hosts() -> Iterator[TwoHosts]:
    with two_hosts(_tag()) as h:
        yield h


@pytest.fixture
def link(hosts: TwoHosts) -> Iterator[TwoHosts]:
    """The two hosts with a healthy link before and after the test."""
    hosts.heal()
    try:
        yield hosts
    finally:
        hosts.heal()


@dataclass
class CircleRun:
    """What one circle run left: the tracker's exit status and log, and both bags."""

    tracker_status: int | None
    tracker_log: str
    pc_bag: Path
    robot_bag: Path | None


def circle_run(
    graph: Graph,
    out: Path,
    hosts: TwoHosts | Host,
    *,
    fault: Callable[[Graph, NodeProcess], None] | None = None,
    **tracker: object,
) -> CircleRun:
    """The robot's nodes, then the PC's, one circle; ``fault`` runs once the tracker started.

    ``hosts``: two hosts, or one host that runs every node.
    """
    robot, pc = (hosts.robot, hosts.pc) if isinstance(hosts, TwoHosts) else (hosts, hosts)
    robot_bag = out / "robot_bag"
    pc_bag = out / "pc_bag"
    # Started in order, each once the one before is up: see Graph.wait_robot_ready.
    robot_record = graph.start(
        "robot_record", "mecanum_record", "/ground_truth/odom", "/wheel_commands", "-o",
        str(robot_bag), "--poll-period", "0.1", host=robot,
    )  # fmt: skip
    sim = graph.start(
        "sim", "mecanum_sim", host=robot, real_time_factor=1.0, cmd_timeout=CMD_TIMEOUT_S
    )
    assert sim.wait_for_log("rollers/wheel", 30.0), sim.log()
    graph.start(
        "drive", "mecanum_drive", host=robot, use_sim_time=True, cmd_timeout=CMD_TIMEOUT_S,
        command_rate=50.0,
    )  # fmt: skip
    graph.wait_robot_ready(robot)
    for topic in ("/ground_truth/odom", "/wheel_commands"):
        assert robot_record.wait_for_log(f"recording {topic}", 10.0), robot_record.log()
    pc_record = graph.start(
        "pc_record", "mecanum_record", "-o", str(pc_bag), "--poll-period", "0.1", host=pc
    )
    assert pc_record.wait_for_log("recording /ground_truth/odom", 20.0), pc_record.log()
    tracker_process = graph.start("tracker", "trajectory_tracker", host=pc, **{**CIRCLE, **tracker})
    if fault is not None:
        fault(graph, tracker_process)
    status = tracker_process.wait(RUN_TIMEOUT_S)
    graph.close()
    return CircleRun(status, tracker_process.log(), pc_bag, robot_bag)


@dataclass(frozen=True)
class CleanRuns:
    """The same circle on one host and on two hosts, and what two probe graphs saw meanwhile."""

    one_host: BagAnalysis
    two_hosts: BagAnalysis
    seen: dict[str, list[str]]
    other_domain: int


@pytest.fixture(scope="module")
def clean(hosts: TwoHosts, tmp_path_factory: pytest.TempPathFactory) -> CleanRuns:
    tmp_path = tmp_path_factory.mktemp("clean")
    hosts.heal()
    # The one-host circle is the baseline every comparison uses, and the fixture is computed
    # once per module (a test rerun does not redo it): a baseline spoilt by a scheduling stall
    # at its start (tens of mm instead of about 1 mm) is measured once more, and said so.
    for attempt in (1, 2):
        run_dir = _mkdir(tmp_path / f"one{attempt}")
        with lone_host(_tag()) as alone:
            one = circle_run(Graph(_domain(0), run_dir), run_dir, alone)
        if one.tracker_status != 0 or analyze_bag(one.pc_bag).errors.mean_m < BASELINE_SANE_M:
            break
        print(f"one-host baseline spoilt (attempt {attempt}): measuring it again")
    graph = Graph(_domain(1), _mkdir(tmp_path / "two"))
    seen: dict[str, list[str]] = {}

    def probe_other_domains(g: Graph, _tracker: object) -> None:
        # While the run goes on: a graph on another domain (same network) and, as a control
        # that the probe works, one on the run's own domain.
        for label, domain in (("other", _domain(2)), ("same", g.domain_id)):
            probe = Graph(domain, g.log_dir)
            p = probe.start_command(
                f"probe_{label}", [sys.executable, str(HERE / "netns_helpers.py"), "probe", "3"],
                host=hosts.pc,
            )  # fmt: skip
            p.wait(30.0)
            seen[label] = json.loads(p.log().strip().splitlines()[-1])

    two = circle_run(graph, tmp_path / "two", hosts, fault=probe_other_domains)
    assert one.tracker_status == 0, one.tracker_log
    assert two.tracker_status == 0, two.tracker_log
    return CleanRuns(analyze_bag(one.pc_bag), analyze_bag(two.pc_bag), seen, _domain(2))


def test_a_circle_over_two_hosts_tracks_as_on_one_host(clean: CleanRuns) -> None:
    a, b, seen = clean.one_host, clean.two_hosts, clean.seen
    report(
        "two-host circle mean error",
        f"{b.errors.mean_m * 1e3:.2f} mm (one host {a.errors.mean_m * 1e3:.2f} mm)",
    )
    report(
        "two-host circle max error",
        f"{b.errors.max_m * 1e3:.2f} mm (one host {a.errors.max_m * 1e3:.2f} mm)",
    )
    # Paced runs are not bit-identical: each command meets the physics at a slightly different
    # instant. The mean may differ by what the robot travels in one 20 ms control period at the
    # circle's 0.2 m/s (4 mm) or 30 % of the one-host figure, whichever is larger. The max is one
    # sample, set by the worst scheduling hiccup of the run: on a loaded 2-core machine a process
    # now and then loses ~75 ms, which is 15 mm at 0.2 m/s.
    for name, x, y, tolerance in (
        ("mean", a.errors.mean_m, b.errors.mean_m, TOLERANCE_M),
        ("max", a.errors.max_m, b.errors.max_m, HICCUP_M),
    ):
        assert abs(y - x) <= max(tolerance, 0.3 * x), (
            f"{name} error {y:.4f} m vs one host {x:.4f} m"
        )
    ours = {"/cmd_vel", "/wheel_commands", "/joint_states", "/odom", "/ground_truth/odom", "/clock"}
    assert "/ground_truth/odom" in seen["same"], seen  # the probe works
    leaked = ours & set(seen["other"])
    report("topics of the two-host graph seen from another ROS_DOMAIN_ID", f"{len(leaked)}")
    assert not leaked, f"domain {clean.other_domain} sees {sorted(leaked)}"


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def test_five_percent_loss_each_way_still_tracks(
    clean: CleanRuns, link: TwoHosts, tmp_path: Path
) -> None:
    def lossy(_graph: Graph, _tracker: NodeProcess) -> None:
        link.drop_incoming(probability=LOSS)

    run = circle_run(Graph(_domain(3), tmp_path), tmp_path, link, fault=lossy)
    dropped = link.dropped_packets()
    assert run.tracker_status == 0, run.tracker_log
    lossy_run, base = analyze_bag(run.pc_bag), clean.two_hosts
    t_ref, _ = bag_series(run.pc_bag, "/trajectory/reference")
    t_odom, _ = bag_series(run.pc_bag, "/ground_truth/odom")
    during = t_odom[(t_odom >= t_ref[0]) & (t_odom <= t_ref[-1])]
    report(
        "two-host circle, 5 % loss each way, mean error",
        f"{lossy_run.errors.mean_m * 1e3:.2f} mm (no loss {base.errors.mean_m * 1e3:.2f} mm, "
        f"{dropped} packets dropped, longest odometry gap at the PC "
        f"{np.diff(during).max() * 1e3:.0f} ms)",
    )
    assert dropped > 0, "the loss rule dropped nothing"
    # Reliable QoS repairs each loss with a resend one NACK round later; the mean may move by
    # what it moves between clean runs, a repaired burst may cost a few control periods at most.
    assert abs(lossy_run.errors.mean_m - base.errors.mean_m) <= max(
        TOLERANCE_M, 0.3 * base.errors.mean_m
    )
    assert lossy_run.errors.max_m <= base.errors.max_m + LOSS_MAX_EXTRA_M


def test_a_50_ms_delay_needs_netem(link: TwoHosts, tmp_path: Path) -> None:
    refusal = link.try_netem_delay(50.0)
    if refusal is not None:
        # Only the kernel's "no such qdisc" may excuse it; any other failure is a test bug.
        assert "unknown" in refusal.lower() or "not supported" in refusal.lower(), refusal
        report("two-host circle, 50 ms delay", f"not emulated: tc netem refused ({refusal})")
        pytest.skip(f"50 ms delay not emulated: this kernel has no sch_netem ({refusal})")
    try:
        run = circle_run(Graph(_domain(4), tmp_path), tmp_path, link)
    finally:
        for host in link.hosts:
            host.tc_clear()
    assert run.tracker_status == 0, run.tracker_log
    delayed = analyze_bag(run.pc_bag)
    report("two-host circle, 50 ms delay, mean error", f"{delayed.errors.mean_m * 1e3:.2f} mm")
    assert delayed.errors.max_m < 0.05


@dataclass(frozen=True)
class Outage:
    """The wall-clock window the link was down, s."""

    start_s: float
    end_s: float


def _outage_run(
    link: TwoHosts, tmp_path: Path, domain: int, policy: str
) -> tuple[CircleRun, Outage]:
    window: list[float] = []

    def outage(_graph: Graph, tracker: NodeProcess) -> None:
        assert tracker.wait_for_log("started '", 40.0), tracker.log()
        time.sleep(1.5)  # past the 0.5 s ramp: the robot moves at full speed
        window.append(time.time())
        link.drop_incoming()
        time.sleep(OUTAGE_S)
        link.heal()
        window.append(time.time())

    run = circle_run(
        Graph(domain, tmp_path), tmp_path, link, fault=outage, on_odometry_resume=policy
    )
    return run, Outage(*window)


def _check_robot_stopped(run: CircleRun, outage: Outage, label: str) -> None:
    """The robot's own bag: wheel commands went to zero, then the robot stood, during the outage."""
    assert run.robot_bag is not None
    t_cmd, cmds = bag_series(run.robot_bag, "/wheel_commands")
    t_odom, odoms = bag_series(run.robot_bag, "/ground_truth/odom")
    zero = np.array([np.allclose(m.velocity, 0.0) for m in cmds])
    speed = np.array([np.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y) for m in odoms])
    inside = (t_cmd > outage.start_s) & (t_cmd < outage.end_s)
    moving_before = speed[(t_odom > outage.start_s - 0.5) & (t_odom < outage.start_s)]
    assert moving_before.size and moving_before.mean() > 0.05, "the robot was not moving"
    first_zero = t_cmd[inside & zero]
    assert first_zero.size, f"{label}: the wheel commands never went to zero during the outage"
    stop_cmd_s = first_zero[0] - outage.start_s
    # From then on to the end of the outage, zero only.
    after = inside & (t_cmd >= first_zero[0])
    assert zero[after].all(), f"{label}: non-zero wheel commands after the time-out"
    standing = (t_odom > outage.start_s) & (t_odom < outage.end_s) & (speed < STOPPED_M_S)
    assert standing.any(), f"{label}: the robot never stood still during the outage"
    stop_s = t_odom[standing][0] - outage.start_s
    report(
        f"link outage {OUTAGE_S:g} s ({label}), wheel commands zero after",
        f"{stop_cmd_s:.2f} s, robot at rest (< {STOPPED_M_S} m/s) after {stop_s:.2f} s "
        f"(cmd_timeout {CMD_TIMEOUT_S} s)",
    )
    # The drive's time-out (sim time, paced at real time) plus a loaded machine's slack.
    assert stop_cmd_s <= CMD_TIMEOUT_S + 0.3
    assert stop_s <= CMD_TIMEOUT_S + 0.8
    assert speed[(t_odom > outage.start_s + stop_s) & (t_odom < outage.end_s)].max() < 0.03


def test_a_2_s_outage_stops_the_robot_and_the_run_continues(link: TwoHosts, tmp_path: Path) -> None:
    run, outage = _outage_run(link, tmp_path, _domain(5), "continue")
    _check_robot_stopped(run, outage, "continue")
    assert run.tracker_status == 0, run.tracker_log
    assert "stall: continuing" in run.tracker_log, run.tracker_log
    assert "done 'circle'" in run.tracker_log, run.tracker_log
    result = analyze_bag(run.pc_bag)
    report(
        "link outage 2 s (continue), run finished, mean error",
        f"{result.errors.mean_m * 1e3:.2f} mm",
    )


def test_a_2_s_outage_stops_the_robot_and_the_run_aborts(link: TwoHosts, tmp_path: Path) -> None:
    run, outage = _outage_run(link, tmp_path, _domain(6), "abort")
    _check_robot_stopped(run, outage, "abort")
    assert run.tracker_status == 2, run.tracker_log
    assert "aborting as configured" in run.tracker_log, run.tracker_log
