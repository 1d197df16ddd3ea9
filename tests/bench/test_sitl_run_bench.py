"""benchmarks.sitl_run rows (the speed itself is measured by `make bench`, not asserted here)."""
from __future__ import annotations

from benchmarks.sitl_run import fly_survey, fly_survey_hil, sitl_benchmark


def test_quick_benchmark_row_has_the_table_columns():
    rows = sitl_benchmark(quick=True, hil=False)
    assert len(rows) == 1
    row = rows[0]
    assert row["sim_s"] == 18.0  # 20 s limit minus the 2 s EKF alignment before the mission
    assert row["realtime_factor"] > 0 and row["realtime_factor_cpu"] >= row["realtime_factor"] * 0.5
    assert set(row) >= {"vehicle", "mission", "wall_s_median", "max_speed_ok"}


def test_fly_survey_reports_an_unfinished_mission_honestly():
    r = fly_survey("stsmc", "truth", limit_s=6.0, network=False)
    assert not r["finished"] and r["sim_s"] == 4.0


def test_hil_pair_flies_the_same_mission_over_tcp():
    r = fly_survey_hil("stsmc", "ekf", limit_s=5.0, transport="tcp")
    assert not r["finished"] and abs(r["sim_s"] - 3.0) < 0.01 and r["wall_s"] > 0
