"""WGS-84 geodetic coordinates <-> local ENU about home (exact, no flat-earth approximation).

The local frame is the flight core's world frame: x East, y North, z Up, metres, origin at home.
The conversion goes through Earth-centred Earth-fixed (ECEF) coordinates, so it is exact at any
distance (a survey field of a few hundred metres and a 10 km test both round-trip to < 1 mm).
Altitudes are treated as heights above the WGS-84 ellipsoid; we call them AMSL as MAVLink does
(the geoid separation is a constant offset over a field and cancels in the local frame).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from flightcore.types import Vec3

WGS84_A_M = 6378137.0  # semi-major axis
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared


class GeoError(ValueError):
    """A latitude, longitude or altitude is not a finite number in its valid range."""


def _check(lat_deg: float, lon_deg: float, alt_m: float) -> None:
    for name, value in (("latitude", lat_deg), ("longitude", lon_deg), ("altitude", alt_m)):
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise GeoError(f"{name} must be a finite number, got {value!r}")
    if not -90.0 <= lat_deg <= 90.0:
        raise GeoError(f"latitude must be in [-90, 90] deg, got {lat_deg!r}")
    if not -180.0 <= lon_deg <= 360.0:
        raise GeoError(f"longitude must be in [-180, 360] deg, got {lon_deg!r}")


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)  # prime-vertical radius of curvature
    return (
        (n + alt_m) * c * math.cos(lon),
        (n + alt_m) * c * math.sin(lon),
        (n * (1.0 - WGS84_E2) + alt_m) * s,
    )


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
    """Inverse of `geodetic_to_ecef` by fixed-point iteration on latitude (converges to 1e-12 rad
    in < 6 steps for any point above the Earth's centre region)."""
    lon = math.atan2(y_m, x_m)
    p = math.hypot(x_m, y_m)
    lat = math.atan2(z_m, p * (1.0 - WGS84_E2))
    alt = 0.0
    for _ in range(10):
        s = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
        alt = p / math.cos(lat) - n if abs(lat) < math.radians(89.0) else z_m / s - n * (1.0 - WGS84_E2)
        new_lat = math.atan2(z_m, p * (1.0 - WGS84_E2 * n / (n + alt)))
        if abs(new_lat - lat) < 1e-13:
            lat = new_lat
            break
        lat = new_lat
    s = math.sin(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    alt = p / math.cos(lat) - n if abs(lat) < math.radians(89.0) else z_m / s - n * (1.0 - WGS84_E2)
    return math.degrees(lat), math.degrees(lon), alt


@functools.lru_cache(maxsize=16)
def _basis_at(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """East, north, up unit vectors and the origin in ECEF of the frame at that home. Cached:
    a vehicle converts against the same home hundreds of times a second (telemetry, GPS)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    east = (-so, co, 0.0)
    north = (-sl * co, -sl * so, cl)
    up = (cl * co, cl * so, sl)
    origin = geodetic_to_ecef(lat_deg, lon_deg, alt_m)
    return east, north, up, origin


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """A local ENU tangent frame anchored at `home` (degrees, metres)."""

    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float

    def __post_init__(self) -> None:
        _check(self.home_lat_deg, self.home_lon_deg, self.home_alt_m)

    def _basis(self) -> tuple[Vec3, Vec3, Vec3, Vec3]:
        return _basis_at(self.home_lat_deg, self.home_lon_deg, self.home_alt_m)

    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
        """Geodetic -> (x East, y North, z Up) metres from home. Raises GeoError on bad input."""
        _check(lat_deg, lon_deg, alt_m)
        east, north, up, o = self._basis()
        p = geodetic_to_ecef(lat_deg, lon_deg, alt_m)
        d = (p[0] - o[0], p[1] - o[1], p[2] - o[2])
        return (_dot(east, d), _dot(north, d), _dot(up, d))

    def to_geodetic(self, position_m: Vec3) -> tuple[float, float, float]:
        """(x East, y North, z Up) metres from home -> (lat deg, lon deg, alt m)."""
        x, y, z = position_m
        if not all(math.isfinite(v) for v in (x, y, z)):
            raise GeoError(f"local position must be finite, got {position_m!r}")
        east, north, up, o = self._basis()
        p = tuple(o[i] + x * east[i] + y * north[i] + z * up[i] for i in range(3))
        lat, lon, alt = ecef_to_geodetic(*p)
        if self.home_lon_deg > 180.0 and lon < 0.0:
            lon += 360.0
        return lat, lon, alt


def _dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
