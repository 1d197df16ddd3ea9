"""The in-flight mass (hover-thrust) estimate: flightcore/control/hover_thrust.py.

The estimator is fed signals from an independent vertical simulation (a point mass integrated
here in closed form, eq. 3.48 with a chosen thrust profile), so a wrong regressor or filter
would show as a wrong mass, not as a self-consistent one.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcore.control.cascade import CascadeController
from flightcore.control.gains import (
    GAINS_PATH,
    GainError,
    HoverThrustConfig,
    default_gains,
    gains_from_mapping,
)
from flightcore.control.hover_thrust import HoverThrustEstimator
from flightcore.control.pid import CascadePid
from flightcore.experiment import FlightSpec, fly
from flightcore.params import VehicleParams

G = 9.81
NOMINAL_KG = 0.65


def vertical_flight(
    mass_kg: float, seconds: float, rate_hz: float = 200.0, noise_m_s: float = 0.0, seed: int = 1
):
    """(vz, Tz) samples of a point mass under Tz(t) = m g (1 + 0.3 sin 3t) (+ noise on vz).

    z'' = Tz/m - g = 0.3 g sin 3t exactly, so vz(t) = 0.1 g (1 - cos 3t)."""
    import random

    rnd = random.Random(seed)
    dt = 1.0 / rate_hz
    out = []
    for k in range(int(seconds * rate_hz)):
        t = k * dt
        tz = mass_kg * G * (1.0 + 0.3 * math.sin(3.0 * t))
        vz = 0.1 * G * (1.0 - math.cos(3.0 * t)) + rnd.gauss(0.0, noise_m_s)
        out.append((vz, tz))
    return out, dt


@pytest.mark.parametrize("true_kg", [0.4, 0.65, 1.0, 1.25])
def test_converges_to_the_true_mass_from_the_nominal_one(true_kg):
    est = HoverThrustEstimator(NOMINAL_KG, G)
    samples, dt = vertical_flight(true_kg, 3.0)
    for vz, tz in samples[:100]:  # the first 0.5 s
        est.update(vz, tz, dt)
    assert est.mass_kg == pytest.approx(true_kg, rel=0.03)
    for vz, tz in samples[100:]:
        est.update(vz, tz, dt)
    assert est.mass_kg == pytest.approx(true_kg, rel=2e-3)
    assert est.hover_thrust_n == pytest.approx(true_kg * G, rel=2e-3)
    assert 0.0 < est.mass_std_kg < 0.05


def test_velocity_noise_leaves_the_estimate_close():
    est = HoverThrustEstimator(NOMINAL_KG, G)
    samples, dt = vertical_flight(1.0, 20.0, noise_m_s=0.01)
    masses = []
    for vz, tz in samples:
        masses.append(est.update(vz, tz, dt))
    tail = masses[len(masses) // 2 :]
    assert sum(tail) / len(tail) == pytest.approx(1.0, rel=0.02)
    assert max(tail) - min(tail) < 0.15


def test_stays_within_its_bounds():
    cfg = HoverThrustConfig(min_mass_frac=0.8, max_mass_frac=1.25)
    est = HoverThrustEstimator(NOMINAL_KG, G, cfg)
    samples, dt = vertical_flight(2.0, 3.0)  # 3x nominal: beyond max_mass_frac
    for vz, tz in samples:
        est.update(vz, tz, dt)
    assert est.mass_kg == pytest.approx(1.25 * NOMINAL_KG)


def test_non_finite_samples_are_dropped_and_counted():
    est = HoverThrustEstimator(NOMINAL_KG, G)
    samples, dt = vertical_flight(1.0, 1.0)
    for vz, tz in samples[:50]:
        est.update(vz, tz, dt)
    before = est.mass_kg
    for bad in ((math.nan, 6.0, dt), (0.1, math.inf, dt), (0.1, 6.0, math.nan), (0.1, 6.0, 0.0)):
        assert est.update(*bad) == before
    assert est.rejected == 4 and est.mass_kg == before


def test_no_learning_at_idle_thrust():
    """On the ground at idle the vehicle does not move although Tz << m g: eq. 3.48 does not
    hold there, and the thrust gate keeps the estimate where it was."""
    est = HoverThrustEstimator(NOMINAL_KG, G)
    for _ in range(1000):
        est.update(0.0, 0.2 * NOMINAL_KG * G, 0.005)
    assert est.mass_kg == NOMINAL_KG and est.updates == 0


def test_reset_returns_to_the_nominal_mass():
    est = HoverThrustEstimator(NOMINAL_KG, G)
    samples, dt = vertical_flight(1.0, 1.0)
    for vz, tz in samples:
        est.update(vz, tz, dt)
    assert est.mass_kg > 0.9
    est.reset()
    assert est.mass_kg == NOMINAL_KG and est.updates == 0


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-50, 50), st.floats(-100, 100), st.floats(1e-4, 0.1)), min_size=1, max_size=60
    )
)
def test_any_finite_input_keeps_a_finite_bounded_estimate(rows):
    cfg = HoverThrustConfig()
    est = HoverThrustEstimator(NOMINAL_KG, G, cfg)
    for vz, tz, dt in rows:
        m = est.update(vz, tz, dt)
        assert math.isfinite(m)
        assert cfg.min_mass_frac * NOMINAL_KG * (1 - 1e-12) <= m
        assert m <= cfg.max_mass_frac * NOMINAL_KG * (1 + 1e-12)


# -- configuration ------------------------------------------------------------------------------
def _gains_data() -> dict:
    return tomllib.loads(GAINS_PATH.read_text())


def test_the_gains_file_enables_it_and_a_bad_value_is_named():
    data = _gains_data()
    assert gains_from_mapping(data).hover_thrust.enabled is True
    data["hover_thrust"]["filter_tau_s"] = -1.0
    with pytest.raises(GainError, match="filter_tau_s"):
        gains_from_mapping(data)
    data = _gains_data()
    data["hover_thrust"]["tau"] = 0.1
    with pytest.raises(GainError, match=r"unknown key.*tau"):
        gains_from_mapping(data)
    for bad in (
        {"enabled": 1},
        {"min_mass_frac": 1.5},
        {"min_thrust_frac": 1.0},
        {"accel_noise_m_s2": math.nan},
    ):
        with pytest.raises(GainError):
            HoverThrustConfig(**bad)


def test_controller_option_turns_it_on_and_off():
    p = VehicleParams()
    assert CascadeController(p, "stsmc").hover_thrust is not None
    assert CascadeController(p, "stsmc", hover_thrust=False).hover_thrust is None
    assert CascadePid(p, hover_thrust=False).hover_thrust is None
    off = HoverThrustConfig(enabled=False)
    assert CascadeController(p, "smc", hover_thrust=off).hover_thrust is None
    slow = HoverThrustConfig(inv_mass_walk_per_kg_sqrt_s=0.0)
    c = CascadeController(p, "smc", hover_thrust=slow)
    assert c.hover_thrust is not None and c.hover_thrust.config == slow
    with pytest.raises(GainError, match="hover_thrust"):
        CascadeController(p, "stsmc", hover_thrust="yes")  # type: ignore[arg-type]
    # off, then on at run time (MPC_USE_HTE = 1): the gain file's settings, from the nominal mass
    c = CascadeController(p, "stsmc", hover_thrust=False)
    c.set_mass_estimation(True)
    assert c.hover_thrust is not None and c.hover_thrust.config == default_gains().hover_thrust
    assert c.mass_kg == NOMINAL_KG
    c.set_mass_estimation(False)
    assert c.hover_thrust is None


@pytest.mark.parametrize("controller", ["stsmc", "smc", "pid"])
def test_every_cascade_learns_a_heavier_vehicle_in_flight(controller):
    """The same estimator in every baseline (fair comparisons): 1.0 kg flown as 0.65 kg."""
    res = fly(FlightSpec(controller=controller, trajectory="hover", duration_s=4.0, true_mass_kg=1.0))
    assert res.log.mass_kg[0] == pytest.approx(NOMINAL_KG)
    assert res.log.mass_kg[-1] == pytest.approx(1.0, rel=0.02)
    assert res.summary()["final_mass_used_kg"] == pytest.approx(1.0, rel=0.02)
    off = fly(
        FlightSpec(
            controller=controller,
            trajectory="hover",
            duration_s=4.0,
            true_mass_kg=1.0,
            controller_options={"hover_thrust": False},
        )
    )
    assert (off.log.mass_kg == NOMINAL_KG).all()


def test_set_landed_freezes_the_estimate():
    c = CascadeController(VehicleParams(), "stsmc")
    est = c.hover_thrust
    assert est is not None and c.landed is False
    c.set_landed(True)
    from flightcore.types import Reference, VehicleState

    w = 0.5 * VehicleParams().hover_omega_rad_s  # spooling up on the ground
    st0 = VehicleState.at_rest((0.0, 0.0, 0.0), 0.0, 0.0, (w,) * 4)
    for k in range(400):
        c.update(Reference((0.0, 0.0, 1.0)), replace(st0, t_s=k * 1e-3), k * 1e-3)
    assert est.updates == 0 and c.mass_kg == NOMINAL_KG
