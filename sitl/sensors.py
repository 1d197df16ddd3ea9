"""Simulated sensors: IMU, GPS (with delay), barometer and magnetometer, from the true state.

Frames (see `flightcore.estimation.samples`): IMU and magnetometer in body FLU; the accelerometer
measures specific force f = R^T (a - g) (at rest on the ground: (0, 0, +9.81)). The acceleration
is the change of the plant's velocity over the IMU interval divided by it, i.e. exactly the mean
acceleration a delta-velocity IMU integrates (ground contact included).

Noise models (docs/references.md C5.3, with its sources):
- IMU (Gazebo-classic `gazebo_imu_plugin`): white noise sigma = N * sqrt(rate) per sample
  (current plugin defaults: no bias). Optionally ("px4-sitl-biased") a first-order Gauss-Markov
  bias (random walk, correlation time) started from a turn-on bias, discretised exactly
  (Maybeck 4-114, as the plugin does), with the legacy iris values.
- GPS (PX4 `sensor_gps_sim`, 8 Hz): white position / velocity noise, reported eph/epv, and a
  delay buffer (Gazebo buffers 120 ms; EKF2_GPS_DELAY defaults to 110 ms: we delay 110 ms).
- Barometer (Gazebo `gazebo_barometer_plugin` / PX4 `sensor_baro_sim`): 1 Pa rms white noise plus
  an optional drift (Pa/s), converted to altitude by the standard atmosphere.
- Magnetometer (Gazebo `gazebo_magnetometer_plugin`): white noise 0.4 mgauss/sqrt(Hz) plus a slow
  Gauss-Markov bias; the Earth field at home from declination / inclination / strength.

Preset "none" keeps rates and delays (so the estimator sees the same timing) with zero noise.
All randomness comes from one seeded numpy Generator drawn in a fixed order, so a lockstep run is
repeatable sample for sample.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from flightcore.commander.geo import LocalFrame
from flightcore.estimation.atmosphere import altitude_at_pressure, pressure_at_altitude
from flightcore.estimation.samples import BaroSample, GpsSample, ImuSample, MagSample, SensorFrame
from flightcore.params import GRAVITY_M_S2
from flightcore.rotations import rotation_matrix, world_to_body
from flightcore.types import Vec3, VehicleState


@dataclass(frozen=True, slots=True)
class ImuNoise:
    """Defaults: Gazebo-classic `gazebo_imu_plugin.h` since commit 70683dc (2025-03-06, "Remove
    random walk from IMU noise model", IIM42653): white noise only, no bias. The preset
    "px4-sitl-biased" adds the older `iris.sdf.jinja` bias values to exercise the bias states."""

    rate_hz: float = 250.0  # Gazebo-classic physics / IMU rate
    gyro_noise_density: float = 8.7266e-4  # rad/s/sqrt(Hz)
    accel_noise_density: float = 6.37e-3  # m/s^2/sqrt(Hz)
    gyro_bias_random_walk: float = 0.0  # rad/s^2/sqrt(Hz)
    accel_bias_random_walk: float = 0.0  # m/s^3/sqrt(Hz)
    gyro_turn_on_sigma: float = 0.0  # rad/s
    accel_turn_on_sigma: float = 0.0  # m/s^2
    gyro_bias_tau_s: float = 1000.0
    accel_bias_tau_s: float = 300.0


# The older iris.sdf.jinja override (before 70683dc): bias random walk and turn-on bias.
IRIS_LEGACY_IMU = ImuNoise(
    gyro_noise_density=1.8665e-4,
    accel_noise_density=1.86e-3,
    gyro_bias_random_walk=3.8785e-5,
    accel_bias_random_walk=6.0e-3,
    gyro_turn_on_sigma=0.0087,
    accel_turn_on_sigma=0.196,
)


@dataclass(frozen=True, slots=True)
class GpsNoise:
    rate_hz: float = 8.0  # PX4 SensorGpsSim
    delay_s: float = 0.11  # EKF2_GPS_DELAY default (Gazebo buffers 120 ms)
    horizontal_sigma_m: float = 0.2  # SensorGpsSim lat/lon
    vertical_sigma_m: float = 0.5  # SensorGpsSim altitude
    velocity_sigma_ned_m_s: Vec3 = (0.06, 0.077, 0.158)  # SensorGpsSim
    eph_m: float = 0.9
    epv_m: float = 1.78
    speed_accuracy_m_s: float = 0.5  # s_variance
    satellites: int = 10
    fix_type: int = 3


@dataclass(frozen=True, slots=True)
class BaroNoise:
    rate_hz: float = 20.0  # PX4 SensorBaroSim (Gazebo: 50 Hz)
    noise_pa: float = 1.0  # "1 Pa RMS"
    drift_pa_s: float = 0.0  # baroDriftPaPerSec default


@dataclass(frozen=True, slots=True)
class MagNoise:
    rate_hz: float = 50.0
    noise_density_gauss: float = 4.0e-4  # gauss/sqrt(Hz), gazebo_magnetometer_plugin
    bias_random_walk: float = 6.4e-6  # gauss/s/sqrt(Hz)
    bias_tau_s: float = 600.0
    # Earth field at the thesis field (10.42 N, 37.89 E): near the magnetic equator, so almost
    # horizontal. Approximate WMM values; override for other homes.
    declination_deg: float = 2.0  # east of true north
    inclination_deg: float = 4.0  # positive down
    strength_gauss: float = 0.36


@dataclass(frozen=True, slots=True)
class SensorConfig:
    imu: ImuNoise = field(default_factory=ImuNoise)
    gps: GpsNoise = field(default_factory=GpsNoise)
    baro: BaroNoise = field(default_factory=BaroNoise)
    mag: MagNoise = field(default_factory=MagNoise)

    @classmethod
    def preset(cls, name: str) -> SensorConfig:
        if name == "px4-sitl":
            return cls()
        if name == "px4-sitl-biased":
            # White noise of the current model plus the legacy iris bias terms (turn-on accel
            # bias 0.196 m/s^2 rms: at constant heading a horizontal accel bias b is
            # indistinguishable from a tilt of b/g, so it shows up as attitude error until the
            # vehicle turns).
            return cls(
                imu=replace(
                    ImuNoise(),
                    gyro_bias_random_walk=IRIS_LEGACY_IMU.gyro_bias_random_walk,
                    accel_bias_random_walk=IRIS_LEGACY_IMU.accel_bias_random_walk,
                    gyro_turn_on_sigma=IRIS_LEGACY_IMU.gyro_turn_on_sigma,
                    accel_turn_on_sigma=IRIS_LEGACY_IMU.accel_turn_on_sigma,
                )
            )
        if name == "none":
            return cls(
                imu=replace(
                    ImuNoise(),
                    gyro_noise_density=0.0,
                    accel_noise_density=0.0,
                    gyro_bias_random_walk=0.0,
                    accel_bias_random_walk=0.0,
                    gyro_turn_on_sigma=0.0,
                    accel_turn_on_sigma=0.0,
                ),
                gps=replace(
                    GpsNoise(),
                    horizontal_sigma_m=0.0,
                    vertical_sigma_m=0.0,
                    velocity_sigma_ned_m_s=(0.0, 0.0, 0.0),
                ),
                baro=replace(BaroNoise(), noise_pa=0.0, drift_pa_s=0.0),
                mag=replace(MagNoise(), noise_density_gauss=0.0, bias_random_walk=0.0),
            )
        raise ValueError(f"unknown sensor noise preset {name!r}; choose one of {', '.join(PRESETS)}")


PRESETS = ("none", "px4-sitl", "px4-sitl-biased")


def earth_field_enu(mag: MagNoise) -> Vec3:
    d, i = math.radians(mag.declination_deg), math.radians(mag.inclination_deg)
    h = mag.strength_gauss * math.cos(i)
    return (h * math.sin(d), h * math.cos(d), -mag.strength_gauss * math.sin(i))


class _Normals:
    """Standard normal draws of one generator, taken in order but drawn in blocks: numpy's
    per-call cost (~1.5 us) was most of a sensor sample's. Block draws are the same numbers
    in the same order as draw-by-draw `rng.normal(0, 1, n)` calls (numpy's Generator keeps no
    state between calls beyond its bit generator), so every sample is what it was."""

    BLOCK = 1024

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._buf: list[float] = []
        self._i = 0

    def take(self, n: int) -> list[float]:
        i = self._i
        if i + n > len(self._buf):
            self._buf = self._buf[i:] + self.rng.standard_normal(self.BLOCK).tolist()
            i = 0
        self._i = i + n
        return self._buf[i : i + n]

    def one(self) -> float:
        return self.take(1)[0]


class _GaussMarkov:
    """First-order Gauss-Markov bias per axis, exact discretisation (Maybeck 4-114)."""

    def __init__(self, normals: _Normals, turn_on_sigma: float, random_walk: float, tau_s: float) -> None:
        self.normals = normals
        self.random_walk = random_walk
        self.tau_s = tau_s
        self.value = [v * turn_on_sigma for v in normals.take(3)]
        self._dt_s = math.nan  # the last step's dt and its (phi, sigma): the IMU's dt is constant
        self._phi_sigma = (1.0, 0.0)

    def step(self, dt_s: float) -> list[float]:
        if self.random_walk > 0.0 and dt_s > 0.0:
            if dt_s != self._dt_s:
                phi = math.exp(-dt_s / self.tau_s)
                # steady-state variance of the process = rw^2 tau / 2
                self._phi_sigma = (phi, self.random_walk * math.sqrt(self.tau_s / 2.0 * (1.0 - phi * phi)))
                self._dt_s = dt_s
            phi, sigma = self._phi_sigma
            d = self.normals.take(3)
            v = self.value
            self.value = [phi * v[0] + sigma * d[0], phi * v[1] + sigma * d[1], phi * v[2] + sigma * d[2]]
        return self.value


class SensorSuite:
    """All sensors of one vehicle. Call `sample(true_state)` every physics step (any rate >= the
    IMU rate); each sensor emits when its period is due."""

    def __init__(self, config: SensorConfig, frame: LocalFrame, seed: int = 0) -> None:
        self.config = config
        self.frame = frame
        self.rng = np.random.default_rng(seed)
        self._normals = n = _Normals(self.rng)
        c = config
        self._gyro_bias = _GaussMarkov(
            n, c.imu.gyro_turn_on_sigma, c.imu.gyro_bias_random_walk, c.imu.gyro_bias_tau_s
        )
        self._accel_bias = _GaussMarkov(
            n, c.imu.accel_turn_on_sigma, c.imu.accel_bias_random_walk, c.imu.accel_bias_tau_s
        )
        self._mag_bias = _GaussMarkov(n, 0.0, c.mag.bias_random_walk, c.mag.bias_tau_s)
        self._field_enu = earth_field_enu(c.mag)
        self._next: dict[str, float | None] = {"imu": None, "gps": None, "baro": None, "mag": None}
        self._imu_prev: VehicleState | None = None
        self._gps_queue: deque[tuple[float, GpsSample]] = deque()
        self._baro_drift_pa = 0.0
        self._last_t: float | None = None

    @property
    def gyro_bias(self) -> Vec3:
        return tuple(self._gyro_bias.value)  # type: ignore[return-value]

    @property
    def accel_bias(self) -> Vec3:
        return tuple(self._accel_bias.value)  # type: ignore[return-value]

    def _due(self, name: str, t: float, rate_hz: float) -> bool:
        nxt = self._next[name]
        if nxt is None or t >= nxt - 1e-9:
            period = 1.0 / rate_hz
            due = (t if nxt is None else nxt) + period
            if due <= t:  # fell behind (a large step): resynchronise
                due = t + period
            self._next[name] = due
            return True
        return False

    def sample(self, s: VehicleState) -> SensorFrame:
        t = s.t_s
        c = self.config
        imu: list[ImuSample] = []
        gps: list[GpsSample] = []
        baro: list[BaroSample] = []
        mag: list[MagSample] = []
        r = rotation_matrix(*s.euler_rad)
        # --- IMU ---------------------------------------------------------------------------
        if self._due("imu", t, c.imu.rate_hz):
            prev = self._imu_prev
            if prev is not None and t > prev.t_s:
                dt = t - prev.t_s
                v1, v0 = s.velocity_m_s, prev.velocity_m_s
                gb = self._gyro_bias.step(dt)
                ab = self._accel_bias.step(dt)
                f_world = ((v1[0] - v0[0]) / dt, (v1[1] - v0[1]) / dt, (v1[2] - v0[2]) / dt + GRAVITY_M_S2)
                f_body = world_to_body(r, f_world)
                sg = c.imu.gyro_noise_density * math.sqrt(1.0 / dt)
                sa = c.imu.accel_noise_density * math.sqrt(1.0 / dt)
                ng = self._normals.take(3)
                na = self._normals.take(3)
                w = s.body_rate_rad_s
                gyro = (w[0] + gb[0] + sg * ng[0], w[1] + gb[1] + sg * ng[1], w[2] + gb[2] + sg * ng[2])
                accel = (
                    f_body[0] + ab[0] + sa * na[0],
                    f_body[1] + ab[1] + sa * na[1],
                    f_body[2] + ab[2] + sa * na[2],
                )
                imu.append(ImuSample(t, dt, accel, gyro))
            self._imu_prev = s
        # --- GPS (measured now, delivered after the delay) ---------------------------------
        if self._due("gps", t, c.gps.rate_hz):
            g = c.gps
            n = self._normals.take(6)
            x = s.position_m[0] + g.horizontal_sigma_m * float(n[0])
            y = s.position_m[1] + g.horizontal_sigma_m * float(n[1])
            z = s.position_m[2] + g.vertical_sigma_m * float(n[2])
            lat, lon, alt = self.frame.to_geodetic((x, y, z))
            vn, ve, vd = s.velocity_m_s[1], s.velocity_m_s[0], -s.velocity_m_s[2]
            sv = g.velocity_sigma_ned_m_s
            vel = (vn + sv[0] * float(n[3]), ve + sv[1] * float(n[4]), vd + sv[2] * float(n[5]))
            sample = GpsSample(
                t + g.delay_s,
                lat,
                lon,
                alt,
                vel,
                g.fix_type,
                g.satellites,
                g.eph_m,
                g.epv_m,
                g.speed_accuracy_m_s,
            )
            self._gps_queue.append((t + g.delay_s, sample))
        while self._gps_queue and self._gps_queue[0][0] <= t + 1e-9:
            gps.append(self._gps_queue.popleft()[1])
        # --- barometer ---------------------------------------------------------------------
        dt_any = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._baro_drift_pa += c.baro.drift_pa_s * dt_any
        if self._due("baro", t, c.baro.rate_hz):
            alt = self.frame.home_alt_m + s.position_m[2]
            p = pressure_at_altitude(alt) + self._baro_drift_pa + c.baro.noise_pa * self._normals.one()
            baro.append(BaroSample(t, p, altitude_at_pressure(p)))
        # --- magnetometer ------------------------------------------------------------------
        if self._due("mag", t, c.mag.rate_hz):
            dtm = 1.0 / c.mag.rate_hz
            mb = self._mag_bias.step(dtm)
            sm = c.mag.noise_density_gauss * math.sqrt(c.mag.rate_hz)
            nm = self._normals.take(3)
            fb = world_to_body(r, self._field_enu)
            mag.append(
                MagSample(
                    t, (fb[0] + mb[0] + sm * nm[0], fb[1] + mb[1] + sm * nm[1], fb[2] + mb[2] + sm * nm[2])
                )
            )
        self._last_t = t
        return SensorFrame(tuple(imu), tuple(gps), tuple(baro), tuple(mag))
