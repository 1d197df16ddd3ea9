"""One named flight, from names to numbers: build the plant (by entry point) and the controller
(by registry name), fly the trajectory or scenario in lockstep, compute the metrics.

The CLI (`flightcore sim`, `flightcore compare`), the benchmark and the reproduction report all
fly through `fly`, so a number printed by one is the number the others print.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from flightcore.control.base import Controller
from flightcore.control.registry import make_controller
from flightcore.loop import SimLog, check_loop_rates, simulate
from flightcore.metrics import Metrics, compute_metrics
from flightcore.params import ParameterError, VehicleParams
from flightcore.ports import Disturbance, Plant, Trajectory, load_plant_class
from flightcore.scenarios import DEFAULT_DURATION_S, get_scenario, load_disturbance, make_trajectory

PLANTS = ("thesis", "full")
# Up-front limits of one flight (issue 16 #16). The flight is held in memory for its metrics
# (~1.1 kB per plant tick, measured with `/usr/bin/time -v flightcore sim`): at most MAX_SIM_TICKS
# plant ticks (600 s at 1 kHz, ~0.7 GB); plant rates up to MAX_PLANT_RATE_HZ (100x the thesis's
# 1 kHz). The CSV log is written every LOG_CHUNK_S of simulated time while flying.
MAX_SIM_TICKS = 600_000
MAX_PLANT_RATE_HZ = 100_000.0
LOG_CHUNK_S = 10.0


@dataclass(frozen=True)
class FlightSpec:
    """What to fly. Exactly one of trajectory / scenario; the scenario fixes trajectory,
    duration, disturbance and true mass unless duration_s / disturbance / true_mass_kg are given.
    """

    controller: str = "stsmc"
    plant: str = "thesis"
    trajectory: str | None = None
    scenario: str | None = None
    duration_s: float | None = None
    disturbance: str | None = None
    true_mass_kg: float | None = None  # the plant's mass; the controller keeps params' mass
    params: VehicleParams = field(default_factory=VehicleParams)
    plant_rate_hz: float = 1000.0
    inner_rate_hz: float | None = None
    outer_rate_hz: float | None = None
    controller_options: dict[str, Any] = field(default_factory=dict)

    def resolved(self) -> FlightSpec:
        """Validate, and fill what the scenario (or the trajectory's default) decides."""
        if (self.trajectory is None) == (self.scenario is None):
            raise ValueError("give exactly one of a trajectory or a scenario")
        for name in ("duration_s", "true_mass_kg"):
            v = getattr(self, name)
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0.0
            ):
                raise ValueError(f"{name.replace('_', ' ')}: must be a positive finite number, got {v!r}")
        if self.plant not in PLANTS:
            load_plant_class(self.plant)  # raises with the list of registered plants
        rate = self.plant_rate_hz
        if (
            isinstance(rate, bool)
            or not isinstance(rate, (int, float))
            or not 0.0 < rate <= MAX_PLANT_RATE_HZ
        ):
            raise ValueError(f"plant rate {rate!r} Hz: must be a number in (0, {MAX_PLANT_RATE_HZ:g}] Hz")
        return _check_ticks(self._with_defaults())

    def _with_defaults(self) -> FlightSpec:
        if self.scenario is not None:
            sc = get_scenario(self.scenario)
            return _replace(
                self,
                duration_s=self.duration_s or sc.duration_s,
                disturbance=self.disturbance if self.disturbance is not None else sc.disturbance,
                true_mass_kg=self.true_mass_kg if self.true_mass_kg is not None else sc.true_mass_kg,
            )
        make_trajectory(self.trajectory)  # type: ignore[arg-type]  # raises if unknown
        assert self.trajectory is not None  # refused just above
        return _replace(self, duration_s=self.duration_s or DEFAULT_DURATION_S[self.trajectory])

    @property
    def label(self) -> str:
        return self.scenario or self.trajectory or "?"


# (plant, controller, trajectory, disturbance) of a resolved spec
Built = tuple[Plant, Controller, Trajectory, Disturbance | None]


def _check_ticks(spec: FlightSpec) -> FlightSpec:
    assert spec.duration_s is not None  # filled in by _with_defaults
    ticks = spec.duration_s * spec.plant_rate_hz
    if round(ticks) < 2:
        raise ValueError(
            f"{spec.duration_s:g} s at {spec.plant_rate_hz:g} Hz is {ticks:.3g} plant ticks; the "
            f"metrics need at least 2: fly a longer --duration"
        )
    if ticks > MAX_SIM_TICKS:
        raise ValueError(
            f"{spec.duration_s:g} s at {spec.plant_rate_hz:g} Hz is {ticks:.3g} plant ticks, "
            f"more than the {MAX_SIM_TICKS} one flight may have (~1.1 kB each in memory); "
            f"fly a shorter --duration or a lower --plant-rate"
        )
    return spec


def preflight(spec: FlightSpec) -> tuple[FlightSpec, Built]:
    """Everything `fly` would refuse, refused now: the resolved spec, and (plant, controller,
    trajectory, disturbance) built with the controller's rates set and checked against the plant
    rate. Raises ValueError (ParameterError for an unflyable vehicle) naming the problem."""
    spec = spec.resolved()
    plant, controller, trajectory, disturbance = build(spec)
    check_loop_rates(controller, spec.plant_rate_hz, spec.inner_rate_hz, spec.outer_rate_hz)
    return spec, (plant, controller, trajectory, disturbance)


def _replace(spec: FlightSpec, **changes: Any) -> FlightSpec:
    from dataclasses import replace

    return replace(spec, **changes)


@dataclass
class FlightResult:
    spec: FlightSpec
    log: SimLog
    metrics: Metrics
    controller: Any = None  # the controller as it ended the flight (its estimates, its gains)

    def summary(self) -> dict[str, Any]:
        """The `flightcore sim --json` object."""
        d = self.metrics.to_dict()
        log = self.log
        d["sim_time_s"] = log.sim_time_s
        d["wall_time_s"] = log.wall_time_s
        d["realtime_factor"] = log.sim_time_s / log.wall_time_s if log.wall_time_s > 0 else None
        d["controller"] = self.spec.controller
        d["plant"] = self.spec.plant
        d["trajectory"] = self.spec.trajectory
        d["scenario"] = self.spec.scenario
        d["disturbance"] = self.spec.disturbance
        d["true_mass_kg"] = self.spec.true_mass_kg or self.spec.params.mass_kg
        d["controller_mass_kg"] = self.spec.params.mass_kg
        d["rates_hz"] = {
            "plant": log.meta["plant_rate_hz"],
            "outer": log.meta["outer_rate_hz"],
            "inner": log.meta["inner_rate_hz"],
        }
        d["fault_ticks"] = log.fault_ticks
        d["first_fault"] = log.first_fault
        d["final_mass_used_kg"] = float(log.mass_kg[-1]) if len(log.mass_kg) else None
        return d


def build(spec: FlightSpec) -> Built:
    """(plant, controller, trajectory, disturbance) for a resolved spec."""
    params = spec.params
    try:
        true_params = params if spec.true_mass_kg is None else params.with_mass(spec.true_mass_kg)
    except ParameterError as exc:
        raise ParameterError(f"true mass {spec.true_mass_kg:g} kg cannot be flown: {exc}") from None
    plant = load_plant_class(spec.plant)(true_params)
    options = dict(spec.controller_options)
    controller = make_controller(spec.controller, params, **options)
    if spec.scenario is not None:
        trajectory = get_scenario(spec.scenario).trajectory(spec.duration_s)
    else:
        trajectory = make_trajectory(spec.trajectory, spec.duration_s)  # type: ignore[arg-type]
    disturbance = load_disturbance(spec.disturbance) if spec.disturbance else None
    return plant, controller, trajectory, disturbance


def fly(
    spec: FlightSpec, progress: bool | None = False, log_sink: Callable[[SimLog], None] | None = None
) -> FlightResult:
    """Fly one spec and compute its metrics (metrics over the whole logged flight); `log_sink`
    gets the log block by block (every LOG_CHUNK_S simulated) while it flies."""
    spec, (plant, controller, trajectory, disturbance) = preflight(spec)
    log = simulate(
        plant,
        controller,
        trajectory,
        spec.duration_s,
        spec.plant_rate_hz,
        inner_rate_hz=spec.inner_rate_hz,
        outer_rate_hz=spec.outer_rate_hz,
        disturbance=disturbance,
        progress=progress,
        plant_name=spec.plant,
        on_chunk=log_sink,
        chunk_s=LOG_CHUNK_S,
    )
    metrics = compute_metrics(log.t, log.state6, log.ref6, log.u)
    return FlightResult(spec, log, metrics, controller)
