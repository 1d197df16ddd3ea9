"""flightcore.rotations: the one home of rotations, quaternions and angle wrapping, checked at the
wrap boundary (+-pi) and against scipy's independent Rotation implementation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from flightcore.rotations import (
    euler_from_quaternion,
    euler_from_unit_quaternion,
    quaternion_from_euler,
    rotation_matrix,
    wrap_angle,
    wrap_angle_array,
    yaw_from_unit_quaternion,
)

PI = math.pi
angles = st.floats(-50.0, 50.0, allow_nan=False)
roll_yaw = st.floats(-PI, PI)
pitch = st.floats(-1.5, 1.5)  # away from the +-90 deg gimbal lock, where roll and yaw mix


def test_wrap_at_the_boundary():
    assert wrap_angle(PI) == PI
    assert wrap_angle(-PI) == PI  # (-pi, pi]: the half turn is +pi
    assert wrap_angle(3 * PI) == PI
    assert wrap_angle(-3 * PI) == PI
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(3 * PI / 2) == pytest.approx(-PI / 2)
    assert wrap_angle(-3 * PI / 2) == pytest.approx(PI / 2)
    assert wrap_angle(PI + 1e-9) == pytest.approx(-PI + 1e-9, abs=1e-12)  # just past: the other end
    assert list(wrap_angle_array([PI, -PI, 3 * PI / 2, 0.0])) == pytest.approx([PI, PI, -PI / 2, 0.0])


@given(angles)
def test_wrap_range_and_period(a):
    w = wrap_angle(a)
    assert -PI < w <= PI
    # the same angle: differs from the input by whole turns (math.remainder: an independent wrap)
    assert abs(math.remainder(w - a, 2 * PI)) < 1e-12
    assert wrap_angle(w) == w  # idempotent
    assert wrap_angle_array(np.array([a]))[0] == w


@given(angles)
def test_wrap_matches_the_other_convention_off_the_boundary(a):
    other = (a + PI) % (2 * PI) - PI  # [-pi, pi), the convention the controllers used before
    w = wrap_angle(a)
    assert w == other or (other == -PI and w == PI)


@given(roll_yaw, pitch, roll_yaw)
@settings(max_examples=300)
def test_quaternion_matches_scipy(phi, theta, psi):
    q = quaternion_from_euler(phi, theta, psi)
    x, y, z, w = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()  # scalar last
    ref = np.array([w, x, y, z])
    assert np.allclose(q, ref, atol=1e-12) or np.allclose(q, -ref, atol=1e-12)
    assert np.allclose(
        rotation_matrix(phi, theta, psi),
        Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix(),
        atol=1e-12,
    )


@given(roll_yaw, pitch, roll_yaw)
@settings(max_examples=300)
def test_euler_quaternion_round_trip(phi, theta, psi):
    q = quaternion_from_euler(phi, theta, psi)
    back = euler_from_unit_quaternion(*q)
    assert back[1] == pytest.approx(theta, abs=1e-9)
    for a, b in ((back[0], phi), (back[2], psi)):
        assert -PI <= a <= PI
        assert abs(wrap_angle(a - b)) < 1e-9  # the same angle, +-pi may come back as -+pi
    assert yaw_from_unit_quaternion(*q) == back[2]
    # scipy's inverse agrees
    ref = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_euler("ZYX")
    assert abs(wrap_angle(back[2] - ref[0])) < 1e-9 and back[1] == pytest.approx(ref[1], abs=1e-9)
    # and back again: the same rotation (q or -q)
    q2 = quaternion_from_euler(*back)
    assert np.allclose(q2, q, atol=1e-9) or np.allclose(q2, np.negative(q), atol=1e-9)


@given(st.tuples(*[st.floats(-10.0, 10.0)] * 4), st.floats(0.01, 100.0))
def test_any_nonzero_quaternion_is_normalised(q, scale):
    n = math.sqrt(sum(c * c for c in q))
    if n < 1e-3:
        return
    unit = tuple(c / n for c in q)
    # Compared as rotations: at gimbal lock (pitch +-90 deg) roll and yaw are not unique, and a
    # last-bit difference in the normalisation picks another (roll, yaw) pair for the same rotation.
    got = rotation_matrix(*euler_from_quaternion(tuple(c * scale for c in q)))
    want = rotation_matrix(*euler_from_unit_quaternion(*unit))
    assert np.allclose(got, want, atol=1e-6)


def test_half_turns_and_hand_values():
    h = math.sqrt(0.5)
    assert euler_from_unit_quaternion(1.0, 0.0, 0.0, 0.0) == (0.0, 0.0, 0.0)
    assert euler_from_unit_quaternion(h, 0.0, 0.0, h) == pytest.approx((0.0, 0.0, PI / 2))
    assert euler_from_unit_quaternion(h, h, 0.0, 0.0) == pytest.approx((PI / 2, 0.0, 0.0))
    assert euler_from_unit_quaternion(0.0, 0.0, 0.0, 1.0)[2] == PI  # yaw half turn: +pi
    assert euler_from_unit_quaternion(0.0, 1.0, 0.0, 0.0)[0] == PI  # roll half turn: +pi
    assert euler_from_unit_quaternion(h, 0.0, h, 0.0)[1] == pytest.approx(PI / 2)
    # rounding past sin(theta) = 1 is clamped, not a math domain error
    assert euler_from_unit_quaternion(h + 1e-12, 0.0, h + 1e-12, 0.0)[1] == PI / 2


@pytest.mark.parametrize(
    "bad", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (math.inf, 0, 0, 0), (1.0, 0.0, 0.0)]
)
def test_bad_quaternion_is_a_clear_error(bad):
    with pytest.raises(ValueError, match="quaternion"):
        euler_from_quaternion(bad)
