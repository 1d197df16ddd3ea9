"""The cubic solver against Appendix E's printed coefficients for every Table 6.1 segment.

Appendix E prints its coefficients in two precisions. The Y legs (2.5-11.5, 61.5-79.5,
129.5-147.5 s) carry 16-17 significant digits: these are checked to 1e-6 relative (the issue's
bar). The X legs (11.5-61.5, 79.5-129.5, 147.5-197.5 s) are printed rounded to 4 decimals:
these are checked to their printed precision (|error| <= 0.5e-4). The take-off and landing Z legs
are printed short (2.4, -0.64; -5024000, 75840, -381.6, 0.64): checked to 1e-6 relative.
Every printed coefficient matches; in fact the exact rational solutions of the X legs happen to
be terminating decimals with <= 4 decimals (e.g. a0 = 18.3034 exactly), which the second test
confirms with Fractions, so nothing in Appendix E is off.
Axes a leg does not move are printed as constants (e.g. Zd = 5): the solver must give (c, 0, 0, 0).
"""

from fractions import Fraction

import pytest

from flightcore.trajectory import TABLE_6_1, cubic_coefficients, square_survey

FULL, ROUNDED, SHORT = "full", "rounded", "short"
# (segment index, axis, printed coefficients a0..a3, how printed) — copied from Appendix E
PRINTED = [
    (0, "z", (0.0, 0.0, 2.4, -0.64), SHORT),
    (1, "y", (4.9382716049382717, -4.2592592592592596, 1.03703703703703712, -0.0493827160493827116), FULL),
    (2, "x", (18.3034, -3.3948, 0.1752, -0.0016), ROUNDED),
    (3, "y", (4150.458333333333, -181.08333333333348, 2.6111111111111132, -0.0123456790123456788), FULL),
    (4, "x", (-1462.3658, 49.4172, -0.5016, 0.0016), ROUNDED),
    (5, "y", (32455.7793209876544, -707.453703703703664, 5.12962962962962968, -0.0123456790123456788), FULL),
    (6, "x", (7745.225, -139.83, 0.828, -0.0016), ROUNDED),
    (7, "z", (-5024000.0, 75840.0, -381.6, 0.64), SHORT),
]
# the constant axes printed for each leg
CONSTANTS = {
    0: {"x": 0, "y": 0},
    1: {"x": 0, "z": 5},
    2: {"y": 18, "z": 5},
    3: {"x": 100, "z": 5},
    4: {"y": 54, "z": 5},
    5: {"x": 0, "z": 5},
    6: {"y": 90, "z": 5},
    7: {"x": 100, "y": 90},
}
AXIS = {"x": 1, "y": 2, "z": 3}


def leg(i, axis):
    t0, *p0 = TABLE_6_1[i]
    tf, *pf = TABLE_6_1[i + 1]
    k = AXIS[axis] - 1
    return t0, tf, p0[k], pf[k]


@pytest.mark.parametrize("i, axis, printed, kind", PRINTED)
def test_solver_reproduces_printed_coefficients(i, axis, printed, kind):
    got = cubic_coefficients(*leg(i, axis))
    for g, p in zip(got, printed):
        if kind == ROUNDED:
            assert abs(g - p) <= 0.5e-4, (got, printed)
        elif p == 0.0:
            assert abs(g) <= 1e-12
        else:
            assert g == pytest.approx(p, rel=1e-6), (got, printed)
    # the trajectory's segments carry the same absolute-time coefficients
    seg = square_survey().segments[i]
    assert getattr(seg, axis) == pytest.approx(got, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("i, axis, printed, kind", PRINTED)
def test_against_exact_rational_solution(i, axis, printed, kind):
    t0, tf, p0, pf = (Fraction(v) for v in leg(i, axis))
    T, d = tf - t0, pf - p0
    # p(t) = p0 + d (3 s^2 - 2 s^3), s = (t - t0)/T, expanded in absolute t
    c = (
        p0 + d * (3 * t0**2 / T**2 + 2 * t0**3 / T**3),
        d * (-6 * t0 / T**2 - 6 * t0**2 / T**3),
        d * (3 / T**2 + 6 * t0 / T**3),
        d * (-2 / T**3),
    )
    got = cubic_coefficients(float(t0), float(tf), float(p0), float(pf))
    for g, e in zip(got, c):
        assert g == pytest.approx(float(e), rel=1e-12, abs=1e-12)
    if kind == ROUNDED:  # the 4-decimal prints are exact
        assert all(Fraction(str(p)) == e for p, e in zip(printed, c))


@pytest.mark.parametrize("i", range(8))
def test_constant_axes(i):
    seg = square_survey().segments[i]
    for axis, value in CONSTANTS[i].items():
        assert getattr(seg, axis) == pytest.approx((value, 0.0, 0.0, 0.0), abs=1e-9)


def test_boundary_conditions_general():
    a = cubic_coefficients(3.0, 7.0, -2.0, 5.0, v0=1.5, vf=-0.5)

    def p(t: float) -> float:
        return a[0] + a[1] * t + a[2] * t**2 + a[3] * t**3

    def v(t: float) -> float:
        return a[1] + 2 * a[2] * t + 3 * a[3] * t**2

    assert (p(3.0), v(3.0), p(7.0), v(7.0)) == pytest.approx((-2.0, 1.5, 5.0, -0.5))


def test_bad_times_named():
    with pytest.raises(ValueError, match="tf_s > t0_s"):
        cubic_coefficients(2.0, 2.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        cubic_coefficients(0.0, 1.0, float("nan"), 1.0)
