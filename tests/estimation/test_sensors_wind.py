"""Sensor models (frames, noise levels, GPS delay, determinism) and the wind model."""

import math

import numpy as np
import pytest

from flightcore.commander.geo import LocalFrame
from flightcore.types import VehicleState
from sitl.sensors import (
    SensorConfig,
    SensorSuite,
    altitude_at_pressure,
    earth_field_enu,
    pressure_at_altitude,
)
from sitl.wind import WindModel, WindParams, wind_from_direction

FRAME = LocalFrame(10.4232523, 37.8881862, 2450.0)


def run(suite, states):
    return [suite.sample(s) for s in states]


def rest(t, psi=0.0, z=0.0):
    return VehicleState(t, (0.0, 0.0, z), (0.0, 0.0, 0.0), (0.0, 0.0, psi), (0.0,) * 3, (0.0,) * 3)


def test_noise_free_imu_reads_gravity_up_in_flu_and_rates():
    s = SensorSuite(SensorConfig.preset("none"), FRAME)
    frames = run(s, [rest(k * 0.001) for k in range(20)])
    imu = [i for f in frames for i in f.imu]
    assert len(imu) == 4  # 250 Hz over 20 ms, the first sample only primes the difference
    assert imu[-1].accel_flu_m_s2 == pytest.approx((0.0, 0.0, 9.81))
    # tilted 30 deg in roll (right wing down in FLU): gravity reaction shows on +y and z
    phi = math.radians(30)
    st = [
        VehicleState(k * 0.004, (0, 0, 0), (0, 0, 0), (phi, 0, 0), (0,) * 3, (0.1, -0.2, 0.3))
        for k in range(3)
    ]
    s = SensorSuite(SensorConfig.preset("none"), FRAME)
    out = [i for f in run(s, st) for i in f.imu]
    assert out[-1].accel_flu_m_s2 == pytest.approx((0.0, 9.81 * math.sin(phi), 9.81 * math.cos(phi)))
    assert out[-1].gyro_flu_rad_s == pytest.approx((0.1, -0.2, 0.3))


def test_accelerating_vehicle_specific_force():
    s = SensorSuite(SensorConfig.preset("none"), FRAME)
    st = [
        VehicleState(k * 0.004, (0, 0, 0), (2.0 * k * 0.004, 0, 0), (0, 0, 0), (0,) * 3, (0,) * 3)
        for k in range(4)
    ]
    out = [i for f in run(s, st) for i in f.imu]
    assert out[-1].accel_flu_m_s2 == pytest.approx((2.0, 0.0, 9.81))


def test_px4_sitl_noise_levels_and_gps_delay():
    cfg = SensorConfig.preset("px4-sitl")
    s = SensorSuite(cfg, FRAME, seed=5)
    frames = run(s, [rest(k * 0.001) for k in range(20001)])  # 20 s at rest
    gyro = np.array([i.gyro_flu_rad_s for f in frames for i in f.imu])
    acc = np.array([i.accel_flu_m_s2 for f in frames for i in f.imu])
    # white part: sigma = N sqrt(f) (docs/references.md C5.3: ~0.0138 rad/s, ~0.10 m/s^2 at 250 Hz)
    assert np.std(np.diff(gyro, axis=0), axis=0) / math.sqrt(2) == pytest.approx([0.0138] * 3, rel=0.1)
    assert np.std(np.diff(acc, axis=0), axis=0) / math.sqrt(2) == pytest.approx([0.1007] * 3, rel=0.1)
    gps = [g for f in frames for g in f.gps]
    assert len(gps) == pytest.approx(160, abs=2)  # 8 Hz
    pos = np.array([FRAME.to_local(g.lat_deg, g.lon_deg, g.alt_amsl_m) for g in gps])
    assert np.std(pos, axis=0) == pytest.approx([0.2, 0.2, 0.5], rel=0.2)
    assert gps[0].eph_m == 0.9 and gps[0].fix_type == 3
    # delivered 110 ms after it was measured: the first fix is measured at t = 0
    first_t = next(f for f in frames if f.gps).gps[0].t_s
    assert first_t == pytest.approx(0.11, abs=1e-3)
    baro = np.array([b.altitude_amsl_m for f in frames for b in f.baro])
    assert len(baro) == pytest.approx(400, abs=2) and np.mean(baro) == pytest.approx(2450.0, abs=0.02)
    assert 0.05 < np.std(baro) < 0.15  # 1 Pa at 2450 m is ~0.09 m
    mag = np.array([m.field_flu_gauss for f in frames for m in f.mag])
    assert np.linalg.norm(mag.mean(axis=0)) == pytest.approx(0.36, rel=0.02)


def test_same_seed_same_samples():
    a = run(
        SensorSuite(SensorConfig.preset("px4-sitl"), FRAME, seed=9), [rest(k * 0.001) for k in range(300)]
    )
    b = run(
        SensorSuite(SensorConfig.preset("px4-sitl"), FRAME, seed=9), [rest(k * 0.001) for k in range(300)]
    )
    c = run(
        SensorSuite(SensorConfig.preset("px4-sitl"), FRAME, seed=10), [rest(k * 0.001) for k in range(300)]
    )
    assert a == b and a != c


def test_pressure_altitude_round_trip_and_field():
    for alt in (0.0, 2450.0, 5000.0):
        assert altitude_at_pressure(pressure_at_altitude(alt)) == pytest.approx(alt, abs=1e-6)
    assert pressure_at_altitude(0.0) == 101325.0
    e, n, u = earth_field_enu(SensorConfig().mag)
    assert n > 0 and u < 0 and math.hypot(e, n, u) == pytest.approx(0.36)
    with pytest.raises(ValueError, match="preset"):
        SensorConfig.preset("gazebo")


def test_wind_force_mean_and_gusts():
    assert wind_from_direction(3.0, 270.0) == pytest.approx((3.0, 0.0, 0.0))
    w = WindModel(WindParams((3.0, 0.0, 0.0), 0.0), seed=1)
    f = w.wrench(0.0, (0.0, 0.0, 0.0)).force_world_n
    assert f == pytest.approx((0.05 * 3 + 0.018 * 9, 0.0, 0.0))
    assert w.wrench(1.0, (3.0, 0.0, 0.0)).force_world_n == pytest.approx((0.0, 0.0, 0.0))
    g = WindModel.from_config(2.0, 0.0, 1.0, seed=4)
    v = np.array([g.air_velocity(k * 0.01) for k in range(60000)])
    assert v[:, 1].mean() == pytest.approx(-2.0, abs=0.3)  # from the north: blowing south
    assert np.std(v[:, 0]) == pytest.approx(1.0, rel=0.25)
    assert np.std(v[:, 2]) == pytest.approx(0.5, rel=0.25)
    h = WindModel.from_config(2.0, 0.0, 1.0, seed=4)
    assert [h.air_velocity(k * 0.01) for k in range(100)] == [tuple(x) for x in v[:100]]
    with pytest.raises(ValueError):
        WindParams(gust_m_s=-1.0)
