"""Two complete simulated robots in one ROS domain, in /r1 and /r2, at the same time.

Each runs its own graph (simulator, drive, tracker, recorder) as a separate ``mecanum-bringup
sim --namespace`` process on the same ``ROS_DOMAIN_ID``. No crosstalk: each bag holds only its
own robot's topics, each robot follows its own trajectory, and both meet the accuracy of a robot
alone.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from mecanum_bringup.analysis import analyze_bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STORE = get_typestore(Stores.ROS2_JAZZY)
RUNS = {"/r1": "circle", "/r2": "square"}


def _start(namespace: str, trajectory: str, out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mecanum_bringup.runner_cli",
            "sim",
            "--trajectory",
            trajectory,
            "--lockstep",
            "--namespace",
            namespace,
            "--no-figures",
            "--out",
            str(out),
        ],
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def test_two_namespaced_robots_share_a_domain_without_crosstalk(tmp_path: Path) -> None:
    procs = {ns: _start(ns, traj, tmp_path / ns.strip("/")) for ns, traj in RUNS.items()}
    outputs = {ns: p.communicate(timeout=400)[0] for ns, p in procs.items()}
    for ns, proc in procs.items():
        assert proc.returncode == 0, f"{ns} failed:\n{outputs[ns][-3000:]}"
    for ns, trajectory in RUNS.items():
        out = tmp_path / ns.strip("/")
        summary = json.loads((out / "summary.json").read_text())
        assert summary["trajectory"] == trajectory
        # As accurate as a robot alone (true-pose feedback: well under a millimetre).
        assert summary["mean_error_m"] < 1e-3, (ns, summary["mean_error_m"])
        assert summary["max_error_m"] < 3e-3, (ns, summary["max_error_m"])
        with Reader(out / "bag") as reader:
            topics = {c.topic: c.msgcount for c in reader.connections}
        assert topics, ns
        assert all(t.startswith(ns + "/") for t in topics), (ns, sorted(topics))
        for name in (
            "cmd_vel",
            "odom",
            "ground_truth/odom",
            "joint_states",
            "trajectory/reference",
        ):
            assert topics.get(f"{ns}/{name}", 0) > 0, (ns, name, sorted(topics))
        with Reader(out / "bag") as reader:
            odom = next(c for c in reader.connections if c.topic == f"{ns}/odom")
            _, _, raw = next(reader.messages(connections=[odom]))
            msg = STORE.deserialize_cdr(raw, odom.msgtype)
        prefix = ns.strip("/") + "/"
        assert (msg.header.frame_id, msg.child_frame_id) == (prefix + "odom", prefix + "base_link")
        # mecanum-analyze finds the robot's namespace in the bag by itself.
        analysis = analyze_bag(out / "bag")
        assert analysis.actual_topic == f"{ns}/ground_truth/odom"
        assert analysis.errors.mean_m == pytest.approx(summary["mean_error_m"])
