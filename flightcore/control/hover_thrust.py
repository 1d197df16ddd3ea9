"""Online mass (hover-thrust) estimate for the position loops: PX4's hover thrust estimator
(`mc_hover_thrust_estimator`, on by default since PX4 v1.12) in the form the thesis's model gives.

Why: every outer-loop law divides its acceleration demand by the vehicle's mass (eqs 4.19, 4.36,
4.53 and 4.111-4.123 multiply by m; eq. 3.58 adds m g). Flown with the wrong mass (the issue-3
`spiral-cylinder-heavy` case: 1.0 kg flown as 0.65 kg) the hover thrust is 35 % short, which the
z integrals must learn, and, worse, every horizontal and vertical acceleration the vehicle gets is
0.65 of the one asked for: a persistent loss of loop gain and feed-forward that no integral
removes. PX4 solves the same problem by estimating the hover thrust in flight and scaling its
thrust setpoints by it; this is that estimator.

Model (eq. 3.48, the thesis plant's vertical axis; the rigid-body plant adds drag):

    z'' + g = theta * Tz,       Tz = U1 cos(phi) cos(theta_pitch)   (N),   theta = 1 / m   (1/kg)

linear in the unknown theta. z'' is not measured; differentiating the velocity would amplify its
noise, so both sides go through the same first-order filter F(s) = 1 / (tau s + 1) (a "filtered
regressor"): y = F(s) s vz + g = (vz - F vz) / tau + g and h = F Tz, and y = theta h holds for
the filtered signals as it does for the raw ones (theta is constant and F is linear), while the
few-millisecond mismatch between the thrust the rotors made and the one the state reports is
smoothed out. A scalar Kalman filter tracks theta as a random walk:

    predict: P += q dt;   update: k = P h / (h^2 P + r),  theta += k * clip(y - theta h, 3 sigma),
    P *= 1 - k h

and the mass the laws use is m = 1 / theta, kept within [min_mass_frac, max_mass_frac] of the
nominal mass. No update while the land detector says landed (the ground holds the vehicle up, so
z'' + g = theta Tz does not hold; PX4's estimator also runs only in the air) nor for `warmup_s`
after leaving the ground (the filters restart there mid-acceleration), while the thrust is
below min_thrust_frac of the estimated hover thrust (idling, spooling up or cut), or on a
non-finite input (the sample is dropped, the estimate is kept).
"""

from __future__ import annotations

import math
from dataclasses import replace

from flightcore.control.gains import GainError, GainSet, HoverThrustConfig
from flightcore.jit import kernel


@kernel
def hover_thrust_step(
    theta: float,
    var: float,
    vz_f: float,
    filtering: bool,
    tz_f: float,
    warmup_left_s: float,
    vz_m_s: float,
    thrust_vertical_n: float,
    dt_s: float,
    tau: float,
    gravity_m_s2: float,
    min_thrust_frac: float,
    walk: float,
    accel_noise_m_s2: float,
    innovation_clip_sigma: float,
    theta_lo: float,
    theta_hi: float,
) -> tuple[float, float, float, bool, float, float, int]:
    """One sample of the estimator (module docstring): the new (theta, var, vz_f, filtering,
    tz_f, warmup_left_s) and what happened: 0 used, 1 rejected (non-finite), 2 filters
    (re)started, 3 warming up, 4 thrust too low. filtering = False: the filters are not
    started (vz_f, tz_f are then ignored). The one implementation: `HoverThrustEstimator.update`
    and the compiled flight call it."""
    if not (
        math.isfinite(vz_m_s) and math.isfinite(thrust_vertical_n) and math.isfinite(dt_s) and dt_s > 0.0
    ):
        return theta, var, vz_f, filtering, tz_f, warmup_left_s, 1
    if not filtering:  # (re)start the filters at this sample
        return theta, var, vz_m_s, True, thrust_vertical_n, warmup_left_s, 2
    a = dt_s / (tau + dt_s)  # backward-Euler step of F(s)
    vz_f += a * (vz_m_s - vz_f)
    tz_f += a * (thrust_vertical_n - tz_f)
    if warmup_left_s > 0.0:  # after a restart_filter(): see there
        return theta, var, vz_f, True, tz_f, warmup_left_s - dt_s, 3
    if tz_f < min_thrust_frac * (gravity_m_s2 / theta):
        return theta, var, vz_f, True, tz_f, warmup_left_s, 4  # idling, cut or in free fall
    y = (vz_m_s - vz_f) / tau + gravity_m_s2  # F(s) s vz + g
    h = tz_f
    var = var + walk * walk * dt_s
    r = accel_noise_m_s2 * accel_noise_m_s2
    s = h * h * var + r
    innov = y - theta * h
    lim = innovation_clip_sigma * math.sqrt(s)
    innov = lim if innov > lim else (-lim if innov < -lim else innov)
    k = var * h / s
    theta = theta + k * innov
    var = var * (1.0 - k * h)
    theta = theta_lo if theta < theta_lo else (theta_hi if theta > theta_hi else theta)
    return theta, var, vz_f, True, tz_f, warmup_left_s, 0


class HoverThrustEstimator:
    """Scalar Kalman filter on theta = 1/m (module docstring). `mass_kg` is what the laws use."""

    __slots__ = (
        "_theta",
        "_theta_hi",
        "_theta_lo",
        "_tz_f",
        "_var",
        "_vz_f",
        "_warmup_left_s",
        "config",
        "gravity_m_s2",
        "nominal_mass_kg",
        "rejected",
        "updates",
    )

    def __init__(
        self, nominal_mass_kg: float, gravity_m_s2: float, config: HoverThrustConfig | None = None
    ) -> None:
        if not (math.isfinite(nominal_mass_kg) and nominal_mass_kg > 0.0):
            raise ValueError(f"nominal_mass_kg: must be > 0, got {nominal_mass_kg!r}")
        self.config = config if config is not None else HoverThrustConfig()
        self.nominal_mass_kg = float(nominal_mass_kg)
        self.gravity_m_s2 = float(gravity_m_s2)
        self._theta_lo = 1.0 / (self.config.max_mass_frac * nominal_mass_kg)
        self._theta_hi = 1.0 / (self.config.min_mass_frac * nominal_mass_kg)
        self.reset()

    def reset(self) -> None:
        """Back to the nominal mass with the initial uncertainty (a new flight)."""
        theta0 = 1.0 / self.nominal_mass_kg
        self._theta = theta0
        self._var = (self.config.initial_std_frac * theta0) ** 2
        self._vz_f: float | None = None
        self._tz_f = 0.0
        # A reset takes the state it is handed as the start (the lockstep runs start at rest in
        # equilibrium): the filters' start is consistent there and learning begins at once.
        self._warmup_left_s = 0.0
        self.updates = 0
        self.rejected = 0

    @property
    def mass_kg(self) -> float:
        return 1.0 / self._theta

    @property
    def hover_thrust_n(self) -> float:
        return self.gravity_m_s2 / self._theta

    @property
    def mass_std_kg(self) -> float:
        """1-sigma of the mass estimate (first order: sigma_theta / theta^2)."""
        return math.sqrt(self._var) / (self._theta * self._theta)

    def restart_filter(self) -> None:
        """Forget the regressor filters and learn again only `warmup_s` after they restart; keep
        the estimate. Called while landed: leaving the ground the vehicle is accelerating, and
        filters started then begin as if it were not (y = theta h holds only once that start has
        decayed)."""
        self._vz_f = None
        self._warmup_left_s = self.config.warmup_s

    def update(self, vz_m_s: float, thrust_vertical_n: float, dt_s: float) -> float:
        """One sample: world vertical velocity (m/s, up) and the vertical thrust Tz (N) acting
        now; returns the mass estimate (kg)."""
        cfg = self.config
        filtering = self._vz_f is not None
        theta, var, vz_f, filtering, tz_f, warm, what = hover_thrust_step(
            self._theta,
            self._var,
            self._vz_f if self._vz_f is not None else 0.0,
            filtering,
            self._tz_f,
            self._warmup_left_s,
            vz_m_s,
            thrust_vertical_n,
            dt_s,
            cfg.filter_tau_s,
            self.gravity_m_s2,
            cfg.min_thrust_frac,
            cfg.inv_mass_walk_per_kg_sqrt_s,
            cfg.accel_noise_m_s2,
            cfg.innovation_clip_sigma,
            self._theta_lo,
            self._theta_hi,
        )
        if what == 1:
            self.rejected += 1
            return self.mass_kg
        self._theta, self._var, self._tz_f, self._warmup_left_s = theta, var, tz_f, warm
        self._vz_f = vz_f if filtering else None
        if what == 0:
            self.updates += 1
        return self.mass_kg


def resolve_hover_thrust(option: HoverThrustConfig | bool | None, gains: GainSet) -> HoverThrustConfig:
    """A controller's `hover_thrust` option as a config (its `enabled` says on or off):
    None = the gain file's [hover_thrust]; True / False = the gain file's settings, on / off (so
    turning it on later, MPC_USE_HTE = 1, uses them); or a `HoverThrustConfig`."""
    if option is None:
        return gains.hover_thrust
    if option is True or option is False:
        return replace(gains.hover_thrust, enabled=option)
    if isinstance(option, HoverThrustConfig):
        return option
    raise GainError(f"hover_thrust: expected true, false or a HoverThrustConfig, got {option!r}")
