"""The cascades as black boxes: finite, saturated outputs for every input; NaN held and flagged;
loops run at their own rates; the gain-schedule hook."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcore.control import (
    CascadeController,
    CascadePid,
    StsmcAxisGains,
    controller_names,
    make_controller,
    register_controller,
)
from flightcore.control.base import ControlOutput
from flightcore.control.gains import AXES
from flightcore.control.registry import UnknownControllerError
from flightcore.params import VehicleParams
from flightcore.types import Reference, VehicleState

P = VehicleParams()
BUILT_IN = ("stsmc", "smc", "pid")


def hover_state(t: float = 0.0) -> VehicleState:
    w = P.hover_omega_rad_s
    return VehicleState.at_rest((0.0, 0.0, 5.0), 0.0, t, (w, w, w, w))


def assert_safe(out: ControlOutput) -> None:
    for v in (*out.u, *out.rotor_cmd_rad_s, *out.desired_euler_rad, *out.virtual_n, *out.sliding, *out.gains):
        assert math.isfinite(v)
    for w in out.rotor_cmd_rad_s:
        assert P.omega_min_rad_s <= w <= P.omega_max_rad_s


@pytest.mark.parametrize("name", BUILT_IN)
def test_hover_at_rest_gives_hover_speeds(name):
    c = make_controller(name, P)
    out = c.update(Reference((0.0, 0.0, 5.0)), hover_state(), 0.0)
    assert out.fault is None
    assert out.u[0] == pytest.approx(P.weight_n, rel=1e-6)
    for w in out.rotor_cmd_rad_s:
        assert w == pytest.approx(P.hover_omega_rad_s, rel=1e-6)  # 225.7 rad/s, Section 3.2


finite = st.floats(allow_nan=False, allow_infinity=False)
angle = st.floats(-math.radians(60), math.radians(60))


def vec3(lo: float, hi: float) -> st.SearchStrategy:
    return st.tuples(*(st.floats(lo, hi),) * 3)


@given(
    name=st.sampled_from(BUILT_IN),
    pos=vec3(-200, 200),
    vel=vec3(-15, 15),
    eul=st.tuples(angle, angle, st.floats(-4, 4)),
    er=vec3(-5, 5),
    w=st.tuples(*(st.floats(0, 400),) * 4),
    rpos=vec3(-200, 200),
    rvel=vec3(-10, 10),
    racc=vec3(-20, 20),
    ryaw=st.floats(-10, 10),
    ticks=st.integers(1, 4),
)
@settings(max_examples=150, deadline=None)
def test_property_any_state_and_reference_gives_finite_limited_rotor_speeds(
    name, pos, vel, eul, er, w, rpos, rvel, racc, ryaw, ticks
):
    c = make_controller(name, P)
    ref = Reference(rpos, rvel, racc, (0.0, 0.0, 0.0), ryaw, 0.5, 0.1)
    for k in range(ticks):
        state = VehicleState(0.002 * k, pos, vel, eul, er, er, w)
        out = c.update(ref, state, 0.002 * k)
        assert out.fault is None
        assert_safe(out)


@pytest.mark.parametrize("name", BUILT_IN)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_hold_the_last_safe_output(name, bad):
    c = make_controller(name, P)
    ref = Reference((0.0, 0.0, 5.0))
    good = c.update(ref, hover_state(0.0), 0.0)
    st_bad = replace(hover_state(0.01), position_m=(bad, 0.0, 5.0))
    held = c.update(ref, st_bad, 0.01)
    assert held.fault == "non-finite state"
    assert held.rotor_cmd_rad_s == good.rotor_cmd_rad_s
    assert_safe(held)
    held = c.update(Reference((0.0, bad, 5.0)), hover_state(0.02), 0.02)
    assert held.fault == "non-finite reference"
    assert_safe(held)
    back = c.update(ref, hover_state(0.03), 0.03)  # recovers as soon as inputs are finite
    assert back.fault is None


def test_non_finite_first_tick_holds_hover():
    c = make_controller("stsmc", P)
    out = c.update(Reference((math.nan, 0.0, 0.0)), hover_state(), 0.0)
    assert out.fault and out.u[0] == pytest.approx(P.weight_n)
    assert_safe(out)


def test_loops_run_at_their_own_rates():
    c = CascadeController(P, "stsmc", outer_rate_hz=100.0, inner_rate_hz=500.0)
    calls = {"outer": 0, "inner": 0}
    outer, inner = c._outer, c._inner

    def count_outer(*a):
        calls["outer"] += 1
        return outer(*a)

    def count_inner(*a):
        calls["inner"] += 1
        return inner(*a)

    c._outer, c._inner = count_outer, count_inner
    ref = Reference((0.0, 0.0, 5.0))
    outs = [c.update(ref, hover_state(k * 1e-3), k * 1e-3) for k in range(1000)]
    assert calls == {"outer": 100, "inner": 500}
    assert outs[1] is outs[0]  # held between inner ticks
    assert outs[2] is not outs[1]


class RecordingSchedule:
    def __init__(self, kd: float = 2.0) -> None:
        self.calls: list[tuple[str, float, float]] = []
        self.kd = kd

    def gains(self, axis, abs_error, abs_surface, base):
        self.calls.append((axis, abs_error, abs_surface))
        return StsmcAxisGains(base.kp, base.ki, self.kd, base.k1, base.k2)


def test_gain_schedule_is_asked_every_tick_for_every_axis():
    sched = RecordingSchedule()
    c = CascadeController(P, "stsmc", gain_schedule=sched, outer_rate_hz=500.0, inner_rate_hz=500.0)
    st0 = replace(hover_state(), position_m=(0.3, -0.2, 5.0))
    out = c.update(Reference((0.0, 0.0, 5.0)), st0, 0.0)
    assert [a for a, _, _ in sched.calls] == list(AXES)
    assert sched.calls[0][1] == pytest.approx(0.3) and sched.calls[1][1] == pytest.approx(0.2)
    assert all(e >= 0 and s >= 0 for _, e, s in sched.calls)
    kd_cols = [i for i, n in enumerate(c.gain_names) if n.startswith("kd_")]
    assert [out.gains[i] for i in kd_cols] == [2.0] * 6  # the scheduled gains are logged


def test_schedule_returning_kd_zero_is_caught_and_held():
    # a schedule that bypasses validation (object.__new__) and leaves kd unset/0 must not crash
    class KdZero:
        def gains(self, axis, abs_error, abs_surface, base):
            g = object.__new__(StsmcAxisGains)
            for f, v in (("kp", 1.0), ("ki", 1.0), ("kd", 0.0), ("k1", 1.0), ("k2", 1.0)):
                object.__setattr__(g, f, v)
            return g

    c = CascadeController(P, "stsmc", gain_schedule=KdZero())
    out = c.update(Reference((0.0, 0.0, 5.0)), hover_state(), 0.0)
    assert out.fault is not None and "kd" in out.fault
    assert_safe(out)


def test_registry():
    assert set(BUILT_IN) <= set(controller_names())
    with pytest.raises(UnknownControllerError, match="nope"):
        make_controller("nope", P)
    register_controller("test-pid-copy", CascadePid, replace=True)
    assert isinstance(make_controller("test-pid-copy", P), CascadePid)
    with pytest.raises(ValueError):
        register_controller("Bad Name", CascadePid)
    with pytest.raises(ValueError, match="only the STSMC"):
        CascadeController(P, "smc", gain_schedule=RecordingSchedule())
