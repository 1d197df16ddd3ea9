"""Mixer: eqs 3.27-3.29 forward, 3.52-3.55 inverse, desaturation priority, never NaN."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcore.mixer import Mixer
from flightcore.params import VehicleParams

P = VehicleParams()
MIX = Mixer(P)
W_MIN, W_MAX = P.omega_min_rad_s, P.omega_max_rad_s


def test_section_3_2_rotor_speeds():
    # Section 3.2: hover 225.7, U1 = 8 N 252.8, U1 = 5 N 199.8 rad/s (each rotor)
    for u1, expected in ((P.weight_n, 225.7), (8.0, 252.8), (5.0, 199.8)):
        w = MIX.inverse(u1, 0.0, 0.0, 0.0)
        assert all(abs(x - expected) <= 0.1 for x in w), (u1, w)
        # independent: 4 k_T w^2 = U1
        assert w[0] == pytest.approx(math.sqrt(u1 / (4 * 3.13e-5)), rel=1e-12)


def test_forward_matches_equations_by_hand():
    w = (200.0, 210.0, 220.0, 230.0)
    s = [x * x for x in w]
    c = 0.23 * 3.13e-5 / math.sqrt(2)
    u = MIX.forward(w)
    assert u[0] == pytest.approx(3.13e-5 * sum(s), rel=1e-14)  # eq. 3.5
    assert u[1] == pytest.approx(c * (s[0] + s[1] - s[2] - s[3]), rel=1e-14)  # eq. 3.27
    assert u[2] == pytest.approx(c * (s[0] - s[1] - s[2] + s[3]), rel=1e-14)  # eq. 3.28
    assert u[3] == pytest.approx(-7.5e-7 * (s[0] + s[2] - s[1] - s[3]), rel=1e-14)  # eq. 3.29


def test_direction_of_each_input():
    h = P.weight_n
    w = MIX.inverse(h, 1e-4, 0.0, 0.0)  # roll: rotors 1, 2 up (eq. 3.52-3.53)
    assert w[0] == w[1] > w[2] == w[3]
    w = MIX.inverse(h, 0.0, 1e-4, 0.0)  # pitch: rotors 1, 4 up
    assert w[0] == w[3] > w[1] == w[2]
    w = MIX.inverse(h, 0.0, 0.0, 1e-4)  # yaw: rotors 2, 4 up (docs/thesis.md slip 2)
    assert w[1] == w[3] > w[0] == w[2]


def test_inverse_unclipped_is_eqs_3_52_to_3_55_squared():
    u = (7.0, 0.02, -0.01, 0.003)
    kt, kd, arm_m = 3.13e-5, 7.5e-7, 0.23
    a = u[0] / (4 * kt)
    b, c = math.sqrt(2) * u[1] / (4 * kt * arm_m), math.sqrt(2) * u[2] / (4 * kt * arm_m)
    d = u[3] / (4 * kd)
    expected = (a + b + c - d, a + b - c + d, a - b - c - d, a - b + c + d)
    assert MIX.inverse_unclipped(u) == pytest.approx(expected, rel=1e-13)


def test_identity_examples_inside_limits():
    for u in ((6.3765, 0.0, 0.0, 0.0), (8.0, 0.05, -0.03, 0.004), (4.0, -0.1, 0.1, -0.01)):
        back = MIX.forward(MIX.inverse(*u))
        assert not MIX.last_saturated
        for a, b in zip(back, u):
            assert abs(a - b) <= 1e-9


speeds = st.floats(min_value=W_MIN, max_value=W_MAX)


@settings(max_examples=300, deadline=None)
@given(st.tuples(speeds, speeds, speeds, speeds))
def test_forward_inverse_identity_property(w):
    """Any U that rotor speeds inside the limits can make round-trips exactly (1e-9)."""
    u = MIX.forward(w)
    w2 = MIX.inverse(*u)
    back = MIX.forward(w2)
    for a, b in zip(back, u):
        assert abs(a - b) <= 1e-9
    for a, b in zip(w2, w):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-6)


any_float = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=500, deadline=None)
@given(any_float, any_float, any_float, any_float)
def test_never_nan_never_out_of_limits(u1, u2, u3, u4):
    w = MIX.inverse(u1, u2, u3, u4)
    assert len(w) == 4
    for x in w:
        assert math.isfinite(x) and W_MIN <= x <= W_MAX
    assert all(math.isfinite(x) for x in MIX.last_achieved_u)
    assert MIX.last_invalid == (not all(math.isfinite(v) for v in (u1, u2, u3, u4)))


def test_nan_component_treated_as_zero_and_flagged():
    w = MIX.inverse(P.weight_n, float("nan"), 0.0, 0.0)
    assert MIX.last_invalid
    assert w == MIX.inverse(P.weight_n, 0.0, 0.0, 0.0)
    assert not MIX.last_invalid


def test_inf_saturates_in_its_direction():
    w = MIX.inverse(float("inf"), 0.0, 0.0, 0.0)
    assert MIX.last_invalid and MIX.last_saturated
    assert w == (W_MAX,) * 4


def test_roll_pitch_kept_before_thrust():
    # Near full thrust, a roll demand is kept in full and the thrust is lowered to fit it.
    u2 = 0.2
    w = MIX.inverse(18.0, u2, 0.0, 0.0)
    u = MIX.last_achieved_u
    assert MIX.last_saturated
    assert u[1] == pytest.approx(u2, rel=1e-9)
    assert u[0] < 18.0
    assert max(w) == pytest.approx(W_MAX)


def test_roll_pitch_scaled_together_keeping_direction():
    w = MIX.inverse(P.weight_n, 50.0, -25.0, 0.0)  # far beyond authority
    u = MIX.last_achieved_u
    assert MIX.last_saturated
    assert u[2] / u[1] == pytest.approx(-0.5, rel=1e-9)
    assert max(w) == pytest.approx(W_MAX) and min(w) == pytest.approx(W_MIN)
    # achieved spread is the whole range: 2(|r|+|p|) = w_max^2 - w_min^2
    r = math.sqrt(2) * u[1] / (4 * P.k_thrust_n_s2 * P.arm_length_m)
    p = math.sqrt(2) * u[2] / (4 * P.k_thrust_n_s2 * P.arm_length_m)
    assert 2 * (abs(r) + abs(p)) == pytest.approx(W_MAX**2 - W_MIN**2, rel=1e-9)


def test_thrust_kept_before_yaw():
    u = (P.weight_n, 0.01, 0.02, 5.0)  # yaw demand far beyond authority
    MIX.inverse(*u)
    got = MIX.last_achieved_u
    assert MIX.last_saturated
    assert got[0] == pytest.approx(u[0], rel=1e-9)
    assert got[1] == pytest.approx(u[1], rel=1e-9)
    assert got[2] == pytest.approx(u[2], rel=1e-9)
    assert 0.0 < got[3] < 5.0


def test_low_throttle_thrust_increase_option():
    u = (0.5, 0.05, 0.0, 0.0)  # below idle thrust, with a roll demand
    MIX.inverse(*u)
    assert MIX.last_achieved_u[1] == pytest.approx(0.05, rel=1e-9)  # roll kept, thrust raised
    assert MIX.last_achieved_u[0] > 0.5
    px4_default = Mixer(P, allow_thrust_increase=False)  # PX4 MC_AIRMODE=0
    w = px4_default.inverse(*u)
    assert min(w) == W_MIN
    assert px4_default.last_achieved_u[1] < 0.05  # roll torque lost instead


def test_repeated_calls_give_identical_answers():
    # no state leaks between calls (the mixer's speed is make bench's, not a unit test's)
    first = MIX.inverse(7.0, 0.01, 0.02, 0.001)
    for _ in range(1000):
        assert MIX.inverse(7.0, 0.01, 0.02, 0.001) == first


demand = st.tuples(st.floats(-5.0, 30.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-0.2, 0.2))


@settings(max_examples=400, deadline=None)
@given(demand)
def test_priorities_property(u):
    """Roll/pitch are kept whenever they fit at all; thrust whenever it fits with them (y = 0);
    yaw never changes sign."""
    MIX.inverse(*u)
    got = MIX.last_achieved_u
    s_min, s_max = W_MIN**2, W_MAX**2
    kt, arm_m = P.k_thrust_n_s2, P.arm_length_m
    r = math.sqrt(2) * u[1] / (4 * kt * arm_m)
    p = math.sqrt(2) * u[2] / (4 * kt * arm_m)
    half = abs(r) + abs(p)
    tol = 1e-9
    if 2 * half <= (s_max - s_min) * (1 - 1e-12):
        assert got[1] == pytest.approx(u[1], abs=tol) and got[2] == pytest.approx(u[2], abs=tol)
        t = u[0] / (4 * kt)
        if s_min + half <= t <= s_max - half:
            assert got[0] == pytest.approx(u[0], rel=1e-9, abs=tol)
    assert got[3] * u[3] >= -1e-15
    assert abs(got[3]) <= abs(u[3]) + tol


def test_yaw_reserve_lowers_thrust_to_keep_some_yaw():
    """yaw_reserve_frac f: with the collective at its limit, the yaw kept is at least
    min(|y|, f * span/2) (thrust gives way), roll/pitch untouched; f = 0 is the strict order."""
    u = (0.95 * 4 * P.k_thrust_n_s2 * W_MAX**2, 0.0, 0.0, 0.05)  # thrust near the top
    strict = Mixer(P)
    strict.inverse(*u)
    reserved = Mixer(P, yaw_reserve_frac=0.2)
    reserved.inverse(*u)
    a0, a1 = strict.last_achieved_u, reserved.last_achieved_u
    y_full = 0.5 * (W_MAX**2 - W_MIN**2) * 4 * P.k_drag_nm_s2  # U4 of the span/2 yaw term
    assert abs(a1[3]) >= min(abs(u[3]), 0.2 * y_full) - 1e-9 > abs(a0[3])
    assert a1[0] < a0[0]  # thrust made the room
    assert a1[3] * u[3] > 0.0 and abs(a1[3]) <= abs(u[3]) + 1e-12
    with pytest.raises(ValueError, match="yaw_reserve_frac"):
        Mixer(P, yaw_reserve_frac=1.5)
