"""Wind: a steady mean wind plus gusts, acting on the vehicle as aerodynamic drag.

Gusts are Dryden-like: each axis is white noise through a first-order filter (a Gauss-Markov
process) with correlation time tau = L / V, L the turbulence scale length (MIL-F-8785C low-altitude
L_u ~ 200 m is for aircraft; a multicopter at 5 m over a field sees gust lengths of tens of metres)
and V the mean wind speed (tau >= 1 s), with rms `gust_m_s` (horizontal; vertical at half of it,
as low-altitude turbulence is anisotropic). Exact discretisation, so any step size gives the same
statistics; seeded numpy Generator, so a lockstep run repeats.

Force: F = c_lin (v_air) + c_quad |v_air| v_air with v_air = v_wind - v_vehicle (world frame).
Defaults: a 0.65 kg quad with ~0.03 m^2 frontal area, C_d ~ 1: 0.5 rho C_d A = 0.018 N s^2/m^2,
plus a small linear (rotor "H-force") term 0.05 N s/m. Use it with the plant's own
`linear_drag_n_s_m` = 0 so the drag is not counted twice.

Hooking it to a plant (whose Disturbance is `t -> Wrench`): the wrench needs the vehicle velocity,
so bind it to the plant's state:

    wind = WindModel.from_config(speed_m_s=3, from_deg=270, gust_m_s=1, seed=7)
    plant = ThesisPlant(params, disturbance=lambda t: wind.wrench(t, plant.state.velocity_m_s))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightcore.types import Vec3, Wrench


@dataclass(frozen=True, slots=True)
class WindParams:
    mean_enu_m_s: Vec3 = (0.0, 0.0, 0.0)  # wind velocity (where the air goes), ENU
    gust_m_s: float = 0.0  # horizontal gust rms
    gust_length_m: float = 30.0
    linear_drag_n_s_m: float = 0.05
    quadratic_drag_n_s2_m2: float = 0.018

    def __post_init__(self) -> None:
        vals = (
            *self.mean_enu_m_s,
            self.gust_m_s,
            self.gust_length_m,
            self.linear_drag_n_s_m,
            self.quadratic_drag_n_s2_m2,
        )
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
            raise ValueError(f"wind parameters must be finite numbers, got {self!r}")
        if (
            self.gust_m_s < 0
            or self.gust_length_m <= 0
            or self.linear_drag_n_s_m < 0
            or self.quadratic_drag_n_s2_m2 < 0
        ):
            raise ValueError(f"wind parameters out of range: {self!r}")


def wind_from_direction(speed_m_s: float, from_deg: float) -> Vec3:
    """Meteorological convention (the direction the wind blows FROM, clockwise from north) ->
    ENU velocity of the air. A west wind (270) blows towards the east: (+speed, 0, 0)."""
    to = math.radians(from_deg + 180.0)
    return (speed_m_s * math.sin(to), speed_m_s * math.cos(to), 0.0)


class WindModel:
    def __init__(self, params: WindParams = WindParams(), seed: int = 0) -> None:
        self.params = params
        self.rng = np.random.default_rng(seed)
        self._t: float | None = None
        speed = math.hypot(params.mean_enu_m_s[0], params.mean_enu_m_s[1])
        self.tau_s = max(1.0, params.gust_length_m / max(speed, 1.0))
        self._sigma = (params.gust_m_s, params.gust_m_s, 0.5 * params.gust_m_s)
        # start in the stationary distribution
        self._gust = [s * float(n) for s, n in zip(self._sigma, self.rng.normal(0.0, 1.0, 3))]

    @classmethod
    def from_config(
        cls, speed_m_s: float = 0.0, from_deg: float = 0.0, gust_m_s: float = 0.0, seed: int = 0, **kw: float
    ) -> WindModel:
        return cls(WindParams(wind_from_direction(speed_m_s, from_deg), gust_m_s, **kw), seed)

    def air_velocity(self, t_s: float) -> Vec3:
        """Wind velocity (mean + gust) at t_s; advances the gust process to t_s (time must not go
        backwards: a repeated or earlier t returns the current value)."""
        if self._t is None:
            self._t = t_s
        elif t_s > self._t:
            dt = t_s - self._t
            self._t = t_s
            a = math.exp(-dt / self.tau_s)
            b = math.sqrt(1.0 - a * a)
            n = self.rng.normal(0.0, 1.0, 3)
            self._gust = [a * g + b * s * float(k) for g, s, k in zip(self._gust, self._sigma, n)]
        m = self.params.mean_enu_m_s
        return (m[0] + self._gust[0], m[1] + self._gust[1], m[2] + self._gust[2])

    def wrench(self, t_s: float, velocity_world_m_s: Vec3) -> Wrench:
        w = self.air_velocity(t_s)
        rel = (w[0] - velocity_world_m_s[0], w[1] - velocity_world_m_s[1], w[2] - velocity_world_m_s[2])
        speed = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
        k = self.params.linear_drag_n_s_m + self.params.quadratic_drag_n_s2_m2 * speed
        return Wrench((k * rel[0], k * rel[1], k * rel[2]))


def plant_wind(plant, speed_m_s: float = 0.0, from_deg: float = 0.0, gust_m_s: float = 0.0, seed: int = 0):
    """A `flightcore.ports.Disturbance` (t_s -> Wrench) of this wind on `plant`: drag from the
    air velocity relative to the plant's current velocity. Registered as entry point
    `wheatcopter.wind` / `dryden`, so `flightcore sweep` can vary wind without importing sitl."""
    wind = WindModel.from_config(speed_m_s, from_deg, gust_m_s, seed=seed)
    return lambda t_s: wind.wrench(t_s, plant.state.velocity_m_s)
