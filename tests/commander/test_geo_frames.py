"""WGS-84 <-> local ENU (checked against pyproj, an independent implementation) and the
ENU/FLU <-> NED/FRD conversions (checked against the rotation-matrix identity)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Transformer

from flightcore import rotations
from flightcore.commander import frames
from flightcore.commander.geo import GeoError, LocalFrame, ecef_to_geodetic, geodetic_to_ecef
from flightcore.rotations import rotation_matrix

_TO_ECEF = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)


@pytest.mark.parametrize(
    "lat,lon,alt",
    [(10.4232523, 37.8881862, 2450.0), (-33.9, 151.2, 10.0), (89.9, -120.0, 500.0), (0.0, 0.0, 0.0)],
)
def test_ecef_matches_pyproj(lat, lon, alt):
    ours = geodetic_to_ecef(lat, lon, alt)
    ref = _TO_ECEF.transform(lon, lat, alt)
    assert max(abs(a - b) for a, b in zip(ours, ref)) < 1e-6


def test_local_frame_known_offsets():
    f = LocalFrame(10.4232523, 37.8881862, 2450.0)
    # one arc-second of latitude is ~30.7 m at this latitude (meridian radius), east offset ~0
    x, y, z = f.to_local(10.4232523 + 1 / 3600, 37.8881862, 2450.0)
    assert abs(x) < 1e-6 and 30.6 < y < 30.8 and abs(z) < 1e-3
    x, y, z = f.to_local(10.4232523, 37.8881862, 2460.0)
    assert abs(x) < 1e-9 and abs(y) < 1e-9 and z == pytest.approx(10.0, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    lat=st.floats(-85, 85),
    lon=st.floats(-179.9, 179.9),
    alt=st.floats(-400, 8000),
    dx=st.floats(-20000, 20000),
    dy=st.floats(-20000, 20000),
    dz=st.floats(-300, 3000),
)
def test_round_trip(lat, lon, alt, dx, dy, dz):
    f = LocalFrame(lat, lon, alt)
    g = f.to_geodetic((dx, dy, dz))
    back = f.to_local(*g)
    assert max(abs(a - b) for a, b in zip(back, (dx, dy, dz))) < 1e-4  # 0.1 mm over 20 km


@settings(max_examples=100, deadline=None)
@given(lat=st.floats(-89.5, 89.5), lon=st.floats(-180, 180), alt=st.floats(-400, 20000))
def test_ecef_inverse(lat, lon, alt):
    la, lo, al = ecef_to_geodetic(*geodetic_to_ecef(lat, lon, alt))
    assert la == pytest.approx(lat, abs=1e-9) and al == pytest.approx(alt, abs=1e-5)
    assert math.remainder(lo - lon, 360.0) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("bad", [math.nan, math.inf, 91.0])
def test_bad_input_is_named(bad):
    with pytest.raises(GeoError, match="latitude"):
        LocalFrame(bad, 0.0, 0.0)
    f = LocalFrame(0.0, 0.0, 0.0)
    with pytest.raises(GeoError):
        f.to_local(bad, 0.0, 0.0)
    with pytest.raises(GeoError):
        f.to_geodetic((math.nan, 0.0, 0.0))


# ENU->NED permutation T and FLU->FRD flip B: R_ned_frd = T R_enu_flu B
_T = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)
_B = np.diag([1.0, -1.0, -1.0])


def _r_ned_from_rpy(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


@settings(max_examples=200, deadline=None)
@given(phi=st.floats(-1.4, 1.4), theta=st.floats(-1.4, 1.4), psi=st.floats(-3.1, 3.1))
def test_euler_enu_to_ned_is_the_same_rotation(phi, theta, psi):
    r_enu = np.array(rotation_matrix(phi, theta, psi))
    expected = _T @ r_enu @ _B
    rpy = frames.euler_enu_to_ned((phi, theta, psi))
    assert np.allclose(_r_ned_from_rpy(*rpy), expected, atol=1e-9)
    assert np.allclose(frames.euler_ned_to_enu(rpy)[:2], (phi, theta), atol=1e-9)
    q = rotations.quaternion_from_euler(*rpy)
    assert (
        np.allclose(rotations.euler_from_quaternion(q), rpy, atol=1e-7) or abs(abs(rpy[2]) - math.pi) < 1e-6
    )


def test_yaw_convention():
    # psi = 0 faces East -> NED yaw 90 deg; psi = 90 deg faces North -> NED yaw 0
    assert frames.euler_enu_to_ned((0, 0, 0))[2] == pytest.approx(math.pi / 2)
    assert frames.euler_enu_to_ned((0, 0, math.pi / 2))[2] == pytest.approx(0.0)
    assert frames.enu_to_ned((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    with pytest.raises(ValueError):
        rotations.euler_from_quaternion((0.0, 0.0, 0.0, 0.0))
