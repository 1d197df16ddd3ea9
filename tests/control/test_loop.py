"""The lockstep runner: log layout, determinism, CSV, disturbance injection, bad arguments."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from flightcore.control import make_controller
from flightcore.loop import CSV_BASE_COLUMNS, simulate
from flightcore.params import VehicleParams
from flightcore.ports import load_plant_class
from flightcore.scenarios import load_disturbance
from flightcore.trajectory import Hover, SpiralInfinity
from flightcore.types import Wrench

P = VehicleParams()


def fly(controller="stsmc", plant="thesis", traj=None, duration=2.0, **kw):
    plant_obj = load_plant_class(plant)(P)
    return simulate(
        plant_obj,
        make_controller(controller, P),
        traj or SpiralInfinity(30.0),
        duration,
        **{"progress": False, **kw},
    )


def test_log_has_one_row_per_tick_and_every_signal():
    log = fly(duration=1.0)
    n = 1000
    assert log.t.shape == (n,) and log.t[1] == pytest.approx(1e-3)
    for name, width in (
        ("position", 3),
        ("velocity", 3),
        ("euler", 3),
        ("ref_position", 3),
        ("ref_euler", 3),
        ("u", 4),
        ("omega_cmd", 4),
        ("omega", 4),
        ("virtual", 3),
        ("sliding", 6),
    ):
        assert getattr(log, name).shape == (n, width), name
    assert log.gains.shape == (n, 30) and log.gain_names[:5] == ("kp_x", "ki_x", "kd_x", "k1_x", "k2_x")
    assert log.sim_time_s == pytest.approx(1.0)
    assert np.isfinite(log.table()).all()
    assert log.meta["inner_rate_hz"] == 500.0 and log.meta["outer_rate_hz"] == 200.0


def test_runs_are_bit_identical():
    a, b = fly(duration=1.5), fly(duration=1.5)
    assert np.array_equal(a.table(), b.table())


def test_csv_header_and_rows(tmp_path):
    log = fly(controller="smc", duration=0.5)
    path = log.to_csv(tmp_path / "sub" / "log.csv")
    with open(path) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert tuple(header[: len(CSV_BASE_COLUMNS)]) == CSV_BASE_COLUMNS
    assert header[21:25] == ["kp_x", "ki_x", "kd_x", "k_x"]
    assert header[-7:] == ["s_x", "s_y", "s_z", "s_phi", "s_theta", "s_psi", "mass_kg"]
    assert len(rows) == 1 + 500 and all(len(r) == len(header) for r in rows)
    # hover at the nominal mass: the in-flight estimate stays at it
    assert float(rows[-1][-1]) == pytest.approx(0.65, rel=1e-3)
    assert float(rows[2][0]) == pytest.approx(1e-3)


def test_rates_can_be_overridden_and_are_checked():
    log = fly(duration=0.2, inner_rate_hz=250.0, outer_rate_hz=50.0)
    assert log.meta["inner_rate_hz"] == 250.0
    # inner output held for 4 plant ticks
    assert np.all(log.u[0] == log.u[3]) and not np.all(log.u[3] == log.u[4])
    with pytest.raises(ValueError, match="exceed the plant rate"):
        fly(duration=0.2, inner_rate_hz=2000.0)
    with pytest.raises(ValueError, match="duration"):
        fly(duration=-1.0)
    with pytest.raises(ValueError, match="plant_rate_hz"):
        fly(duration=1.0, plant_rate_hz=float("nan"))


def test_disturbance_reaches_the_plant():
    def push(t: float) -> Wrench:
        return Wrench((0.0, 0.0, -3.0)) if t >= 1.0 else Wrench()

    calm = fly(traj=Hover((0.0, 0.0, 5.0), 0.0, 3.0), duration=3.0)
    hit = fly(traj=Hover((0.0, 0.0, 5.0), 0.0, 3.0), duration=3.0, disturbance=push)
    assert np.abs(calm.position[:, 2] - 5.0).max() < 1e-6
    assert (5.0 - hit.position[:, 2]).max() > 0.05  # it sags, then the loop fights back
    assert load_disturbance("thesis")(16.0).force_world_n == (0.0, 0.0, -0.7)


def test_progress_line():
    import io

    buf = io.StringIO()
    fly(duration=1.0, progress=None)  # not a terminal: silent
    simulate(
        load_plant_class("thesis")(P),
        make_controller("pid", P),
        SpiralInfinity(2.0),
        1.0,
        progress=True,
        progress_stream=buf,
    )
    assert "simulated" in buf.getvalue() and "real time" in buf.getvalue()


def test_plots_include_gains_when_they_change(tmp_path):
    from flightcore.control import CascadeController, StsmcAxisGains
    from flightcore.plots import plot_flight

    class Wobble:  # a schedule whose kp follows |e|, like the fuzzy tuner's
        def gains(self, axis, abs_error, abs_surface, base):
            return StsmcAxisGains(base.kp * (1.0 + min(abs_error, 1.0)), base.ki, base.kd, base.k1, base.k2)

    c = CascadeController(P, "stsmc", gain_schedule=Wobble())
    log = simulate(load_plant_class("thesis")(P), c, SpiralInfinity(30.0), 1.0, progress=False)
    assert np.ptp(log.gains[:, 0]) > 0.0  # kp_x moved and was logged
    names = sorted(p.name for p in plot_flight(log, tmp_path, "t"))
    assert names == ["control_inputs.png", "gains.png", "path_3d.png", "tracking.png", "virtual_inputs.png"]
    assert all((tmp_path / n).stat().st_size > 10_000 for n in names)
