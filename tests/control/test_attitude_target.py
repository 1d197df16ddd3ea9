"""The desired-attitude map (eqs 3.56-3.63, Appendix D) in its yaw-frame form, for every yaw."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcore.control.attitude_target import thrust_and_attitude, tilt_of

BIG = 1e6  # limits far away: the pure geometry


def thrust_direction(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """R e3 for R = Rz(psi) Ry(theta) Rx(phi) (eq. 3.57), written out independently."""
    return (
        math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
        math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
        math.cos(phi) * math.cos(theta),
    )


@pytest.mark.parametrize("psi_deg", [0.0, 30.0, 90.0, -90.0, 180.0, -180.0, 135.0, 270.0])
@pytest.mark.parametrize("force", [(1.0, 0.0, 6.0), (0.0, 1.0, 6.0), (-2.0, 1.5, 5.0), (0.3, -0.7, 9.0)])
def test_attitude_reproduces_the_thrust_vector_at_every_yaw(psi_deg, force):
    psi = math.radians(psi_deg)
    u1, phi, theta, *_ = thrust_and_attitude(*force, psi, 1e-3, BIG, 1e3)
    assert u1 == pytest.approx(math.sqrt(sum(f * f for f in force)), rel=1e-12)  # eq. 3.58
    d = thrust_direction(phi, theta, psi)
    for got, want in zip(d, force):
        assert got * u1 == pytest.approx(want, abs=1e-9)


@given(
    fx=st.floats(-5, 5), fy=st.floats(-5, 5), fz=st.floats(0.5, 12), psi=st.floats(-4 * math.pi, 4 * math.pi)
)
@settings(max_examples=300, deadline=None)
def test_attitude_property_any_yaw(fx, fy, fz, psi):
    u1, phi, theta, *_ = thrust_and_attitude(fx, fy, fz, psi, 1e-3, BIG, 1e3)
    d = thrust_direction(phi, theta, psi)
    assert d[0] * u1 == pytest.approx(fx, abs=1e-8)
    assert d[1] * u1 == pytest.approx(fy, abs=1e-8)
    assert d[2] * u1 == pytest.approx(fz, abs=1e-8)


def test_agrees_with_eqs_3_62_and_3_63_where_they_are_defined():
    m, psi = 0.65, 0.4
    xdd, ydd, zdd = 1.2, -0.8, 0.5  # desired accelerations
    g = 9.81
    fx, fy, fz = m * xdd, m * ydd, m * (zdd + g)
    u1, phi, theta, *_ = thrust_and_attitude(fx, fy, fz, psi, 1e-3, BIG, 1e3)
    phi_363 = math.asin(m / u1 * (xdd * math.sin(psi) - ydd * math.cos(psi)))  # eq. 3.63
    theta_362 = math.asin(
        (xdd * m / u1 - math.sin(phi_363) * math.sin(psi)) / (math.cos(phi_363) * math.cos(psi))
    )  # eq. 3.62
    assert phi == pytest.approx(phi_363, abs=1e-12)
    assert theta == pytest.approx(theta_362, abs=1e-12)


def test_at_90_degrees_yaw_pitch_moves_y():
    # heading north (psi = +90 deg): pitching forward must accelerate +y, not +x
    u1, phi, theta, *_ = thrust_and_attitude(0.0, 1.0, 6.0, math.pi / 2, 1e-3, BIG, 1e3)
    assert theta > 0.1 and abs(phi) < 1e-12


def test_tilt_and_thrust_limits_keep_vertical_priority():
    tan45 = 1.0
    u1, phi, theta, sx, sy, sz = thrust_and_attitude(50.0, 0.0, 6.0, 0.0, 1.0, 12.0, tan45)
    assert tilt_of(phi, theta) == pytest.approx(math.radians(45.0), abs=1e-9)
    assert (sx, sy, sz) == (1.0, 0.0, 0.0)
    # vertical demand above U1_max: z clamped first, horizontal gets what is left
    u1, phi, theta, sx, sy, sz = thrust_and_attitude(3.0, 3.0, 20.0, 0.0, 1.0, 12.0, tan45)
    assert u1 == pytest.approx(12.0) and sz == 1.0 and sx == 1.0 and sy == 1.0
    assert tilt_of(phi, theta) == pytest.approx(0.0, abs=1e-12)  # nothing left for tilt
    # asking to fall faster than g: thrust floor, level
    u1, phi, theta, sx, sy, sz = thrust_and_attitude(0.0, 0.0, -3.0, 0.0, 1.0, 12.0, tan45)
    assert u1 == pytest.approx(1.0) and sz == -1.0
