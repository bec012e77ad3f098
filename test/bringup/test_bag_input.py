"""analyze_bag: bags to aligned samples and metrics (analysis.bag_input and .alignment)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.bags import (
    STORE,
    T0_NS,
    circle_run_bag,
    twist_stamped_msg,
    write_bag,
)
from rosbags.rosbag2 import Reader

from mecanum_bringup.analyze import analyze_bag, format_table
from mecanum_bringup.errors import BagError


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_constant_offset_gives_that_error(tmp_path, storage):
    bag = circle_run_bag(tmp_path / "bag", storage=storage)
    result = analyze_bag(bag)
    e = result.errors
    assert result.actual_topic == "/ground_truth/odom"
    assert (result.trajectory, result.heading) == ("circle", "tangent")
    # The actual pose is sampled at 200 Hz and interpolated linearly on a circle of 1 m radius:
    # the chord error is below r * (w dt)^2 / 8 = 1.2e-5 m.
    assert e.mean_m == pytest.approx(0.01, abs=2e-5)
    assert e.max_m == pytest.approx(0.01, abs=2e-5)
    assert e.rmse_m == pytest.approx(0.01, abs=2e-5)
    assert e.heading_max_rad < 1e-3
    assert len(result.t_s) == 1001
    assert result.sim_duration_s == pytest.approx(20.0)
    assert result.command is not None and result.command.twist[0] == pytest.approx([0.5, 0.1, 0.6])


def test_growing_offset_and_partial_overlap(tmp_path):
    # actual starts 5 s late: only the overlapping reference samples count
    bag = circle_run_bag(tmp_path / "bag", offset=lambda t: (0.001 * t, 0.0), actual_shift_s=5.0)
    result = analyze_bag(bag)
    t_abs = result.t_s + result.t0_s - T0_NS * 1e-9
    assert t_abs[0] == pytest.approx(5.0)
    assert t_abs[-1] == pytest.approx(20.0)
    # error = 0.001 t (linear: interpolation is exact up to the circle's chord error)
    np.testing.assert_allclose(result.error_m, 0.001 * t_abs, atol=3e-5)
    assert result.errors.mean_m == pytest.approx(0.001 * 12.5, abs=3e-5)
    assert result.errors.max_m == pytest.approx(0.020, abs=3e-5)


def test_laps_from_status(tmp_path):
    bag = circle_run_bag(
        tmp_path / "bag",
        seconds=20.0,
        offset=lambda t: (0.01, 0.0) if t < 10.0 else (0.03, 0.0),
        lap_s=10.0,
        laps=2,
    )
    result = analyze_bag(bag)
    assert [lap.lap for lap in result.laps] == [1, 2]
    first, second = result.laps
    assert first.errors.mean_m == pytest.approx(0.01, abs=1e-4)
    assert second.errors.mean_m == pytest.approx(0.03, abs=2e-4)
    assert first.samples + second.samples == len(result.t_s)
    assert second.start_s == pytest.approx(10.0, abs=0.05)
    table = format_table([result])
    assert "lap 1" in table and "lap 2" in table


def test_actual_topic_falls_back_to_odom_and_is_selectable(tmp_path):
    bag = circle_run_bag(tmp_path / "bag", actual_topic="/odom", stamped_cmd=True)
    result = analyze_bag(bag)
    assert result.actual_topic == "/odom"
    assert result.command is not None and result.command.twist[-1] == pytest.approx([0.5, 0.1, 0.6])
    with pytest.raises(BagError, match="no messages on /ground_truth/odom"):
        analyze_bag(bag, actual_topic="/ground_truth/odom")


def test_commands_on_another_clock_are_left_out(tmp_path):
    bag = circle_run_bag(tmp_path / "bag", stamped_cmd=True)
    with_stop = tmp_path / "with_stop"
    messages = []
    with Reader(bag) as reader:
        for conn, t, data in reader.messages():
            messages.append(
                (conn.topic, conn.msgtype, t, STORE.deserialize_cdr(data, conn.msgtype))
            )
    # a stop command at shutdown stamped with the wall clock, received at the end of the run
    wall_ns = 1_797_000_000 * 1_000_000_000
    end_ns = messages[-1][2]
    stop = twist_stamped_msg(wall_ns, 0.0, 0.0, 0.0)
    messages.append(("/cmd_vel", "geometry_msgs/msg/TwistStamped", end_ns, stop))
    result = analyze_bag(write_bag(with_stop, messages))
    assert result.command is not None
    # every command is on the run's time axis; the stop shows where it was received
    assert result.command.t_s.min() == pytest.approx(0.0)
    assert result.command.t_s.max() == pytest.approx(20.0)
    assert len(result.command.t_s) >= 1001
    assert result.command.twist[-1] == pytest.approx([0.0, 0.0, 0.0])
