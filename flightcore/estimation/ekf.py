"""Navigation EKF: IMU-driven strapdown prediction with GPS, barometer and magnetometer updates.

filterpy's `ExtendedKalmanFilter` (the sketch in docs/references.md C5.2) as compiled kernels
over preallocated arrays (`ekf_predict`, `ekf_gate`, `ekf_update`; flightcore.jit: numba where
installed, else the same Python), held to filterpy's own answers by
tests/estimation/test_ekf_kernels.py; in our frames: world ENU, body FLU, ZYX Euler angles
(the thesis's 12-state attitude, eq. 3.1).

State x (16): position p (3, m, ENU from home), velocity v (3, m/s), Euler angles e = (phi,
theta, psi) (3, rad), accelerometer bias b_a (3, m/s^2, body), gyro bias b_g (3, rad/s, body),
barometer offset b_baro (1, m).

Prediction at the IMU rate (250 Hz) with the sample's mean specific force f and body rate w
(as PX4's EKF2 predicts from delta angles / velocities, `EKF2_PREDICT_US`):
    a = R(e) (f - b_a) + g,  p += v dt + a dt^2/2,  v += a dt,  e += T(e) (w - b_g) dt
(T from eq. 3.3). F is analytic except d(R f)/de and d(T w)/de (central differences).
Q = diag((sigma_a dt)^2, (sigma_g dt)^2, (sigma_ba dt)^2, (sigma_bg dt)^2), EKF2's defaults.

Updates:
- GPS position and velocity (8 Hz). The fix is valid `gps_delay_s` (EKF2_GPS_DELAY, 110 ms)
  before it arrives: its innovation is formed against the state buffered at that time and the
  correction applied to the current state (the "delayed measurement, past-state innovation"
  method; EKF2 instead runs the whole filter on a delayed horizon with an output predictor).
  Every correction of the current state also shifts the buffered past (one cumulative offset).
  R = max(receiver accuracy, EKF2_GPS_P_NOISE / _V_NOISE)^2, as EKF2's `gps_control.cpp`.
- Barometer altitude (20 Hz): z + b_baro, so a drifting baro is absorbed by b_baro.
- Magnetometer heading (50 Hz): tilt-compensated heading from the body field (EKF2's heading
  fusion). Without a heading source yaw and the z gyro bias are unobservable at hover.
Innovations are gated at 5 sigma (3 for the heading), EKF2's default gates. A rejected or
unusable sample (NaN, inf, zero-norm field, a GPS jump) is counted in `rejected`. When a sensor's
innovations have failed the gate for `reset_timeout_s` (EKF2's `hgt_fusion_timeout_max` 5 s /
`reset_timeout_max` 7 s), the filter has diverged from it and resets those states to the
measurement (EKF2 does the same), counted in `resets`.
- On the ground (`fuse_on_ground`, called while the land detector says landed and the motors
  idle): zero velocity and the ground's height (PX4's EKF2 fuses zero velocity / an on-ground
  height constraint while landed), so the estimate cannot sink below (or float above) a vehicle
  that stands on the field.

Outputs `VehicleState`: the estimate propagated to the asked time with the last rates, gyro
rates corrected for bias and low-passed (PX4's IMU_GYRO_CUTOFF) for the controller's derivative
terms.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from flightcore.commander.geo import GeoError, LocalFrame
from flightcore.estimation.samples import BaroSample, GpsSample, ImuSample, MagSample, SensorFrame
from flightcore.jit import kernel
from flightcore.params import GRAVITY_M_S2
from flightcore.rotations import body_to_world, euler_rates, rotation_matrix, wrap_angle
from flightcore.types import Vec3, Vec4, VehicleState

_P, _V, _E, _BA, _BG, _BB = 0, 3, 6, 9, 12, 15
N_STATES = 16
# Flight-controller IMUs read at most +-32 g and +-4000 deg/s full scale (ICM-42688-P: 16 g,
# 2000 deg/s); a sample far beyond that (100 g, 100 rad/s) is corrupt, not a measurement. The
# margin keeps simulated truths with velocity steps (tools.reports.estimator_report.hover: 65 g for one
# sample) integrable.
MAX_ACCEL_M_S2 = 100.0 * GRAVITY_M_S2
MAX_GYRO_RAD_S = 100.0


@dataclass(frozen=True, slots=True)
class EkfConfig:
    """Noise and timing the filter assumes (EKF2 names in comments; defaults from
    docs/references.md C5.1 unless said otherwise)."""

    accel_noise: float = 0.35  # EKF2_ACC_NOISE, m/s^2
    gyro_noise: float = 0.015  # EKF2_GYR_NOISE, rad/s
    accel_bias_noise: float = 3e-3  # EKF2_ACC_B_NOISE, m/s^3
    gyro_bias_noise: float = 1e-3  # EKF2_GYR_B_NOISE, rad/s^2
    baro_bias_noise: float = 0.01  # m/s (random walk of the baro offset; ours)
    gps_pos_noise: float = 0.5  # EKF2_GPS_P_NOISE, m (floor)
    gps_vel_noise: float = 0.3  # EKF2_GPS_V_NOISE, m/s (floor)
    gps_delay_s: float = 0.11  # EKF2_GPS_DELAY
    # EKF2_BARO_NOISE is 3.5 m (a real baro in prop wash); the simulated baro is ~0.1 m rms, so
    # trusting it more is what an EKF2 user tunes it to on such a sensor.
    baro_noise: float = 0.5  # m
    heading_noise: float = 0.1  # rad (EKF2_HEAD_NOISE is 0.3; a 0.4 mG/rtHz mag is better)
    mag_declination_deg: float = 2.0  # EKF2_MAG_DECL (matches sitl.sensors' home field)
    gate_sigma: float = 5.0  # EKF2_GPS_P_GATE / _V_GATE / EKF2_BARO_GATE
    heading_gate_sigma: float = 3.0  # EKF2_MAG_GATE
    mag_fusion_rate_hz: float = 15.0  # EKF2_MAG_RATE (maximum heading fusion rate)
    # Plausible field strength (gauss): the Earth's is 0.22-0.67 G everywhere (WMM); outside this
    # band a sample is interference or garbage and carries no heading (PX4: EKF2_MAG_CHECK).
    mag_min_gauss: float = 0.05
    mag_max_gauss: float = 2.0
    gyro_cutoff_hz: float = 30.0  # IMU_GYRO_CUTOFF (PX4 default 40 Hz)
    init_pos_sigma: float = 1.0
    init_vel_sigma: float = 0.5
    init_att_sigma: float = 0.1  # rad
    init_accel_bias_sigma: float = 0.2  # EKF2_ABIAS_INIT
    init_gyro_bias_sigma: float = 0.1  # EKF2_GBIAS_INIT
    init_baro_bias_sigma: float = 1.0
    buffer_s: float = 0.5  # state history kept for delayed fusion
    reset_timeout_s: float = 5.0  # EKF2 hgt_fusion_timeout_max (5 s); GPS uses the same here
    on_ground_vel_noise: float = 0.1  # m/s, zero-velocity update while landed (ours)
    on_ground_height_noise: float = 0.1  # m, height of the ground while landed (ours)
    on_ground_rate_hz: float = 50.0  # how often the on-ground constraint is fused


# -- compiled kernels (flightcore.jit: numba when installed, else this same Python) ---------------
# The filter's arithmetic is filterpy's `ExtendedKalmanFilter` (predict: P = F P F' + Q; update:
# K = P H' (H P H' + R)^-1, x += K y, Joseph form P = (I - K H) P (I - K H)' + K R K'), written
# as loops over preallocated arrays: on 16 x 16 matrices numpy's per-call overhead was most of
# the filter's time. tests/estimation/test_ekf_kernels.py holds them to filterpy's own
# ExtendedKalmanFilter / KalmanFilter on a recorded stream of `sitl run` (1e-9 relative).
_rotation_matrix = kernel(rotation_matrix)
_body_to_world = kernel(body_to_world)
_euler_rates = kernel(euler_rates)


@kernel
def _propagate_into(
    out: np.ndarray,
    x: np.ndarray,
    dt: float,
    fx: float,
    fy: float,
    fz: float,
    wx: float,
    wy: float,
    wz: float,
) -> None:
    """Strapdown step (module docstring) of x into out (out may be x): p, v, e change. The yaw
    is left unwrapped: the caller wraps it with `wrap_angle` (numba has no math.fmod)."""
    px, py, pz, vx, vy, vz = x[0], x[1], x[2], x[3], x[4], x[5]
    phi, th, psi = x[6], x[7], x[8]
    fc = (fx - x[9], fy - x[10], fz - x[11])
    wc = (wx - x[12], wy - x[13], wz - x[14])
    a = _body_to_world(_rotation_matrix(phi, th, psi), fc)
    ax, ay, az = a[0], a[1], a[2] - GRAVITY_M_S2
    de = _euler_rates(phi, th, wc)
    for i in range(9, N_STATES):
        out[i] = x[i]
    out[0] = px + vx * dt + 0.5 * ax * dt * dt
    out[1] = py + vy * dt + 0.5 * ay * dt * dt
    out[2] = pz + vz * dt + 0.5 * az * dt * dt
    out[3] = vx + ax * dt
    out[4] = vy + ay * dt
    out[5] = vz + az * dt
    out[6] = phi + de[0] * dt
    out[7] = th + de[1] * dt
    out[8] = psi + de[2] * dt


@kernel
def _jacobian_into(
    jac: np.ndarray, x: np.ndarray, dt: float, f0: float, f1: float, f2: float, w1: float, w2: float
) -> None:
    """jac = F = d(propagate)/dx at x (16 x 16, written whole), analytic: R = Rz Ry Rx
    differentiated factor by factor. The roll rate p does not enter F, so only (q, r) = (w1, w2)
    are passed."""
    phi, th, psi = x[6], x[7], x[8]
    fx, fy, fz = f0 - x[9], f1 - x[10], f2 - x[11]
    q, r_ = w1 - x[13], w2 - x[14]
    sf, cf, st, ct, sp, cp = (
        math.sin(phi),
        math.cos(phi),
        math.sin(th),
        math.cos(th),
        math.sin(psi),
        math.cos(psi),
    )
    if abs(ct) < 1e-6:
        ct = math.copysign(1e-6, ct)
    tt = st / ct
    # u = Rx f, v = Ry u, R f = Rz v
    ux, uy, uz = fx, cf * fy - sf * fz, sf * fy + cf * fz
    vx, vy = ct * ux + st * uz, uy  # v = Ry u; its z component does not enter F
    dux = (0.0, -sf * fy - cf * fz, cf * fy - sf * fz)  # dRx/dphi f
    d_phi_v = (ct * dux[0] + st * dux[2], dux[1], -st * dux[0] + ct * dux[2])
    d_phi = (cp * d_phi_v[0] - sp * d_phi_v[1], sp * d_phi_v[0] + cp * d_phi_v[1], d_phi_v[2])
    d_th_v = (-st * ux + ct * uz, 0.0, -ct * ux - st * uz)
    d_th = (cp * d_th_v[0] - sp * d_th_v[1], sp * d_th_v[0] + cp * d_th_v[1], d_th_v[2])
    d_psi = (-sp * vx - cp * vy, cp * vx - sp * vy, 0.0)
    rm = _rotation_matrix(phi, th, psi)
    a = sf * q + cf * r_
    h2 = 0.5 * dt * dt
    for i in range(N_STATES):
        for j in range(N_STATES):
            jac[i, j] = 0.0
        jac[i, i] = 1.0
    for i in range(3):
        jac[i, 3 + i] = dt  # eye(3) dt
        de_i = (d_phi[i], d_th[i], d_psi[i])  # row i of d(R f)/d(phi, theta, psi)
        for j in range(3):
            jac[3 + i, 6 + j] = de_i[j] * dt
            jac[i, 6 + j] = de_i[j] * h2
            jac[3 + i, _BA + j] = rm[i][j] * -dt
            jac[i, _BA + j] = rm[i][j] * -h2
    # Euler kinematics T(phi, theta) w (eq. 3.3 inverted)
    jac[6, 6] += (cf * tt * q - sf * tt * r_) * dt
    jac[6, 7] += a / (ct * ct) * dt
    jac[7, 6] += (-sf * q - cf * r_) * dt
    jac[8, 6] += (cf * q - sf * r_) / ct * dt
    jac[8, 7] += a * st / (ct * ct) * dt
    jac[6, _BG], jac[6, _BG + 1], jac[6, _BG + 2] = -dt, -sf * tt * dt, -cf * tt * dt
    jac[7, _BG + 1], jac[7, _BG + 2] = -cf * dt, sf * dt
    jac[8, _BG + 1], jac[8, _BG + 2] = -sf / ct * dt, -cf / ct * dt


@kernel
def _matmul_into(out: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    """out = a b, each entry summed over k in ascending order (as a dot product); a's exact
    zeros (most of a Jacobian's) are skipped, which changes no finite sum."""
    n, m, p = a.shape[0], a.shape[1], b.shape[1]
    for i in range(n):
        for j in range(p):
            out[i, j] = 0.0
        for k in range(m):
            aik = a[i, k]
            if aik != 0.0:
                for j in range(p):
                    out[i, j] += aik * b[k, j]


@kernel
def _matmul_bt_into(out: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    """out = a b' (summed over k in ascending order)."""
    n, m, p = a.shape[0], a.shape[1], b.shape[0]
    for i in range(n):
        for j in range(p):
            out[i, j] = 0.0
        for k in range(m):
            aik = a[i, k]
            for j in range(p):
                out[i, j] += aik * b[j, k]


@kernel
def ekf_predict(
    x: np.ndarray,
    cov: np.ndarray,
    jac: np.ndarray,
    work: np.ndarray,
    q_diag: np.ndarray,
    dt: float,
    fx: float,
    fy: float,
    fz: float,
    wx: float,
    wy: float,
    wz: float,
) -> tuple[float, float, float]:
    """One IMU prediction in place (filterpy's `ExtendedKalmanFilter.predict` with the strapdown
    `predict_x`) on x and cov = P: F at the prior state (into jac, which keeps it), x propagated
    (yaw unwrapped: the caller wraps x[8]), P = F P F' + diag(q_diag). Returns the
    bias-corrected body rate. work is 16 x 16 scratch."""
    _jacobian_into(jac, x, dt, fx, fy, fz, wy, wz)
    _propagate_into(x, x, dt, fx, fy, fz, wx, wy, wz)
    _matmul_into(work, jac, cov)
    _matmul_bt_into(cov, work, jac)
    for i in range(N_STATES):
        cov[i, i] += q_diag[i]
    return (wx - x[_BG], wy - x[_BG + 1], wz - x[_BG + 2])


@kernel
def ekf_gate(cov: np.ndarray, h_mat: np.ndarray, r_mat: np.ndarray, y: np.ndarray, sigma: float) -> bool:
    """The innovation y passes the sigma gate: y' (H P H' + R)^-1 y <= sigma^2 dim(y), with
    cov = P, h_mat = H, r_mat = R; a singular innovation covariance (or a NaN) fails it."""
    m = h_mat.shape[0]
    hp = np.empty((m, N_STATES))
    s = np.empty((m, m))
    _matmul_into(hp, h_mat, cov)
    _matmul_bt_into(s, hp, h_mat)
    for i in range(m):
        for j in range(m):
            s[i, j] += r_mat[i, j]
    try:
        sol = np.linalg.solve(s, y)
    except Exception:  # singular: no innovation test possible
        return False
    d2 = 0.0
    for i in range(m):
        d2 += y[i] * sol[i]
    return bool(d2 <= sigma * sigma * m)


@kernel
def ekf_update(
    x: np.ndarray, cov: np.ndarray, corr: np.ndarray, h_mat: np.ndarray, r_mat: np.ndarray, y: np.ndarray
) -> None:
    """filterpy's `ExtendedKalmanFilter.update` in place with the innovation y already formed
    (its `residual(z, Hx(x))`; cov = P, h_mat = H, r_mat = R): K = P H' S^-1, S = H P H' + R;
    x += K y; Joseph-form P. The change of (p, v) is added to corr (the delayed-fusion offset,
    NavigationEkf._corr)."""
    m = h_mat.shape[0]
    pht = np.empty((N_STATES, m))
    s = np.empty((m, m))
    _matmul_bt_into(pht, cov, h_mat)
    _matmul_into(s, h_mat, pht)
    for i in range(m):
        for j in range(m):
            s[i, j] += r_mat[i, j]
    k = np.empty((N_STATES, m))
    _matmul_into(k, pht, np.linalg.inv(s))
    for i in range(N_STATES):
        dx = 0.0
        for j in range(m):
            dx += k[i, j] * y[j]
        new = x[i] + dx
        if i < 6:
            corr[i] += new - x[i]
        x[i] = new
    ikh = np.empty((N_STATES, N_STATES))
    _matmul_into(ikh, k, h_mat)
    for i in range(N_STATES):
        for j in range(N_STATES):
            ikh[i, j] = (1.0 if i == j else 0.0) - ikh[i, j]
    work = np.empty((N_STATES, N_STATES))
    _matmul_into(work, ikh, cov)
    _matmul_bt_into(cov, work, ikh)
    kr = np.empty((N_STATES, m))
    _matmul_into(kr, k, r_mat)
    krk = np.empty((N_STATES, N_STATES))
    _matmul_bt_into(krk, kr, k)
    for i in range(N_STATES):
        for j in range(N_STATES):
            cov[i, j] += krk[i, j]


def _propagate(x: np.ndarray, dt: float, f: Vec3, w: Vec3) -> np.ndarray:
    """The strapdown step of a state vector (16, or 16 x 1), as a new array."""
    xs = np.array(x, dtype=float).reshape(N_STATES)
    _propagate_into(xs, xs, dt, f[0], f[1], f[2], w[0], w[1], w[2])
    xs[8] = wrap_angle(float(xs[8]))
    return xs.reshape(np.shape(x))


class NavigationEkf:
    """Feed it `SensorFrame`s (or the samples one by one); read `state(t_s, rotor_speeds)`."""

    def __init__(self, frame: LocalFrame, config: EkfConfig = EkfConfig()) -> None:
        self.frame = frame
        self.config = config
        c = config
        self.x = np.zeros(N_STATES)  # the state (module docstring's order)
        self.P = np.diag(
            [c.init_pos_sigma**2] * 3
            + [c.init_vel_sigma**2] * 3
            + [c.init_att_sigma**2] * 3
            + [c.init_accel_bias_sigma**2] * 3
            + [c.init_gyro_bias_sigma**2] * 3
            + [c.init_baro_bias_sigma**2]
        )
        self._F = np.eye(N_STATES)  # the last prediction's Jacobian
        self._work = np.empty((N_STATES, N_STATES))  # the kernels' scratch
        self.aligned = False
        self._t: float | None = None
        # (t, position+velocity minus the cumulative correction at that time): adding the current
        # cumulative correction gives the past state as corrected by every later update.
        self._history: deque[tuple[float, tuple[float, ...]]] = deque()
        self._corr = np.zeros(6)
        self._last_mag_t = -math.inf
        self._rate = (0.0, 0.0, 0.0)
        self._rate_lp: Vec3 | None = None
        self._accel_for_align: Vec3 | None = None
        self._last_gps_fused_t: float | None = None
        self.rejected = {"gps": 0, "baro": 0, "mag": 0, "imu": 0}
        self.fused = {"gps": 0, "baro": 0, "mag": 0, "imu": 0, "ground": 0}
        self.resets = {"gps": 0, "baro": 0}
        self._reject_since: dict[str, float | None] = {"gps": None, "baro": None}
        self._last_ground_t = -math.inf
        self._last_gps_vz = 0.0
        self._h_ground = np.zeros((4, N_STATES))
        self._h_ground[0:3, 3:6] = np.eye(3)
        self._h_ground[3, 2] = 1.0
        self._decl = math.radians(c.mag_declination_deg)
        self._h_gps = np.zeros((6, N_STATES))
        self._h_gps[:, 0:6] = np.eye(6)
        self._h_baro = np.zeros((1, N_STATES))
        self._h_baro[0, 2] = 1.0
        self._h_baro[0, _BB] = 1.0
        self._h_yaw = np.zeros((1, N_STATES))
        self._h_yaw[0, 8] = 1.0
        self._q_cache: tuple[float, np.ndarray] | None = None
        self._gyro_lp_a: tuple[float, float] = (math.nan, 0.0)  # (dt, its low-pass factor)

    # -- health ------------------------------------------------------------------------------
    def healthy(self, t_s: float) -> bool:
        """Aligned, GPS fused within the last second, position uncertainty below 2 m."""
        if not self.aligned or self._last_gps_fused_t is None or t_s - self._last_gps_fused_t > 1.0:
            return False
        p = self.P
        return bool(max(p[0, 0], p[1, 1], p[2, 2]) < 4.0 and bool(np.isfinite(self.x).all()))

    # -- input -----------------------------------------------------------------------------
    def process(self, frame: SensorFrame) -> None:
        """Fuse one step's samples in time order (IMU first: the others are at the same time)."""
        for s in frame.imu:
            self.predict(s)
        for m in frame.mag:
            self.fuse_mag(m)
        for b in frame.baro:
            self.fuse_baro(b)
        for g in frame.gps:
            self.fuse_gps(g)

    def predict(self, s: ImuSample) -> None:
        if not (
            s.dt_s > 0.0
            and math.isfinite(s.dt_s)
            and s.dt_s < 1.0
            and _finite3(s.accel_flu_m_s2)
            and _finite3(s.gyro_flu_rad_s)
            and _bounded3(s.accel_flu_m_s2, MAX_ACCEL_M_S2)
            and _bounded3(s.gyro_flu_rad_s, MAX_GYRO_RAD_S)
        ):
            self.rejected["imu"] += 1  # beyond any real IMU's range: a corrupt sample
            return
        if not self.aligned:
            self._accel_for_align = s.accel_flu_m_s2
            self._t = s.t_s
            self._rate = s.gyro_flu_rad_s
            return
        c = self.config
        dt = s.dt_s
        q = self._q_cache
        if q is None or abs(q[0] - dt) > 1e-9:
            qd = np.empty(N_STATES)
            qd[0:3] = (0.5 * c.accel_noise * dt * dt) ** 2
            qd[3:6] = (c.accel_noise * dt) ** 2
            qd[6:9] = (c.gyro_noise * dt) ** 2
            qd[9:12] = (c.accel_bias_noise * dt) ** 2
            qd[12:15] = (c.gyro_bias_noise * dt) ** 2
            qd[15] = (c.baro_bias_noise * dt) ** 2
            q = self._q_cache = (dt, qd)
        f, w = s.accel_flu_m_s2, s.gyro_flu_rad_s
        x = self.x
        rate = self._rate = ekf_predict(
            x, self.P, self._F, self._work, q[1], dt, f[0], f[1], f[2], w[0], w[1], w[2]
        )
        x[8] = wrap_angle(float(x[8]))
        self._t = s.t_s
        lp_dt, a = self._gyro_lp_a
        if lp_dt != dt:
            a = math.exp(-2.0 * math.pi * c.gyro_cutoff_hz * dt)
            self._gyro_lp_a = (dt, a)
        lp = self._rate_lp or rate
        self._rate_lp = (
            a * lp[0] + (1.0 - a) * rate[0],
            a * lp[1] + (1.0 - a) * rate[1],
            a * lp[2] + (1.0 - a) * rate[2],
        )
        p0, p1, p2, p3, p4, p5 = x[0:6].tolist()
        k0, k1, k2, k3, k4, k5 = self._corr.tolist()
        h = self._history
        h.append((s.t_s, (p0 - k0, p1 - k1, p2 - k2, p3 - k3, p4 - k4, p5 - k5)))
        t_old = s.t_s - c.buffer_s
        while h and h[0][0] < t_old:
            h.popleft()
        self.fused["imu"] += 1

    def _jacobian(self, x: np.ndarray, dt: float, f: Vec3, w: Vec3) -> np.ndarray:
        """F = d(propagate)/dx at x (16), analytic (`_jacobian_into`), as a new array."""
        F = np.empty((N_STATES, N_STATES))
        _jacobian_into(F, np.ascontiguousarray(x, dtype=float), dt, f[0], f[1], f[2], w[1], w[2])
        return F

    def _align(self, m: MagSample) -> None:
        """Initial tilt from gravity and heading from the magnetometer (at rest)."""
        f = self._accel_for_align
        if f is None:
            return
        phi = math.atan2(f[1], f[2])
        th = math.atan2(-f[0], math.hypot(f[1], f[2]))
        psi = self._heading_from_mag(m.field_flu_gauss, phi, th)
        if psi is None:
            return
        x = self.x
        x[6], x[7], x[8] = phi, th, psi
        self.aligned = True

    def _heading_from_mag(self, b: Vec3, phi: float, th: float) -> float | None:
        if not _finite3(b):
            return None
        norm = math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
        if not self.config.mag_min_gauss <= norm <= self.config.mag_max_gauss:
            return None  # interference or garbage: no heading in it
        # Level the body field: R_level = Ry(theta) Rx(phi) applied to the body vector.
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
        bx = ct * b[0] + st * sf * b[1] + st * cf * b[2]
        by = cf * b[1] - sf * b[2]
        if math.hypot(bx, by) < 1e-6:
            return None
        # The horizontal field points (sin D, cos D) in (E, N), i.e. at angle pi/2 - D from East.
        return wrap_angle(math.pi / 2.0 - self._decl - math.atan2(by, bx))

    def fuse_mag(self, m: MagSample) -> None:
        if not self.aligned:
            self._align(m)
            return
        if m.t_s - self._last_mag_t < 1.0 / self.config.mag_fusion_rate_hz - 1e-6:
            return  # EKF2_MAG_RATE: fuse at most this often
        self._last_mag_t = m.t_s
        x = self.x
        phi, th, psi = x[6:9].tolist()
        psi_m = self._heading_from_mag(m.field_flu_gauss, phi, th)
        if psi_m is None:  # NaN, implausible strength, or a vertical field: no heading in it
            self.rejected["mag"] += 1
            return
        r = np.array([[self.config.heading_noise**2]])
        y = np.array([wrap_angle(psi_m - psi)])  # the heading residual, wrapped
        if not ekf_gate(self.P, self._h_yaw, r, y, self.config.heading_gate_sigma):
            self.rejected["mag"] += 1
            return
        ekf_update(x, self.P, self._corr, self._h_yaw, r, y)
        x[8] = wrap_angle(float(x[8]))
        self.fused["mag"] += 1

    def fuse_baro(self, b: BaroSample) -> None:
        if not self.aligned:
            return
        if not (math.isfinite(b.altitude_amsl_m) and math.isfinite(b.t_s)):
            self.rejected["baro"] += 1
            return
        z = b.altitude_amsl_m - self.frame.home_alt_m
        r = np.array([[self.config.baro_noise**2]])
        x = self.x
        y = np.array([z - (float(x[2]) + float(x[_BB]))])  # h x = z + b_baro
        if not ekf_gate(self.P, self._h_baro, r, y, self.config.gate_sigma):
            self.rejected["baro"] += 1
            if self._timed_out("baro", b.t_s):
                # Diverged from the baro: height to the baro (offset kept), vertical speed to
                # the last GPS velocity if there is one (else 0).
                x[2] = z - float(x[_BB])
                x[5] = self._last_gps_vz
                self._reset_states((2, 5), (self.config.baro_noise**2, self.config.gps_vel_noise**2))
                self.resets["baro"] += 1
            return
        self._reject_since["baro"] = None
        ekf_update(x, self.P, self._corr, self._h_baro, r, y)
        self.fused["baro"] += 1

    def fuse_gps(self, g: GpsSample) -> None:
        if not self.aligned or g.fix_type < 3:
            return
        try:
            pos = self.frame.to_local(g.lat_deg, g.lon_deg, g.alt_amsl_m)
        except (GeoError, TypeError, ValueError, OverflowError):
            self.rejected["gps"] += 1
            return
        if not (
            _finite3(g.velocity_ned_m_s)
            and _finite3(pos)
            and math.isfinite(g.t_s)
            and all(math.isfinite(v) for v in (g.eph_m, g.epv_m, g.speed_accuracy_m_s))
        ):
            self.rejected["gps"] += 1
            return
        vel = (g.velocity_ned_m_s[1], g.velocity_ned_m_s[0], -g.velocity_ned_m_s[2])
        z = np.array([pos[0], pos[1], pos[2], vel[0], vel[1], vel[2]])
        c = self.config
        sh, sv = max(g.eph_m, c.gps_pos_noise), max(g.epv_m, c.gps_pos_noise)
        svel = max(g.speed_accuracy_m_s, c.gps_vel_noise)
        r = np.diag([sh * sh, sh * sh, sv * sv, svel * svel, svel * svel, svel * svel])
        if self._last_gps_fused_t is None:
            self._last_gps_vz = vel[2]
            # First fix: start position and velocity from it (the filter was only aligned in
            # attitude), as EKF2 resets to GNSS when it starts using it.
            self.x[0:6] = z
            self._history.clear()
            self._last_gps_fused_t = g.t_s
            self.fused["gps"] += 1
            return
        past = self._state_at(g.t_s - c.gps_delay_s)
        if past is None:
            return
        y = z - past
        if not ekf_gate(self.P, self._h_gps, r, y, c.gate_sigma):
            self.rejected["gps"] += 1
            if self._timed_out("gps", g.t_s):  # diverged from GNSS: reset to it (EKF2)
                self.x[0:6] = z
                self._reset_states(range(6), np.diag(r).tolist())
                self._history.clear()
                self._last_gps_fused_t = g.t_s
                self.resets["gps"] += 1
            return
        self._reject_since["gps"] = None
        self._last_gps_vz = vel[2]
        # Innovation against the buffered past state, correction applied to the current state.
        # The buffered past moves with the same correction (kept as one cumulative offset, which
        # the update adds to), so the next delayed fusion compares against corrected past states.
        ekf_update(self.x, self.P, self._corr, self._h_gps, r, y)
        self._last_gps_fused_t = g.t_s
        self.fused["gps"] += 1

    def fuse_on_ground(self, t_s: float, ground_height_m: float = 0.0) -> None:
        """The vehicle stands on the ground (land detector: landed, motors idle or stopped).
        Fuse zero velocity and the height of the ground, `ground_height_m` (the home ground: the
        field is level, thesis Section 5.1; docs/sitl.md), as PX4's EKF2 fuses zero velocity and
        its on-ground height constraint while landed: a landed vehicle can neither sink into the
        field nor float above it (a first GPS fix 0.8 m high stayed in the height, absorbed by
        the baro offset, until the flight). At most `on_ground_rate_hz`; never gated (the land
        detector vouches for it)."""
        c = self.config
        if (
            not (self.aligned and math.isfinite(t_s) and math.isfinite(ground_height_m))
            or t_s - self._last_ground_t < 1.0 / c.on_ground_rate_hz - 1e-9
        ):
            return
        self._last_ground_t = t_s
        rows = 4
        h = self._h_ground
        x = self.x
        y = np.array([0.0 - x[3], 0.0 - x[4], 0.0 - x[5], ground_height_m - x[2]])  # z - h x
        r = np.diag([c.on_ground_vel_noise**2] * 3 + [c.on_ground_height_noise**2] * (rows - 3))
        ekf_update(x, self.P, self._corr, h, r, y)
        self.fused["ground"] += 1

    def _timed_out(self, sensor: str, t_s: float) -> bool:
        """Record a gate failure; True once they have lasted reset_timeout_s (then re-armed)."""
        since = self._reject_since[sensor]
        if since is None or not t_s >= since:
            self._reject_since[sensor] = t_s
            return False
        if t_s - since >= self.config.reset_timeout_s:
            self._reject_since[sensor] = None
            return True
        return False

    def _reset_states(self, idx: Iterable[int], variances: Iterable[float]) -> None:
        """Decorrelate states idx from the rest and give them these variances (after a reset)."""
        P = self.P
        for i, var in zip(idx, variances):
            P[i, :] = 0.0
            P[:, i] = 0.0
            P[i, i] = var

    def _state_at(self, t_s: float) -> np.ndarray | None:
        """(p, v) at t_s as corrected by every update since (linear interpolation between IMU
        times); None if the history does not reach back that far."""
        h = self._history
        if not h:
            return self.x[0:6].copy()
        past: np.ndarray | None
        if t_s <= h[0][0]:
            past = np.array(h[0][1])
        elif t_s >= h[-1][0]:
            past = np.array(h[-1][1])
        else:
            past = None
            for i in range(len(h) - 1, 0, -1):  # the delay is short: search from the end
                t0, t1 = h[i - 1][0], h[i][0]
                if t0 <= t_s <= t1:
                    a = (t_s - t0) / (t1 - t0) if t1 > t0 else 0.0
                    h0, h1 = np.array(h[i - 1][1]), np.array(h[i][1])
                    past = h0 + a * (h1 - h0)
                    break
            if past is None:
                return None
        return past + self._corr

    # -- output ----------------------------------------------------------------------------
    def state(self, t_s: float, rotor_speed_rad_s: Vec4 = (0.0, 0.0, 0.0, 0.0)) -> VehicleState:
        """The estimate at t_s: propagated from the last IMU time with the current velocity and
        rates (at most one IMU period, 4 ms), as a `VehicleState`."""
        px, py, pz, vx, vy, vz, phi, th, psi = self.x[0:9].tolist()
        dt = 0.0 if self._t is None else min(max(0.0, t_s - self._t), 0.05)
        rate = self._rate_lp or self._rate
        de = euler_rates(phi, th, rate)
        v = (vx, vy, vz)
        p = (px + vx * dt, py + vy * dt, pz + vz * dt)
        e = (phi + de[0] * dt, th + de[1] * dt, wrap_angle(psi + de[2] * dt))
        return VehicleState(t_s, p, v, e, de, rate, rotor_speed_rad_s)

    @property
    def x_vector(self) -> tuple[float, ...]:
        """The 16 states (module docstring's order), a copy."""
        return tuple(self.x.tolist())

    @property
    def covariance(self) -> np.ndarray:
        """The 16 x 16 state covariance, a copy."""
        return np.array(self.P, dtype=float)

    @property
    def gyro_bias(self) -> Vec3:
        xs = self.x
        return (float(xs[_BG]), float(xs[_BG + 1]), float(xs[_BG + 2]))

    @property
    def accel_bias(self) -> Vec3:
        xs = self.x
        return (float(xs[_BA]), float(xs[_BA + 1]), float(xs[_BA + 2]))


def _bounded3(v: Vec3, limit: float) -> bool:
    return abs(v[0]) <= limit and abs(v[1]) <= limit and abs(v[2]) <= limit


def _finite3(v: Vec3) -> bool:
    try:
        return len(v) == 3 and math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])
    except TypeError:
        return False
