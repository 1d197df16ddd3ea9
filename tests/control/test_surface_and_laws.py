"""PID sliding surface with anti-windup, and the SMC / STSMC axis laws against the thesis's
equations written out independently."""

from __future__ import annotations

import math

import pytest

from flightcore.control.gains import (
    AxisLimits,
    GainError,
    SmcAxisGains,
    StsmcAxisGains,
    default_gains,
    load_gains,
)
from flightcore.control.smc import SmcAxis
from flightcore.control.stsmc import StsmcAxis
from flightcore.control.surface import PidSurface


def test_integral_is_clamped():
    s = PidSurface(integral_limit=0.5)
    for _ in range(10_000):
        s.integrate(3.0, 0.01)
    assert s.integral == 0.5
    for _ in range(10_000):
        s.integrate(-3.0, 0.01)
    assert s.integral == -0.5


def test_conditional_integration_freezes_only_into_the_limit():
    s = PidSurface(integral_limit=10.0)
    s.integrate(1.0, 0.1)
    assert s.integral == pytest.approx(0.1)
    # output clipped at the top (+1): negative e would push u further up -> frozen
    s.integrate(-1.0, 0.1, saturation_dir=1.0)
    assert s.integral == pytest.approx(0.1)
    # positive e pushes u down, out of the limit -> allowed
    s.integrate(1.0, 0.1, saturation_dir=1.0)
    assert s.integral == pytest.approx(0.2)
    s.integrate(1.0, 0.1, saturation_dir=-1.0)  # clipped at the bottom: frozen
    assert s.integral == pytest.approx(0.2)


def test_kd_must_be_positive_rule_4():
    with pytest.raises(GainError, match="kd"):
        StsmcAxisGains(1.0, 1.0, 0.0, 1.0, 1.0)
    with pytest.raises(GainError, match="kd"):
        SmcAxisGains(1.0, 1.0, -1.0, 1.0)
    with pytest.raises(GainError, match="k1"):
        StsmcAxisGains(1.0, 1.0, 1.0, float("nan"), 1.0)
    with pytest.raises(GainError, match="integral_limit"):
        AxisLimits(0.0, 1.0)


def test_smc_matches_eq_4_19_and_4_70():
    lim = AxisLimits(10.0, 10.0)
    g = SmcAxisGains(kp=3.0, ki=2.0, kd=0.5, k=1.5)
    ax = SmcAxis(lim)
    m, e, ed, xdd_d, dt = 0.65, 0.2, -0.1, 0.7, 0.01
    u = ax.update(g, e, ed, xdd_d, 0.0, m, dt, 0.0)
    integral = e * dt
    s = g.kp * e + g.ki * integral + g.kd * ed  # eq. 4.11
    want = m / g.kd * (-g.k * math.copysign(1.0, s) + g.kd * xdd_d - g.kp * ed - g.ki * e)
    assert u == pytest.approx(want, rel=1e-12)  # eq. 4.19
    assert ax.last_s == pytest.approx(s)
    # attitude form, eq. 4.70 with the model terms a1 X10 X12 + a2 X10
    ixx, a1, a2, x10, x12, phidd_d = 7.5e-3, -0.73, 0.01, 0.3, -0.2, 1.1
    ax2 = SmcAxis(lim)
    drift = a1 * x10 * x12 + a2 * x10
    u2 = ax2.update(g, e, ed, phidd_d, drift, ixx, dt, 0.0)
    b1 = 1.0 / ixx
    want2 = (
        1.0
        / (g.kd * b1)
        * (
            -g.k * math.copysign(1.0, s)
            + g.kd * phidd_d
            - g.kp * ed
            - g.ki * e
            - g.kd * a1 * x10 * x12
            - a2 * x10 * g.kd
        )
    )
    assert u2 == pytest.approx(want2, rel=1e-12)


def test_smc_boundary_layer_is_a_saturation():
    g = SmcAxisGains(kp=1.0, ki=0.0, kd=1.0, k=2.0, boundary_layer=1.0)
    ax = SmcAxis(AxisLimits(1.0, 1.0))
    u = ax.update(g, 0.25, 0.0, 0.0, 0.0, 1.0, 0.001, 0.0)  # S = 0.25 inside the layer
    assert u == pytest.approx(-2.0 * 0.25 - 1.0 * 0.0)


def test_stsmc_matches_eq_4_111_and_nu_is_int_k2_sign():
    g = StsmcAxisGains(kp=3.0, ki=2.0, kd=0.5, k1=1.2, k2=0.8)
    ax = StsmcAxis(AxisLimits(10.0, 10.0))
    m, dt = 0.65, 0.01
    nu = 0.0
    integral = 0.0
    for e, ed, acc in ((0.2, -0.1, 0.7), (0.15, -0.2, 0.6), (-0.05, 0.1, 0.5)):
        integral += e * dt
        s = g.kp * e + g.ki * integral + g.kd * ed
        sg = math.copysign(1.0, s)
        want = (
            m / g.kd * (-g.k1 * math.sqrt(abs(s)) * sg - nu + g.kd * acc - g.kp * ed - g.ki * e)
        )  # eq. 4.111 with nu = int k2 sign(S) dt (docs/thesis.md slip 5)
        assert ax.update(g, e, ed, acc, 0.0, m, dt, 0.0) == pytest.approx(want, rel=1e-12)
        nu += g.k2 * sg * dt
        assert ax.nu == pytest.approx(nu)


def test_stsmc_nu_stays_bounded_and_freezes_into_saturation():
    g = StsmcAxisGains(1.0, 0.0, 1.0, 1.0, 100.0)
    ax = StsmcAxis(AxisLimits(integral_limit=1.0, nu_limit=3.0))
    for _ in range(1000):
        ax.update(g, 1.0, 0.0, 0.0, 0.0, 1.0, 0.01, 0.0)
    assert ax.nu == 3.0 and ax.surface.integral == 1.0
    ax.reset()
    # S > 0 grows nu, which lowers u: frozen when the output sits at its lower limit
    for _ in range(10):
        ax.update(g, 1.0, 0.0, 0.0, 0.0, 1.0, 0.01, -1.0)
    assert ax.nu == 0.0 and ax.surface.integral == 0.0


def test_gain_file_loads_and_rejects_bad_files(tmp_path):
    gs = default_gains()
    assert set(gs.stsmc) == {"x", "y", "z", "phi", "theta", "psi"}
    assert all(g.kd > 0 for g in (*gs.stsmc.values(), *gs.smc.values()))
    bad = tmp_path / "g.toml"
    bad.write_text((tmp_path / ".." / "nothing").name)  # not a table layout
    with pytest.raises(GainError):
        load_gains(bad)
    with pytest.raises(GainError, match="not found"):
        load_gains(tmp_path / "missing.toml")
    text = (default_gains.__globals__["GAINS_PATH"]).read_text()
    bad.write_text(
        text.replace(
            "[stsmc.psi]\nkp = 12.0\nki = 36.0\nkd = 1.0", "[stsmc.psi]\nkp = 12.0\nki = 36.0\nkd = 0.0"
        )
    )
    with pytest.raises(GainError, match=r"stsmc\.psi.*kd"):
        load_gains(bad)
