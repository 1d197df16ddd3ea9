"""The compiled flight (flightcore.compiled_flight) flies what the per-tick path flies.

Every SimLog array and the controller's state afterwards are compared between
`simulate(..., engine="compiled")` and `engine="python"` (the per-tick path, which
tests/speed/test_reference_logs.py pins to the logs of the code before the kernels). With
NUMBA_DISABLE_JIT=1 "compiled" runs the same loop kernel as plain Python, so these tests check
that loop either way. Also: which configurations fall back to the per-tick path, and a faulting
compiled flight flown again per tick.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from flightcore.compiled_flight import engine_from_env, prepare
from flightcore.control import compiled as cc
from flightcore.experiment import FlightSpec, build
from flightcore.loop import SIMLOG_ARRAYS, SimLog, initial_state_for, simulate
from flightcore.trajectory import Hover, SpiralCylinder, SpiralInfinity, Step, square_survey
from flightcore.types import Wrench


def _built(controller: str, plant: str, **options: Any) -> tuple[Any, Any]:
    spec = FlightSpec(
        controller=controller, plant=plant, trajectory="square", duration_s=1.0, controller_options=options
    ).resolved()
    p, c, _, _ = build(spec)
    return p, c


def _same_logs(a: SimLog, b: SimLog) -> None:
    for name in SIMLOG_ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.allclose(x, y, rtol=1e-12, atol=1e-15, equal_nan=True), name
    assert a.gain_names == b.gain_names and a.controller == b.controller and a.meta == b.meta
    assert (a.fault_ticks, a.first_fault) == (b.fault_ticks, b.first_fault)


def _both(controller: str, plant: str, trajectory: Any, duration_s: float, **options: Any) -> tuple[Any, ...]:
    out = []
    for engine in ("compiled", "python"):
        p, c = _built(controller, plant, **options)
        log = simulate(p, c, trajectory, duration_s, 1000.0, progress=False, engine=engine)
        out.append((log, p, c))
    return tuple(out)


CASES = [
    ("fuzzy-stsmc", "thesis", square_survey(), 3.0),
    ("fuzzy-stsmc", "full", SpiralCylinder(1.0), 1.0),
    ("stsmc", "full", square_survey(), 3.0),
    ("stsmc", "thesis", SpiralInfinity(1.0), 1.0),
    ("smc", "thesis", Step((0.0, 0.0, 1.0), (0.5, -0.5, 1.5), 0.3, 1.0, 0.0, 0.4), 1.0),
    ("smc", "full", Hover((1.0, 2.0, 3.0), 0.2, 1.0), 1.0),
    ("pid", "thesis", square_survey(), 3.0),
    ("pid", "full", SpiralCylinder(1.0), 1.0),
]


@pytest.mark.parametrize(("controller", "plant", "trajectory", "duration_s"), CASES)
def test_compiled_flight_equals_per_tick(
    controller: str, plant: str, trajectory: Any, duration_s: float
) -> None:
    (fast, p_fast, c_fast), (slow, p_slow, c_slow) = _both(controller, plant, trajectory, duration_s)
    _same_logs(fast, slow)
    # the plant and the controller end where the per-tick path leaves them
    sa, sb = p_fast.state, p_slow.state
    assert np.allclose(
        [*sa.position_m, *sa.velocity_m_s, *sa.euler_rad, *sa.rotor_speed_rad_s, sa.t_s],
        [*sb.position_m, *sb.velocity_m_s, *sb.euler_rad, *sb.rotor_speed_rad_s, sb.t_s],
        rtol=1e-12,
        atol=1e-15,
    )
    assert c_fast.last_output == c_slow.last_output
    assert c_fast.mass_kg == c_slow.mass_kg
    if controller == "pid":
        for name in (
            "_vel_int",
            "_acc_meas",
            "_v_prev",
            "_rate_int",
            "_rate_d",
            "_rate_prev",
            "_err",
            "_sat",
        ):
            assert getattr(c_fast, name) == getattr(c_slow, name), name
    else:
        assert c_fast.current_gains() == c_slow.current_gains()
        assert [a.surface.integral for a in c_fast._axes] == [a.surface.integral for a in c_slow._axes]
    assert c_fast.hover_thrust.updates == c_slow.hover_thrust.updates > 0
    # and the next tick of each controller gives the same output
    ref = trajectory.sample(duration_s)
    assert c_fast.update(ref, sa, duration_s) == c_slow.update(ref, sb, duration_s)


def test_mass_estimate_off_and_other_rates() -> None:
    logs = []
    for engine in ("compiled", "python"):
        p, c = _built("fuzzy-stsmc", "thesis", hover_thrust=False)
        logs.append(
            simulate(
                p, c, square_survey(), 2.0, 1000.0, inner_rate_hz=250.0, outer_rate_hz=100.0, engine=engine
            )
        )
    _same_logs(*logs)
    assert np.all(logs[0].mass_kg == logs[0].mass_kg[0])


def test_chunks_are_the_log() -> None:
    p, c = _built("stsmc", "thesis")
    chunks: list[SimLog] = []
    log = simulate(p, c, square_survey(), 2.5, 1000.0, engine="compiled", on_chunk=chunks.append, chunk_s=1.0)
    assert [len(ch.t) for ch in chunks] == [1000, 1000, 500]
    for name in SIMLOG_ARRAYS:
        assert np.array_equal(np.concatenate([getattr(ch, name) for ch in chunks]), getattr(log, name))
    assert chunks[-1].meta["duration_s"] == pytest.approx(0.5)


def test_what_falls_back_to_the_per_tick_path() -> None:
    p, c = _built("stsmc", "thesis")
    traj = square_survey()
    st = initial_state_for(traj, p)
    assert prepare(p, c, traj, 10, 1e-3, st, "compiled", False) is not None
    assert prepare(p, c, traj, 10, 1e-3, st, "python", False) is None
    assert prepare(p, c, traj, 10, 1e-3, st, "compiled", True) is None  # on_tick
    p.disturbance = lambda t: Wrench()
    assert prepare(p, c, traj, 10, 1e-3, st, "compiled", False) is None
    p.disturbance = None

    class SteppedDifferently(type(p)):  # type: ignore[misc]
        pass

    assert prepare(SteppedDifferently(p.params), c, traj, 10, 1e-3, st, "compiled", False) is None

    class Custom(type(traj)):  # type: ignore[misc]
        pass

    assert prepare(p, c, Custom(traj.waypoints), 10, 1e-3, st, "compiled", False) is None
    _, pid = _built("pid", "thesis")
    _, fuzzy = _built("fuzzy-stsmc", "thesis")
    assert cc.supports(fuzzy) and cc.supports(c) and cc.supports(pid)

    class Schedule:
        def gains(self, axis: str, abs_error: float, abs_surface: float, base: Any) -> Any:
            return base

    fuzzy.gain_schedule = Schedule()
    assert not cc.supports(fuzzy)  # any other schedule is asked per tick


def test_a_fault_flies_the_flight_again_per_tick(monkeypatch: pytest.MonkeyPatch) -> None:
    p, c = _built("stsmc", "thesis")
    cls = type(p)
    real = cls.fly_compiled
    calls = []

    def faulting(self: Any, flight: Any) -> bool:
        calls.append(real(self, flight))
        self._s[4] = 123.0  # part-way state: simulate must reset the plant
        return False

    monkeypatch.setattr(cls, "fly_compiled", faulting)
    log = simulate(p, c, square_survey(), 1.0, 1000.0, engine="compiled")
    assert calls == [True]
    p2, c2 = _built("stsmc", "thesis")
    _same_logs(log, simulate(p2, c2, square_survey(), 1.0, 1000.0, engine="python"))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # NUMBA_DISABLE_JIT=1: numpy's inf - inf
def test_cascade_tick_reports_a_fault_on_non_finite_input() -> None:
    p, c = _built("fuzzy-stsmc", "thesis")
    c.reset(p.state)
    a = cc.pack(c)
    st = np.zeros(19)
    st[15:19] = 400.0
    ref = np.zeros(15)
    assert cc.cascade_tick(0.0, st, ref, *a.args()) == cc.NEW
    st[4] = math.nan
    assert cc.cascade_tick(0.01, st, ref, *a.args()) == cc.FAULT
    st[4] = 0.0
    ref[13] = math.inf
    assert cc.cascade_tick(0.02, st, ref, *a.args()) == cc.FAULT


def test_engine_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FLIGHTCORE_ENGINE", "python")
    assert engine_from_env() == "python"
    monkeypatch.setenv("FLIGHTCORE_ENGINE", "fast")
    with pytest.raises(ValueError, match="FLIGHTCORE_ENGINE"):
        engine_from_env()
    p, c = _built("stsmc", "thesis")
    with pytest.raises(ValueError, match="engine"):
        simulate(p, c, square_survey(), 0.1, 1000.0, engine="numba")


@pytest.mark.parametrize("rate_hz", [500.0, 2000.0])  # 500 Hz: two RK4 substeps per tick
def test_other_plant_rates(rate_hz: float) -> None:
    logs = []
    for engine in ("compiled", "python"):
        p, c = _built("fuzzy-stsmc", "full")
        logs.append(simulate(p, c, square_survey(), 1.0, rate_hz, engine=engine))
    _same_logs(*logs)
    assert len(logs[0].t) == int(rate_hz)
