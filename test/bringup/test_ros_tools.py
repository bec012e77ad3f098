"""The suite as a ROS 2 user gets it: ``colcon build``/``colcon test`` with the real colcon from
PyPI on a clean copy of the repository, then ``ros2 pkg``, ``ros2 run`` and ``ros2 launch`` (the
real jazzy tools) on the install. See test/helpers/ros_tools.py for how the tools are installed.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from mecanum_bringup.ament_layout import PYTHON_PACKAGES, console_scripts, script_package

# The first test also builds the tools venv (about 40 s, minutes on a loaded machine).
pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = console_scripts(ROOT / "pyproject.toml")
INDEX = "share/ament_index/resource_index/packages"


def _install(ws: Path) -> Path:
    return ws / "install" / "mecanum"


def _check_install_tree(prefix: Path) -> None:
    for package in ("mecanum", *PYTHON_PACKAGES):
        assert (prefix / INDEX / package).is_file(), f"no ament index marker for {package}"
        manifest = ET.parse(prefix / "share" / package / "package.xml").getroot()
        assert manifest.findtext("name") == package
    for name, target in SCRIPTS.items():
        launcher = prefix / "lib" / script_package(target) / name
        assert launcher.is_file(), launcher
    share = prefix / "share"
    for path in (
        "mecanum_bringup/launch/sim.launch.py",
        "mecanum_bringup/launch/robot.launch.py",
        "mecanum_description/config/robot.yaml",
    ):
        assert (share / path).is_file(), path
    assert list((share / "mecanum_description" / "urdf").glob("*.xacro")), "no xacro installed"


def test_colcon_build_installs_the_ros_layout(colcon_workspace):
    _check_install_tree(_install(colcon_workspace))
    # Nothing of the suite comes from anywhere but the install (the tools venv has no copy).
    assert not (_install(colcon_workspace) / "lib" / "python3.11" / "site-packages").is_symlink()


def test_colcon_build_symlink_install(ros_tools, tmp_path):
    from helpers.ros_tools import clean_copy  # noqa: PLC0415

    clean_copy(tmp_path / "src" / "mecanum")
    done = ros_tools.run(["colcon", "build", "--symlink-install"], cwd=tmp_path)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    prefix = _install(tmp_path)
    _check_install_tree(prefix)
    assert (prefix / "share/mecanum_bringup/launch/sim.launch.py").is_symlink()
    ran = ros_tools.run(
        ["ros2", "run", "mecanum_kinematics", "mecanum-kinematics"],
        cwd=tmp_path,
        setup=tmp_path / "install" / "setup.bash",
        timeout=60,
    )
    assert ran.returncode == 0, ran.stderr
    assert "strafe" in ran.stdout.lower()


def test_ros2_pkg_finds_every_package_and_its_manifest(ros_tools, colcon_workspace):
    setup = colcon_workspace / "install" / "setup.bash"
    listed = ros_tools.run(["ros2", "pkg", "list"], cwd=colcon_workspace, setup=setup)
    assert listed.returncode == 0, listed.stderr
    for package in ("mecanum", *PYTHON_PACKAGES):
        assert package in listed.stdout.split(), package
    xml = ros_tools.run(["ros2", "pkg", "xml", "mecanum_sim"], cwd=colcon_workspace, setup=setup)
    assert xml.returncode == 0, xml.stderr
    assert "<name>mecanum_sim</name>" in xml.stdout
    exes = ros_tools.run(["ros2", "pkg", "executables"], cwd=colcon_workspace, setup=setup)
    found = {tuple(line.split()) for line in exes.stdout.splitlines()}
    for name, target in SCRIPTS.items():
        assert (script_package(target), name) in found, name


def test_ros2_run_help_of_every_executable(ros_tools, colcon_workspace):
    """``ros2 run PKG EXE --help`` (and ``-h``) prints usage and exits 0, starting nothing."""
    setup = colcon_workspace / "install" / "setup.bash"
    for name, target in sorted(SCRIPTS.items()):
        for flag in ("--help", "-h"):
            done = ros_tools.run(
                ["ros2", "run", script_package(target), name, flag],
                cwd=colcon_workspace,
                setup=setup,
                timeout=60,
            )
            assert done.returncode == 0, f"{name} {flag}: {done.stderr[-2000:]}"
            assert "usage:" in done.stdout, f"{name} {flag}: {done.stdout[:500]}"


def test_colcon_test_collects_and_runs(ros_tools, colcon_workspace):
    """``colcon test``: every test module imports in the installed environment; a part runs."""
    collect = ros_tools.run(
        ["colcon", "test", "--pytest-args", "--collect-only", "-q"],
        cwd=colcon_workspace,
        setup=colcon_workspace / "install" / "setup.bash",
    )
    assert collect.returncode == 0, collect.stdout[-3000:] + collect.stderr[-3000:]
    run = ros_tools.run(
        [
            "colcon", "test", "--pytest-args",
            "test/kinematics/test_geometry.py", "test/bringup/test_outputs.py",
            "test/bringup/test_ament_layout.py",
        ],
        cwd=colcon_workspace,
        setup=colcon_workspace / "install" / "setup.bash",
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    result = ros_tools.run(["colcon", "test-result", "--verbose"], cwd=colcon_workspace, timeout=60)
    assert result.returncode == 0, result.stdout[-3000:]
    summary = re.search(r"(\d+) tests, (\d+) errors, (\d+) failures", result.stdout)
    assert summary is not None, result.stdout
    tests, errors, failures = (int(g) for g in summary.groups())
    assert tests > 20 and errors == 0 and failures == 0, result.stdout


def _launch(ros_tools, ws: Path, tmp_path: Path, file: str, *args: str, timeout: float = 240):
    params = tmp_path / "tracker.yaml"
    params.write_text("circle_radius: 0.1\nramp_time: 0.3\npeak_speed: 0.1\nstart_delay: 0.5\n")
    bag = tmp_path / "bag"
    done = ros_tools.run(
        [
            "ros2", "launch", "mecanum_bringup", file, f"tracker_params:={params}",
            f"bag:={bag}", *args,
        ],
        cwd=tmp_path,
        setup=ws / "install" / "setup.bash",
        timeout=timeout,
    )  # fmt: skip
    return done, bag


def _stamps(bag: Path, topic: str) -> set[int]:
    """The header stamps (ns) of a topic's messages in a bag."""
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return {
            (m := reader.deserialize(raw, c.msgtype)).header.stamp.sec * 10**9
            + m.header.stamp.nanosec
            for c, _, raw in reader.messages(connections=connections)
        }


_DONE = re.compile(
    r"done '(\w+)' after [\d.]+ s: position error mean ([\d.]+) mm, max ([\d.]+) mm"
    r" over (\d+) odometry samples"
)


@pytest.mark.parametrize(
    ("lockstep", "heading", "odom"),
    [
        ("true", "fixed", "ground-truth"),
        ("true", "tangent", "wheel"),
        ("false", "fixed", "ground-truth"),
    ],
    ids=["lockstep-fixed-truth", "lockstep-tangent-wheel", "paced-fixed-truth"],
)
def test_ros2_launch_sim_ends_by_itself_with_a_closed_bag(
    ros_tools, colcon_workspace, tmp_path, lockstep, heading, odom
):
    from mecanum_bringup.analyze import analyze_bag  # noqa: PLC0415

    done, bag = _launch(
        ros_tools, colcon_workspace, tmp_path, "sim.launch.py", "trajectory:=circle",
        f"lockstep:={lockstep}", f"heading:={heading}", f"odom:={odom}",
    )  # fmt: skip
    output = done.stdout + done.stderr
    assert done.returncode == 0, output[-4000:]
    finished = _DONE.search(output)
    assert finished is not None, output[-4000:]
    assert (bag / "metadata.yaml").is_file(), "the bag was not closed"
    result = analyze_bag(bag)
    assert result.errors.mean_m < 0.01
    if odom == "ground-truth":
        # One reference per odometry sample the tracker judged, stamped with that sample's stamp
        # (paced runs included), so the bag's analysis and the tracker's own figure judge the
        # same samples. Stamped with the command's time (one per timer tick, up to a period after
        # its pose), a paced run's bag held more references than samples and showed 3.5 times
        # the tracker's error.
        samples = int(finished.group(4))
        references = _stamps(bag, "/trajectory/reference")
        # The recorder joins on its graph poll: on a loaded machine it missed the first 1.3 s
        # (65 of 330 references) once, so only the upper bound is exact.
        assert samples // 2 <= len(references) <= samples
        tracker_mean_m = float(finished.group(2)) * 1e-3
        # Not exact for the same reason (the first samples, on the ramp, are the smallest).
        assert result.errors.mean_m == pytest.approx(tracker_mean_m, rel=0.35, abs=2e-6)
    else:
        assert result.actual_topic == "/ground_truth/odom"


def test_ros2_launch_aborted_run_ends_with_a_non_zero_status(ros_tools, colcon_workspace, tmp_path):
    never = tmp_path / "never.yaml"
    never.write_text("odom_topic: /no_odometry_here\nfirst_odom_timeout: 1.0\n")
    done = ros_tools.run(
        [
            "ros2", "launch", "mecanum_bringup", "sim.launch.py", "lockstep:=false",
            f"tracker_params:={never}", "record:=false",
        ],
        cwd=tmp_path,
        setup=colcon_workspace / "install" / "setup.bash",
        timeout=120,
    )  # fmt: skip
    output = done.stdout + done.stderr
    assert done.returncode != 0, output[-3000:]
    assert "trajectory_tracker exited with status 2 (aborted)" in output, output[-3000:]


def test_ros2_launch_robot_on_the_virtual_opencr(ros_tools, colcon_workspace, tmp_path):
    from helpers.virtual_opencr import VirtualOpenCR  # noqa: PLC0415

    from mecanum_bringup.analyze import analyze_bag  # noqa: PLC0415

    board = VirtualOpenCR()
    try:
        done, bag = _launch(
            ros_tools, colcon_workspace, tmp_path, "robot.launch.py", f"port:={board.path}",
            "trajectory:=circle",
        )  # fmt: skip
    finally:
        board.stop()
    output = done.stdout + done.stderr
    assert done.returncode == 0, output[-4000:]
    assert _DONE.search(output) is not None, output[-4000:]
    result = analyze_bag(bag)
    assert result.actual_topic == "/odom"  # the real robot has no ground truth
    # Real time over a real serial link: on a loaded 2-core machine (load average 16) the
    # wheel-odometry error of this small circle was 10.9 mm and 35 mm; accuracy is for bench/,
    # this test is about the launch running the real robot's graph to its end.
    assert result.errors.mean_m < 0.05
