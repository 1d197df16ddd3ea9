"""flightcore sweep: seeded conditions, serial == Ray row for row, resume, worker and node loss."""

from __future__ import annotations

import functools
import math
import os
import threading
import time
from pathlib import Path

import pytest

from flightcore.sweep import (
    FlightCase,
    SweepConfig,
    SweepError,
    draw_conditions,
    fly_case,
    parse_vary,
    read_rows,
    rows_equal,
    run_sweep,
    summarize,
)

# 10 runs x 2 controllers = 20 flights of 2 s: about 1 s of flying serially.
CONFIG = SweepConfig(
    "spiral-cylinder",
    ("stsmc", "pid"),
    10,
    parse_vary("mass=0.5:1.2,wind=0:6,wind_from=0:360,gust=0:2"),
    seed=7,
    duration_s=2.0,
)
ray_tests = pytest.mark.xdist_group("ray")


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    res = run_sweep(CONFIG, out, "serial", progress=False)
    assert res.flown == 20
    return res.rows, out


@pytest.fixture(scope="module")
def serial_rows(serial_sweep):
    return serial_sweep[0]


def test_vary_parsing_names_the_problem():
    assert parse_vary("mass=0.5:1.2, gust=1")[1].low == 1.0
    for bad, word in (
        ("mass=1.2:0.5", "LOW <= HIGH"),
        ("speed=1:2", "NAME one of"),
        ("wind=0:99", "must lie in"),
        ("mass=a:b", "numbers"),
        ("mass=0.5:1,mass=1:2", "twice"),
    ):
        with pytest.raises(SweepError, match=word):
            parse_vary(bad)
    with pytest.raises(SweepError, match="not enough to hover"):
        SweepConfig("spiral-cylinder", ("pid",), 1, parse_vary("mass=0.5:5"))


def test_conditions_are_seeded_per_run_and_per_parameter():
    vary = parse_vary("mass=0.5:1.2,wind=0:6")
    a, b = draw_conditions(7, 3, vary), draw_conditions(7, 3, vary)
    assert a == b and 0.5 <= a["mass_kg"] <= 1.2 and 0 <= a["wind_m_s"] <= 6
    assert draw_conditions(7, 4, vary) != a and draw_conditions(8, 3, vary) != a
    # adding a parameter leaves the others' draws alone (one stream per parameter)
    c = draw_conditions(7, 3, parse_vary("mass=0.5:1.2,wind=0:6,gust=0:2"))
    assert c["mass_kg"] == a["mass_kg"] and c["wind_m_s"] == a["wind_m_s"]


def test_rows_are_paired_complete_and_plausible(serial_rows):
    assert [(r["run_id"], r["controller"]) for r in serial_rows[:4]] == [
        (0, "stsmc"),
        (0, "pid"),
        (1, "stsmc"),
        (1, "pid"),
    ]
    for r0, r1 in zip(serial_rows[::2], serial_rows[1::2]):  # both controllers, same conditions
        assert {k: r0[k] for k in ("mass_kg", "wind_m_s", "gust_m_s", "wind_seed")} == {
            k: r1[k] for k in ("mass_kg", "wind_m_s", "gust_m_s", "wind_seed")
        }
    assert len({r["mass_kg"] for r in serial_rows}) == 10
    assert not any(r["crashed"] for r in serial_rows)
    assert all(math.isfinite(r["itae_z"]) and r["itae_z"] > 0 for r in serial_rows)
    s = summarize(serial_rows, CONFIG.controllers)
    assert [x["flights"] for x in s] == [10, 10] and s[0]["itae_z_p5"] <= s[0]["itae_z_p95"]


def test_wind_changes_the_flight():
    base = dict(
        run_id=0,
        controller="stsmc",
        scenario="spiral-cylinder",
        plant="thesis",
        seed=0,
        duration_s=2.0,
        mass_kg=None,
        wind_from_deg=90.0,
        gust_m_s=0.0,
        wind_seed=1,
    )
    calm, windy = fly_case(FlightCase(wind_m_s=0.0, **base)), fly_case(FlightCase(wind_m_s=6.0, **base))
    assert windy["itae_x"] > 1.5 * calm["itae_x"]


def test_resume_flies_only_the_missing_rows(serial_sweep, tmp_path):
    serial_rows, done = serial_sweep
    (tmp_path / "sweep.json").write_bytes((done / "sweep.json").read_bytes())
    lines = (done / "rows.csv").read_text().splitlines(keepends=True)
    journal = tmp_path / "rows.csv"
    journal.write_text("".join(lines[:6]) + lines[6][:25])  # 5 rows kept, a 6th cut by a "kill"
    again = run_sweep(CONFIG, tmp_path, "serial", progress=False)
    assert again.flown == 15
    assert rows_equal(again.rows, serial_rows)
    assert run_sweep(CONFIG, tmp_path, "serial", progress=False).flown == 0
    from dataclasses import replace  # fewer runs: a cut of the same sweep, nothing flown

    fewer = run_sweep(replace(CONFIG, runs=4), tmp_path, "serial", progress=False)
    assert fewer.flown == 0 and rows_equal(fewer.rows, serial_rows[:8])
    assert len(read_rows(journal)) == 20
    with pytest.raises(SweepError, match="another sweep"):
        run_sweep(SweepConfig("spiral-cylinder", ("stsmc",), 2), tmp_path, "serial")


@ray_tests
def test_ray_rows_identical_to_serial(ray_cluster, serial_rows, tmp_path):
    res = run_sweep(CONFIG, tmp_path, "ray", progress=False)
    assert res.engine == "ray" and res.flown == 20
    assert rows_equal(res.rows, serial_rows)
    assert (tmp_path / "results.parquet").exists()


def die_once(case: FlightCase, marker: str) -> dict:
    """Kill this worker process the first time run 3 is flown (a worker dying mid-task)."""
    if case.run_id == 3 and case.controller == "pid" and not os.path.exists(marker):
        Path(marker).write_text(str(os.getpid()))
        os._exit(1)
    return fly_case(case)


@ray_tests
def test_worker_killed_mid_task_every_row_once(ray_cluster, serial_rows, tmp_path):
    from .scale_helpers import register_by_value

    register_by_value(__name__)
    marker = tmp_path / "killed"
    res = run_sweep(
        CONFIG,
        tmp_path / "out",
        "ray",
        progress=False,
        worker=functools.partial(die_once, marker=str(marker)),
    )
    assert marker.exists(), "the worker was not killed"
    assert res.flown == 20 and rows_equal(res.rows, serial_rows)
    keys = [(r["run_id"], r["controller"]) for r in read_rows(tmp_path / "out" / "rows.csv")]
    assert len(keys) == len(set(keys)) == 20


def slow_fly(case: FlightCase) -> dict:
    time.sleep(0.3)  # keep tasks in flight on the node that is about to go
    return fly_case(case)


@ray_tests
def test_node_removed_mid_job(ray_cluster, serial_rows, tmp_path):
    from .scale_helpers import register_by_value

    register_by_value(__name__)
    node = ray_cluster.add_node(num_cpus=1)
    ray_cluster.wait_for_nodes()
    out = tmp_path / "out"
    result: dict = {}
    job = threading.Thread(
        target=lambda: result.update(r=run_sweep(CONFIG, out, "ray", progress=False, worker=slow_fly))
    )
    job.start()
    deadline = time.monotonic() + 120
    while len(read_rows(out / "rows.csv")) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    landed_before = len(read_rows(out / "rows.csv"))
    ray_cluster.remove_node(node)
    job.join(timeout=240)
    assert not job.is_alive()
    assert 3 <= landed_before < 20, "the node was not removed mid-job"
    assert rows_equal(result["r"].rows, serial_rows)
    keys = [(r["run_id"], r["controller"]) for r in read_rows(out / "rows.csv")]
    assert len(keys) == len(set(keys)) == 20
