"""Plant step cost: `plant_step_benchmark()` -> steps per wall second for both plants.

Each plant hovers at 5 m with a slightly uneven command (so no term is trivially zero) and takes
1 ms steps; the figure is the median of `repeats` timed runs. `benchmarks.suite` prints it
(`make bench`); run this module directly for the plants alone: `python -m benchmarks.plant`.
"""

from __future__ import annotations

import statistics
import time

from flightcore.mixer import Mixer
from flightcore.params import VehicleParams
from flightcore.types import VehicleState
from sitl.plant.rigid_body import RigidBodyPlant
from sitl.plant.thesis import ThesisPlant


def _steps_per_s(plant_cls: type, params: VehicleParams, steps: int, repeats: int) -> float:
    omega = Mixer(params).inverse(params.weight_n, 1e-4, -1e-4, 1e-5)
    rates = []
    for _ in range(repeats):
        plant = plant_cls(params)
        plant.reset(VehicleState.at_rest((0.0, 0.0, 5.0), rotor_speed_rad_s=omega))
        t0 = time.perf_counter()
        for _ in range(steps):
            plant.step(omega, 0.001)
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def plant_step_benchmark(steps: int = 20_000, repeats: int = 5) -> dict[str, float]:
    """Median steps/s of a 1 ms step: {"thesis": ..., "full": ...} (x1e-3 = times real time)."""
    params = VehicleParams()
    return {
        "thesis": _steps_per_s(ThesisPlant, params, steps, repeats),
        "full": _steps_per_s(RigidBodyPlant, params, steps, repeats),
    }


def main() -> None:
    from tabulate import tabulate

    res = plant_step_benchmark()
    rows = [[name, f"{r:,.0f}", f"{1e6 / r:.1f}", f"{r / 1000:.0f}x"] for name, r in res.items()]
    print(tabulate(rows, headers=["plant", "steps/s (1 ms step)", "us/step", "real time at 1 kHz"]))


if __name__ == "__main__":
    main()
