"""Named flight scenarios of the thesis's Chapter 6: trajectory, duration, disturbance, true mass.

A scenario fixes what is flown and what the vehicle meets; the plant (thesis or full), the
controller and the outputs (--log, --json, --plot) stay free (issue 3, item 4).

| name                    | thesis            | trajectory                 | duration | disturbance | true mass |
|-------------------------|-------------------|----------------------------|----------|-------------|-----------|
| spiral-infinity         | Fig. 6.1-6.2      | X=1-cos t, Y=0.5 sin 2t    | 30 s     | -           | nominal   |
| square                  | Fig. 6.3-6.7      | Table 6.1 (cubic segments) | 200 s    | -           | nominal   |
| square-disturbed        | Fig. 6.8-6.10     | Table 6.1                  | 200 s    | thesis      | nominal   |
| spiral-cylinder         | Table 6.2         | X=1-cos t, Y=sin t, psi=sin t | 30 s  | -           | nominal   |
| spiral-cylinder-heavy   | Fig. 6.15-6.16    | spiral cylinder            | 30 s     | -           | 1.0 kg    |

"thesis" is the disturbance of Section 6.2.3 (0.7 N along -Z 15-22 s, -0.099 N m pitch 65-70 s,
-0.1 N m roll 90-98 s). Disturbance schedules live with the simulator and are found by entry
point (group `wheatcopter.disturbances`), like plants: flightcore never imports sitl.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from flightcore.ports import Disturbance, Trajectory
from flightcore.trajectory import Hover, SpiralCylinder, SpiralInfinity, square_survey

DISTURBANCE_GROUP = "wheatcopter.disturbances"


@dataclass(frozen=True, slots=True)
class Scenario:
    """What is flown: trajectory factory (takes the duration), duration, disturbance, true mass."""

    name: str
    description: str
    make_trajectory: Callable[[float], Trajectory]
    duration_s: float
    disturbance: str | None = None  # entry-point name in `wheatcopter.disturbances`
    true_mass_kg: float | None = None  # None: the plant has the controller's (nominal) mass

    def trajectory(self, duration_s: float | None = None) -> Trajectory:
        return self.make_trajectory(self.duration_s if duration_s is None else duration_s)


def _square(_duration_s: float) -> Trajectory:
    return square_survey()  # Table 6.1 fixes its own 200 s; --duration only cuts the flight


TRAJECTORIES: dict[str, Callable[[float], Trajectory]] = {
    "hover": lambda d: Hover((0.0, 0.0, 5.0), 0.0, d),
    "spiral-infinity": SpiralInfinity,
    "spiral-cylinder": SpiralCylinder,
    "square": _square,
}
DEFAULT_DURATION_S: dict[str, float] = {
    "hover": 10.0,
    "spiral-infinity": 30.0,
    "spiral-cylinder": 30.0,
    "square": 200.0,
}

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("spiral-infinity", "Fig. 6.1-6.2: spiral infinity, no disturbance", SpiralInfinity, 30.0),
        Scenario("square", "Fig. 6.3-6.7: square-wave survey (Table 6.1)", _square, 200.0),
        Scenario(
            "square-disturbed",
            "Fig. 6.8-6.10: square survey with the Section 6.2.3 pushes",
            _square,
            200.0,
            disturbance="thesis",
        ),
        Scenario("spiral-cylinder", "Table 6.2: spiral cylinder, 30 s", SpiralCylinder, 30.0),
        Scenario(
            "spiral-cylinder-heavy",
            "Fig. 6.15-6.16: spiral cylinder, true mass 1.0 kg, controller keeps 0.65 kg",
            SpiralCylinder,
            30.0,
            true_mass_kg=1.0,
        ),
    )
}


class ScenarioError(ValueError):
    """Unknown scenario, trajectory or disturbance name."""


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ScenarioError(f"unknown scenario {name!r}; scenarios: {', '.join(SCENARIOS)}") from None


def make_trajectory(name: str, duration_s: float | None = None) -> Trajectory:
    """A named trajectory ('hover', 'spiral-infinity', 'spiral-cylinder', 'square')."""
    if name not in TRAJECTORIES:
        raise ScenarioError(f"unknown trajectory {name!r}; trajectories: {', '.join(TRAJECTORIES)}")
    d = DEFAULT_DURATION_S[name] if duration_s is None else duration_s
    if not (isinstance(d, (int, float)) and math.isfinite(d) and d > 0):
        raise ScenarioError(f"duration must be a positive number of seconds, got {d!r}")
    return TRAJECTORIES[name](float(d))


def disturbance_names() -> tuple[str, ...]:
    from flightcore.ports import registered

    return tuple(sorted(registered(DISTURBANCE_GROUP)))


def load_disturbance(name: str) -> Disturbance:
    """The disturbance schedule registered as `name` (entry point returning t_s -> Wrench)."""
    from flightcore.ports import registered

    found = registered(DISTURBANCE_GROUP)
    if name not in found:
        raise ScenarioError(f"unknown disturbance {name!r}; registered: {', '.join(sorted(found)) or 'none'}")
    factory = found[name].load()
    disturbance: Disturbance = factory()
    return disturbance
