"""EKF accuracy with PX4-SITL sensor noise (targets: < 0.5 m horizontal, < 0.3 m vertical,
< 2 deg attitude RMS), exactness without noise, delayed-GPS handling, robustness."""

import math

import numpy as np
import pytest

from flightcore.estimation.ekf import EkfConfig, NavigationEkf, _propagate
from flightcore.estimation.samples import BaroSample, GpsSample, ImuSample, MagSample
from tools.reports.estimator_report import FRAME, circle, fly, hover


@pytest.mark.parametrize("name,truth", [("hover", hover), ("circle 2 m/s", circle(2.0))])
def test_accuracy_px4_sitl_noise(name, truth):
    r = fly(truth, 40.0)
    assert r["h_m"] < 0.5 and abs(r["v_m"]) < 0.3, r
    assert r["tilt_deg"] < 2.0 and abs(r["yaw_deg"]) < 2.0, r
    assert r["ekf"].healthy(40.0)
    assert r["ekf"].rejected["gps"] == 0


def test_biased_imu_gyro_bias_learned_and_turning_flight_within_target():
    """Legacy iris bias terms (turn-on accel bias 0.196 m/s^2 rms, gyro 0.0087 rad/s): the gyro
    bias is learned; in a turning flight the accel bias becomes observable and the attitude
    stays inside the 2 deg target (at constant heading it cannot be told from a tilt)."""
    r = fly(circle(2.0), 40.0, preset="px4-sitl-biased", seed=2)
    assert r["tilt_deg"] < 2.0 and r["h_m"] < 0.5 and abs(r["v_m"]) < 0.3, r
    # the z gyro bias (the one a heading source makes observable) is recovered
    assert r["ekf"].gyro_bias[2] == pytest.approx(r["sensors"].gyro_bias[2], abs=5e-4)
    assert abs(r["sensors"].gyro_bias[2]) > 1e-3  # ... and was there to recover


def test_noise_free_sensors_give_a_near_exact_estimate():
    r = fly(circle(2.0), 20.0, preset="none")
    assert r["h_m"] < 0.03 and abs(r["v_m"]) < 0.03 and r["tilt_deg"] < 0.1 and abs(r["yaw_deg"]) < 0.1, r


def test_gps_delay_compensation_helps_when_moving():
    fast = circle(5.0, 15.0)
    with_delay = fly(fast, 30.0, seed=4)
    without = fly(fast, 30.0, seed=4, config=EkfConfig(gps_delay_s=0.0))
    # 110 ms of lag at 5 m/s is 0.55 m of along-track error if the delay is ignored
    assert with_delay["h_m"] < 0.7 * without["h_m"], (with_delay["h_m"], without["h_m"])


def test_analytic_jacobian_matches_finite_differences():
    ekf = NavigationEkf(FRAME)
    x = np.zeros(16)
    x[3:15] = [1.0, -0.5, 0.2, 0.2, -0.3, 1.0, 0.1, -0.1, 0.05, 0.01, 0.02, -0.03]
    f, w, dt = (0.5, -0.3, 9.5), (0.3, -0.2, 0.4), 0.004
    F = ekf._jacobian(x, dt, f, w)
    num = np.zeros((16, 16))
    for j in range(16):
        xp, xm = x.copy(), x.copy()
        xp[j] += 1e-6
        xm[j] -= 1e-6
        num[:, j] = (_propagate(xp, dt, f, w) - _propagate(xm, dt, f, w)) / 2e-6
    assert np.abs(F - num).max() < 1e-8


def test_bad_samples_are_ignored_not_fatal():
    ekf = NavigationEkf(FRAME)
    ekf.predict(ImuSample(0.0, 0.004, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0)))
    ekf.fuse_mag(MagSample(0.0, (0.0, 0.36, 0.0)))
    assert ekf.aligned
    before = ekf.x.copy()
    ekf.predict(ImuSample(0.004, 0.004, (math.nan, 0.0, 9.81), (0.0, 0.0, 0.0)))
    ekf.predict(ImuSample(0.008, -1.0, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0)))
    ekf.fuse_mag(MagSample(0.01, (math.inf, 0.0, 0.0)))
    ekf.fuse_baro(BaroSample(0.01, math.nan, math.nan))
    ekf.fuse_gps(GpsSample(0.01, math.nan, 37.0, 2450.0, (0.0, 0.0, 0.0)))
    ekf.fuse_gps(GpsSample(0.01, 10.42, 37.88, 2450.0, (math.nan, 0.0, 0.0)))
    assert np.array_equal(before, ekf.x)
    assert not ekf.healthy(0.01)  # no GPS fused yet


def test_heading_alignment_from_mag():
    # vehicle facing north (psi = 90 deg ENU): the field (north, ~declination) lies along +x body
    ekf = NavigationEkf(FRAME)
    ekf.predict(ImuSample(0.0, 0.004, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0)))
    d = math.radians(2.0)
    ekf.fuse_mag(MagSample(0.0, (0.36 * math.cos(d), -0.36 * math.sin(d), 0.0)))
    assert ekf.state(0.0).euler_rad[2] == pytest.approx(math.pi / 2, abs=1e-9)


def test_gps_outlier_is_gated():
    r = fly(hover, 10.0, skip_s=9.0)
    ekf = r["ekf"]
    x0 = ekf.x.copy()
    lat, lon, alt = FRAME.to_geodetic((50.0, 0.0, 5.0))
    ekf.fuse_gps(GpsSample(10.0, lat, lon, alt, (0.0, 0.0, 0.0)))
    assert ekf.rejected["gps"] == 1 and np.array_equal(x0, ekf.x)
