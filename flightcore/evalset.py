"""Training and held-out flight sets for tuning controllers fairly (issue 13), and the one
objective every controller's search scores (`training_score`).

A `Case` is one lockstep flight: a scenario or trajectory, a plant, the true mass, and
optionally an estimate-noise seed and a gusty-wind seed. Both searches (the fixed-gain STSMC,
`python -m flightcore.control.tune stsmc --objective evalset`, and the fuzzy ranges,
`python -m flightcore.fuzzy.tune`) fly TRAINING only; HELD_OUT (different trajectories, seeds,
masses and winds, never flown by a search) is what `make reproduce` judges them on.

Estimate noise (`EstimateNoise`, `NoisyStateController`): the controller sees the true state
plus noise shaped like the `sitl run` EKF's error (measured there, px4-sitl sensor noise, seed 3,
6 m square in 2 m/s wind: position error 0.07 m / velocity 0.04 m/s / attitude 0.002 rad, all
slowly varying, so first-order Gauss-Markov with 1-2 s correlation; rates carry the gyro's
white noise, 8.7e-4 rad/s/sqrt(Hz) at the 250 Hz IMU rate = 0.014 rad/s). It is a cheap stand-in
for the EKF so a search can see noise; the EKF itself is flown by `sitl run` (docs/reproduction.md).
Gusty wind (`GustWind`): a mean force from a seeded direction plus Gauss-Markov gusts, on the
plant's disturbance input.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, cast

from flightcore.metrics import AXES, Metrics, compute_metrics
from flightcore.types import Reference, Vec3, VehicleState, Wrench

if TYPE_CHECKING:
    from flightcore.control.base import ControlOutput
    from flightcore.experiment import FlightResult
    from flightcore.ports import Disturbance


@dataclass(frozen=True, slots=True)
class EstimateNoise:
    """Noise on the state a controller sees (units in the names; tau = correlation time)."""

    position_sigma_m: float = 0.07
    position_tau_s: float = 2.0
    velocity_sigma_m_s: float = 0.04
    velocity_tau_s: float = 1.0
    attitude_sigma_rad: float = 0.002
    attitude_tau_s: float = 1.0
    rate_sigma_rad_s: float = 0.014  # white, per sample
    sample_hz: float = 250.0  # the EKF's prediction / IMU rate


class _GaussMarkov:
    """x' = -x/tau + w, stationary sigma, exact discretisation at a fixed step."""

    __slots__ = ("phi", "q", "rng", "x")

    def __init__(self, sigma: float, tau_s: float, dt_s: float, rng: random.Random) -> None:
        self.phi = math.exp(-dt_s / tau_s) if tau_s > 0.0 else 0.0
        self.q = sigma * math.sqrt(1.0 - self.phi * self.phi)
        self.rng = rng
        self.x = rng.gauss(0.0, sigma)

    def step(self) -> float:
        self.x = self.phi * self.x + self.q * self.rng.gauss(0.0, 1.0)
        return self.x


class NoisyStateController:
    """Wraps a controller; `update` hands it the state plus `EstimateNoise` (seeded). Every
    other attribute is the wrapped controller's."""

    def __init__(self, inner: Any, noise: EstimateNoise, seed: int) -> None:
        self._inner = inner
        self._noise = noise
        self._seed = seed
        self._start()

    def _start(self) -> None:
        n, rng = self._noise, random.Random(self._seed)
        dt = 1.0 / n.sample_hz
        self._dt = dt
        self._pos = [_GaussMarkov(n.position_sigma_m, n.position_tau_s, dt, rng) for _ in range(3)]
        self._vel = [_GaussMarkov(n.velocity_sigma_m_s, n.velocity_tau_s, dt, rng) for _ in range(3)]
        self._att = [_GaussMarkov(n.attitude_sigma_rad, n.attitude_tau_s, dt, rng) for _ in range(3)]
        self._rng = rng
        self._next_t = -math.inf
        self._cur: tuple[float, ...] = (0.0,) * 15

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def reset(self, state: VehicleState | None = None) -> None:
        self._start()
        self._inner.reset(state)

    def update(self, ref: Reference, state: VehicleState, t_s: float) -> ControlOutput:
        if t_s >= self._next_t:
            g, s = self._rng.gauss, self._noise.rate_sigma_rad_s
            self._cur = (
                *(f.step() for f in self._pos),
                *(f.step() for f in self._vel),
                *(f.step() for f in self._att),
                *(s * g(0.0, 1.0) for _ in range(6)),
            )
            self._next_t = (t_s if self._next_t == -math.inf else self._next_t) + self._dt
        c = self._cur
        p, v, e, er, br = (
            state.position_m,
            state.velocity_m_s,
            state.euler_rad,
            state.euler_rate_rad_s,
            state.body_rate_rad_s,
        )
        seen = replace(
            state,
            position_m=(p[0] + c[0], p[1] + c[1], p[2] + c[2]),
            velocity_m_s=(v[0] + c[3], v[1] + c[4], v[2] + c[5]),
            euler_rad=(e[0] + c[6], e[1] + c[7], e[2] + c[8]),
            euler_rate_rad_s=(er[0] + c[9], er[1] + c[10], er[2] + c[11]),
            body_rate_rad_s=(br[0] + c[12], br[1] + c[13], br[2] + c[14]),
        )
        out: ControlOutput = self._inner.update(ref, seen, t_s)
        return out


class GustWind:
    """Wind as a force on the vehicle (world frame, N): a mean of `mean_n` from a seeded compass
    direction plus horizontal Gauss-Markov gusts (sigma `gust_n`, correlation `tau_s`), tabulated
    at 100 Hz so the force is a pure function of t (the plant may sample it at any time)."""

    def __init__(
        self, seed: int, duration_s: float, mean_n: float = 0.2, gust_n: float = 0.1, tau_s: float = 1.0
    ) -> None:
        rng = random.Random(10_000 + seed)
        heading = rng.uniform(0.0, 2.0 * math.pi)
        self._mean = (mean_n * math.cos(heading), mean_n * math.sin(heading))
        self._dt = 0.01
        gx, gy = (_GaussMarkov(gust_n, tau_s, self._dt, rng) for _ in range(2))
        n = int(duration_s / self._dt) + 2
        self._g = [(gx.step(), gy.step()) for _ in range(n)]

    def __call__(self, t_s: float) -> Wrench:
        k = min(max(int(t_s / self._dt), 0), len(self._g) - 1)
        gx, gy = self._g[k]
        return Wrench((self._mean[0] + gx, self._mean[1] + gy, 0.0))


@dataclass(frozen=True, slots=True)
class Case:
    """One flight of a set. mass_kg: the plant's true mass (the controller keeps 0.65 kg)."""

    name: str
    plant: str
    trajectory: str
    duration_s: float
    mass_kg: float | None = None
    noise_seed: int | None = None
    wind_seed: int | None = None
    disturbance: str | None = None

    def describe(self) -> str:
        parts = [self.trajectory, f"{self.duration_s:g} s", self.plant]
        if self.mass_kg is not None:
            parts.append(f"{self.mass_kg:g} kg")
        if self.noise_seed is not None:
            parts.append(f"estimate noise seed {self.noise_seed}")
        if self.wind_seed is not None:
            parts.append(f"gusty wind seed {self.wind_seed}")
        if self.disturbance:
            parts.append(f"disturbance {self.disturbance}")
        return ", ".join(parts)


# Training: the spiral cylinder (Table 6.2's case), 20 s (the search's flights are kept short),
# both plants, the 1.0 kg vehicle, and one noisy, windy flight so a search sees noise.
TRAINING: tuple[Case, ...] = (
    Case("train-thesis", "thesis", "spiral-cylinder", 20.0),
    Case("train-full", "full", "spiral-cylinder", 20.0),
    Case("train-full-heavy", "full", "spiral-cylinder", 20.0, mass_kg=1.0),
    Case("train-full-noisy", "full", "spiral-cylinder", 20.0, noise_seed=1, wind_seed=1),
)


def _held_out(plant: str) -> tuple[Case, ...]:
    k = 0 if plant == "thesis" else 100  # different seeds on each plant too
    return (
        Case(f"{plant}-infinity", plant, "spiral-infinity", 20.0),
        Case(
            f"{plant}-infinity-0.85kg-noisy",
            plant,
            "spiral-infinity",
            20.0,
            mass_kg=0.85,
            noise_seed=11 + k,
            wind_seed=11 + k,
        ),
        Case(f"{plant}-infinity-1.1kg-windy", plant, "spiral-infinity", 20.0, mass_kg=1.1, wind_seed=12 + k),
        Case(f"{plant}-square-noisy", plant, "square", 30.0, noise_seed=13 + k, wind_seed=13 + k),
        Case(f"{plant}-square-pushed-0.75kg", plant, "square", 25.0, mass_kg=0.75, disturbance="thesis"),
        Case(f"{plant}-hover-noisy-windy", plant, "hover", 10.0, noise_seed=14 + k, wind_seed=14 + k),
    )


HELD_OUT: tuple[Case, ...] = _held_out("thesis") + _held_out("full")


def fly_case(controller: str, options: Mapping[str, Any], case: Case) -> FlightResult:
    """Fly one case; returns the FlightResult (metrics over the whole flight)."""
    from flightcore.experiment import FlightResult, FlightSpec, build
    from flightcore.loop import simulate
    from flightcore.scenarios import load_disturbance

    spec = FlightSpec(
        controller=controller,
        plant=case.plant,
        trajectory=case.trajectory,
        duration_s=case.duration_s,
        true_mass_kg=case.mass_kg,
        controller_options=dict(options),
    ).resolved()
    plant, ctrl, trajectory, _ = build(spec)
    winds = []
    if case.disturbance:
        winds.append(load_disturbance(case.disturbance))
    if case.wind_seed is not None:
        winds.append(GustWind(case.wind_seed, case.duration_s))
    disturbance = None
    if len(winds) == 1:
        disturbance = winds[0]
    elif winds:

        def disturbance(t_s: float, _w: tuple[Disturbance, ...] = tuple(winds)) -> Wrench:
            fs = [w(t_s) for w in _w]
            return Wrench(
                cast(Vec3, tuple(sum(f.force_world_n[i] for f in fs) for i in range(3))),
                cast(Vec3, tuple(sum(f.torque_body_nm[i] for f in fs) for i in range(3))),
            )

    flown = ctrl if case.noise_seed is None else NoisyStateController(ctrl, EstimateNoise(), case.noise_seed)
    log = simulate(
        plant,
        flown,
        trajectory,
        case.duration_s,
        spec.plant_rate_hz,
        disturbance=disturbance,
        plant_name=case.plant,
    )
    return FlightResult(spec, log, compute_metrics(log.t, log.state6, log.ref6, log.u), ctrl)


def case_summary(res: FlightResult) -> dict[str, Any]:
    m: Metrics = res.metrics
    return {
        "itae": dict(m.itae),
        "tv_per_s": {u: c["tv_per_s"] for u, c in m.chattering.items()},
        "fault_ticks": res.log.fault_ticks,
    }


def reference_summaries(cases: tuple[Case, ...] = TRAINING) -> dict[str, dict[str, Any]]:
    """The gains.toml fixed-gain STSMC on every case: the yardstick `training_score` divides by
    (the same for every controller searched)."""
    return {c.name: case_summary(fly_case("stsmc", {}, c)) for c in cases}


def training_score(
    controller: str,
    options: Mapping[str, Any],
    refs: Mapping[str, Mapping[str, Any]],
    cases: tuple[Case, ...] = TRAINING,
) -> tuple[float, dict[str, Any]]:
    """The shared objective (lower is better), the same for every controller:

    sum over cases and axes of  log(ITAE / ITAE_ref) + 2 max(0, log(ITAE / ITAE_ref))
    + sum over cases and inputs U1-U4 of  3 max(0, log(TV/s / TV/s_ref)),
    ref = the gains.toml STSMC on the same case. Log ratios weigh every axis alike (psi's ITAE
    is 100x smaller than y's); the hinges make an axis or an input that gets worse than the
    reference cost more than an equal improvement earns, so no axis is traded away and chattering
    (the EKF's noise through the gains) is held at the reference's level. A fault or a
    non-finite number scores +inf."""
    j = 0.0
    info: dict[str, Any] = {}
    for case in cases:
        s = case_summary(fly_case(controller, options, case))
        info[case.name] = s
        ref = refs[case.name]
        if s["fault_ticks"] or not all(math.isfinite(v) for v in s["itae"].values()):
            return math.inf, info
        for a in AXES:
            r = math.log(max(s["itae"][a], 1e-12) / max(ref["itae"][a], 1e-12))
            j += r + 2.0 * max(0.0, r)
        for u, tv in s["tv_per_s"].items():
            j += 3.0 * max(0.0, math.log(max(tv, 1e-12) / max(ref["tv_per_s"][u], 1e-12)))
    return j, info
