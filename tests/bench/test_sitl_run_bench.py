"""benchmarks.sitl_run rows: their arithmetic and columns (the speed itself is measured by `make bench`, not
asserted here)."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.sitl_run import _row, fly_survey, fly_survey_hil, sitl_benchmark


def test_quick_benchmark_row_has_the_table_columns():
    rows = sitl_benchmark(quick=True, hil=False)
    assert len(rows) == 1
    row = rows[0]
    assert row["sim_s"] == 18.0  # 20 s limit minus the 2 s EKF alignment before the mission
    assert set(row) >= {
        "vehicle",
        "mission",
        "wall_s_median",
        "realtime_factor",
        "realtime_factor_cpu",
        "max_speed_ok",
    }
    # the factor is the row's own simulated / wall seconds (wall rounded to 10 ms in the row)
    assert row["realtime_factor"] == pytest.approx(row["sim_s"] / row["wall_s_median"], rel=0.02, abs=0.02)


def test_row_takes_medians_and_divides_simulated_by_wall_and_cpu_seconds():
    runs = iter(
        [
            {"sim_s": 30.0, "wall_s": 2.0, "cpu_s": 1.5, "finished": True},
            {"sim_s": 30.0, "wall_s": 6.0, "cpu_s": 5.0, "finished": True},
            {"sim_s": 30.0, "wall_s": 4.0, "cpu_s": 2.0, "finished": False},
        ]
    )
    row = _row("v", lambda _limit: next(runs), quick=False, repeats=3)
    assert row["wall_s_median"] == 4.0 and row["sim_s"] == 30.0
    assert row["realtime_factor"] == 7.5 and row["realtime_factor_cpu"] == 15.0
    assert row["max_speed_ok"] is False  # 7.5x is under the 10x target
    assert row["finished"] is False  # one of the three did not finish


def test_fly_survey_reports_an_unfinished_mission_honestly():
    r = fly_survey("stsmc", "truth", limit_s=6.0, network=False)
    assert not r["finished"] and r["sim_s"] == 4.0


def test_hil_pair_flies_the_same_mission_over_tcp():
    r = fly_survey_hil("stsmc", "ekf", limit_s=5.0, transport="tcp")
    assert not r["finished"] and abs(r["sim_s"] - 3.0) < 0.01


def test_tick_parts_add_up_to_the_tick_and_restore_the_methods():
    from benchmarks.sitl_run import _extract, tick_parts
    from sitl.app import VehicleApp

    before = VehicleApp.__dict__["_stack_task"]
    parts = tick_parts("stsmc", limit_s=4.0)
    assert VehicleApp.__dict__["_stack_task"] is before  # the timers are gone again
    names = {p["part"] for p in parts}
    assert {
        "controller (+ mixer)",
        "EKF",
        "MAVLink server (telemetry)",
        "plant",
        "sensors",
        "commander",
    } <= names
    assert sum(p["share"] for p in parts) == pytest.approx(1.0, abs=1e-9)
    assert all(p["us_per_tick"] > 0.0 for p in parts)
    assert _extract("no-such-commit-0000", Path("/nonexistent")) is None
