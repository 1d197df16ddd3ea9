"""The EKF under hostile samples (NaN, inf, huge, GPS jumps, zero-norm field): nothing raises, the
sample is rejected and counted, the estimate stays finite; and the on-ground constraint."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flightcore.estimation.ekf import NavigationEkf
from flightcore.estimation.samples import BaroSample, GpsSample, ImuSample, MagSample
from tools.reports.estimator_report import FRAME, fly, hover

_BASE = fly(hover, 4.0, skip_s=3.0)["ekf"]  # a converged filter at hover (5 m), t = 4 s
BAD = st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 1e9])
ANY = st.one_of(BAD, st.floats(-1e6, 1e6))


def _copy(ekf: NavigationEkf) -> NavigationEkf:
    import copy

    return copy.deepcopy(ekf)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["imu", "gps", "baro", "mag"]), a=BAD, b=ANY, c=ANY)
def test_hostile_samples_are_rejected_counted_and_never_raise(kind, a, b, c):
    ekf = _copy(_BASE)
    t = 4.004
    before = dict(ekf.rejected)
    if kind == "imu":
        ekf.predict(ImuSample(t, 0.004, (a, b, c), (0.0, 0.0, 0.0)))
        ekf.predict(ImuSample(t, 0.004, (0.0, 0.0, 9.81), (b, a, c)))
        n = 2
    elif kind == "gps":
        lat, lon, alt = FRAME.to_geodetic(_BASE.state(t).position_m)
        ekf.fuse_gps(GpsSample(t, a, lon, alt, (0.0, 0.0, 0.0)))
        ekf.fuse_gps(GpsSample(t, lat, lon, alt, (a, b, c)))
        ekf.fuse_gps(GpsSample(t, lat + 0.01, lon, alt, (0.0, 0.0, 0.0)))  # a 1.1 km jump
        n = 3
    elif kind == "baro":
        ekf.fuse_baro(BaroSample(t, 1e5, a))
        ekf.fuse_baro(BaroSample(t, 1e5, FRAME.home_alt_m + 1e4))  # 10 km jump
        n = 2
    else:
        ekf.fuse_mag(MagSample(t + 0.1, (a, b, c)))  # (apart by more than EKF2_MAG_RATE's period)
        ekf.fuse_mag(MagSample(t + 0.2, (0.0, 0.0, 0.0)))  # zero-norm field
        n = 2
    assert sum(ekf.rejected.values()) - sum(before.values()) == n
    assert np.isfinite(ekf.x).all() and np.isfinite(ekf.P).all()
    assert math.dist(ekf.state(t).position_m, _BASE.state(t).position_m) < 0.5


def test_persistent_rejection_resets_to_the_sensor():
    """A filter that has diverged from the baro (every innovation gated out for 5 s) resets its
    height to it instead of rejecting it forever (the integrators saw +40 m on the ground)."""
    ekf = _copy(_BASE)
    z_true = float(ekf.x[2] + ekf.x[15])
    ekf.x[2] += 40.0
    ekf.P[2, 2] = 1e-4  # over-confident, so the baro is gated out
    t = 4.0
    while t < 10.0:
        ekf.fuse_baro(BaroSample(t, 1e5, FRAME.home_alt_m + z_true))
        t += 0.05
    assert ekf.resets["baro"] == 1
    assert abs(ekf.x[2] + ekf.x[15] - z_true) < 0.05


def test_on_ground_constraint_stops_the_estimate_sinking():
    ekf = _copy(_BASE)
    ekf.x[2], ekf.x[5] = -0.6, -0.3  # the report: EKF height -0.6 m on the ground
    for k in range(50):
        ekf.fuse_on_ground(4.0 + 0.02 * k)
    s = ekf.state(5.0)
    assert s.position_m[2] > -0.1 and abs(s.velocity_m_s[2]) < 0.05
    assert ekf.fused["ground"] == 50
    ekf.fuse_on_ground(4.98 + 1e-3)  # rate-limited (on_ground_rate_hz)
    assert ekf.fused["ground"] == 50


def test_implausible_field_strength_is_no_heading():
    """A field far outside the Earth's 0.22-0.67 G (interference, a garbled sample) is rejected
    whatever its direction (hypothesis once found (1e9, 1e30, 1e30) G passing the heading gate)."""
    for field in ((1e9, 1e30, 1e30), (30.0, 0.0, 0.0), (0.01, 0.0, 0.0)):
        ekf = _copy(_BASE)
        before = ekf.rejected["mag"]
        ekf.fuse_mag(MagSample(4.1, field))
        assert ekf.rejected["mag"] == before + 1, field
    ekf = _copy(_BASE)
    ekf.fuse_mag(MagSample(4.1, (0.3, 0.0, -0.2)))  # plausible: judged by the heading gate
    assert ekf.rejected["mag"] + ekf.fused["mag"] > _BASE.rejected["mag"] + _BASE.fused["mag"]
