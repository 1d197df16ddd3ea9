"""fuzzy-stsmc in the registry and CLI, the schedule hook, the figures, the bench and the report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flightcore.control.base import GainSchedule
from flightcore.control.gains import StsmcAxisGains
from flightcore.control.registry import controller_names, make_controller
from flightcore.fuzzy.config import AXES, load_config
from flightcore.fuzzy.fast import exact_outputs
from flightcore.fuzzy.schedule import FuzzyGainSchedule
from flightcore.params import VehicleParams
from tools.reports.reproduce import disturbance_response

BASE = StsmcAxisGains(1.0, 1.0, 1.0, 1.0, 1.0)


def test_schedule_implements_the_hook_and_follows_the_fuzzy_systems():
    sched = FuzzyGainSchedule()
    assert isinstance(sched, GainSchedule)
    cfg = load_config()
    for a in AXES:
        e, s = 0.37 * cfg.axes[a].pid.input.hi, 0.21 * cfg.axes[a].st.input.hi
        g = sched.gains(a, e, s, BASE)
        assert isinstance(g, StsmcAxisGains)
        want = exact_outputs(cfg.axes[a].pid, e) + exact_outputs(cfg.axes[a].st, s)
        assert (g.kp, g.ki, g.kd, g.k1, g.k2) == pytest.approx(want, rel=1e-4)
        assert g == StsmcAxisGains(g.kp, g.ki, g.kd, g.k1, g.k2)  # a valid gain set
    with pytest.raises(ValueError, match="phi"):
        sched.gains("phi", math.nan, 0.1, BASE)
    with pytest.raises(ValueError, match="unknown axis"):
        sched.gains("w", 0.1, 0.1, BASE)


def test_registered_and_flies_a_short_flight_with_gains_in_range():
    assert "fuzzy-stsmc" in controller_names()
    c = make_controller("fuzzy-stsmc", VehicleParams())
    assert c.name == "fuzzy-stsmc" and c.gain_schedule is not None
    with pytest.raises(ValueError, match="gain_schedule"):
        make_controller("fuzzy-stsmc", VehicleParams(), gain_schedule=FuzzyGainSchedule())
    from flightcore.experiment import FlightSpec, fly

    res = fly(FlightSpec(controller="fuzzy-stsmc", trajectory="spiral-infinity", duration_s=2.0))
    cfg = load_config()
    for a in AXES:
        for out in cfg.axes[a].pid.outputs + cfg.axes[a].st.outputs:
            col = res.log.gains[:, res.log.gain_names.index(f"{out.name}_{a}")]
            assert out.lo <= col.min() and col.max() <= out.hi


def test_cli_sim_with_fuzzy_controller_prints_json(capsys):
    from flightcore.cli import main

    rc = main(
        [
            "sim",
            "--scenario",
            "spiral-cylinder",
            "--controller",
            "fuzzy-stsmc",
            "--duration",
            "1.5",
            "--json",
            "--no-progress",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "fuzzy-stsmc" and set(out["itae"]) == set(AXES)


def test_custom_ranges_file_is_used(tmp_path):
    src = load_config().source
    text = open(src).read().replace("universe_points = 1001", "universe_points = 501")
    p = tmp_path / "r.toml"
    p.write_text(text)
    c = make_controller("fuzzy-stsmc", VehicleParams(), fuzzy_ranges=p)
    assert c.gain_schedule.config.universe_points == 501


def test_membership_figures_written(tmp_path):
    from tools.docs.fuzzy_plots import main

    assert main(["--out", str(tmp_path), "--axis", "psi"]) == 0  # all six: make reproduce
    pngs = sorted(p.name for p in tmp_path.glob("fuzzy_*.png"))
    assert pngs == ["fuzzy_psi_pid.png", "fuzzy_psi_st.png"]
    assert all((tmp_path / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in pngs)


def test_benchmark_rows_side_by_side():
    from benchmarks.fuzzy import fuzzy_benchmark

    rows = fuzzy_benchmark(repeats=1, n_skfuzzy=5, n_ours=2000)
    assert {r["skfuzzy_universe_points"] for r in rows} == {1001, 101}
    for r in rows:
        assert r["ratio"] == pytest.approx(r["ours_evals_per_s"] / r["skfuzzy_evals_per_s"])


def test_disturbance_response_on_a_synthetic_flight():
    t = np.arange(0.0, 101.0, 0.001)
    ref = np.zeros((t.size, 3))
    ref[:, 2] = 5.0
    pos = ref.copy()
    push = (t >= 15.0) & (t <= 22.0)
    pos[push, 2] -= 0.15 * np.sin(np.pi * (t[push] - 15.0) / 7.0)  # peak 0.15 m at 18.5 s
    late = (t > 22.0) & (t <= 23.0)
    pos[late, 2] += 0.08 * (23.0 - t[late])  # overshoot above the band until 22.375 s
    pitch = (t >= 65.0) & (t <= 72.0)
    pos[pitch, 0] -= 0.03
    roll = (t >= 90.0) & (t <= 99.0)
    pos[roll, 1] += 0.07
    d = disturbance_response(t, pos, ref)
    assert d["dip_m"] == pytest.approx(0.15, abs=1e-6)
    assert d["recover_s"] == pytest.approx(0.375, abs=2e-3)
    assert d["x_pitch_pulse_m"] == pytest.approx(0.03)
    assert d["y_roll_pulse_m"] == pytest.approx(0.07)
    assert d["y_pitch_pulse_m"] == 0.0 and d["x_roll_pulse_m"] == 0.0
    short = disturbance_response(t[t < 30], pos[t < 30], ref[t < 30])
    assert math.isnan(short["recover_s"]) and math.isnan(short["y_roll_pulse_m"])


def test_report_pipeline_on_short_flights(tmp_path):
    from tools.reports import reproduce as r

    flights = r.fly_all(
        ("thesis",), ("smc", "fuzzy-stsmc"), r.SCENARIO_ORDER, 1.0, tmp_path / "figures", say=lambda m: None
    )
    # + the five diagnostics (mass told, nominal-mass ablation x2, fuzzy-median gains x2),
    # + smc@search (the searched SMC gains) on the two spiral cylinders
    assert len(flights) == 2 * len(r.SCENARIO_ORDER) + 5 + 2
    assert sum(f.controller == "smc@search" for f in flights) == 2
    assert sum(f.controller == r.NO_ESTIMATE for f in flights) == 2
    assert all(len(f.mass_kg) == len(f.t) for f in flights)
    report = r.write_report(flights, ("thesis",), tmp_path, tmp_path / "figures", 1.0, True)
    text = report.read_text()
    assert "Table 6.2" in text and "ours fuzzy-stsmc" in text and "thesis smc" in text
    assert "10.4" in text  # the thesis's SMC X ITAE, quoted
    assert "controller told 1.0 kg" in text and r.NO_ESTIMATE in text
    assert (tmp_path / "figures" / "repro_gains_square_thesis.png").exists()
