"""Closed-loop flights: every controller tracks the thesis's three trajectories on both plants.

The bounds are loose enough to hold on any machine and tight enough that a sign error, a lost
feed-forward or a limit cycle fails them. The ITAE of each flight is printed (pytest -s) and is
the number `flightcore compare --trajectory T --plant P --controllers stsmc,smc,pid` reports.
"""

from __future__ import annotations

import numpy as np
import pytest

from flightcore.experiment import FlightSpec, fly

CONTROLLERS = ("stsmc", "smc", "pid")
PLANTS = ("thesis", "full")

# max |position error| (m) after the start-up transient (the spirals start at rest with the
# reference already moving at 1 m/s), and over the whole flight
SETTLED_S = {"spiral-infinity": 8.0, "spiral-cylinder": 8.0, "square": 0.0}
SETTLED_MAX_M = {"stsmc": 0.03, "smc": 0.05, "pid": 0.1}
WHOLE_MAX_M = 0.4
ATT_MAX_RAD = 0.4  # |attitude - its set-point|
ITAE_POS_MAX = {
    "spiral-infinity": {"stsmc": 3.0, "smc": 5.0, "pid": 40.0},
    "spiral-cylinder": {"stsmc": 3.0, "smc": 5.0, "pid": 25.0},
    "square": {"stsmc": 15.0, "smc": 45.0, "pid": 60.0},
}


def check_flight(controller: str, plant: str, trajectory: str) -> dict:
    r = fly(FlightSpec(controller=controller, plant=plant, trajectory=trajectory))
    log = r.log
    assert log.fault_ticks == 0, log.first_fault
    e = log.state6 - log.ref6
    e[:, 5] = (e[:, 5] + np.pi) % (2 * np.pi) - np.pi
    settled = log.t >= SETTLED_S[trajectory]
    pos_settled = np.abs(e[settled, :3]).max()
    assert pos_settled < SETTLED_MAX_M[controller], pos_settled
    assert np.abs(e[:, :3]).max() < WHOLE_MAX_M
    assert np.abs(e[:, 3:]).max() < ATT_MAX_RAD
    assert np.isfinite(log.u).all()
    w = log.omega_cmd
    assert (w >= 50.0 - 1e-9).all() and (w <= 385.0 + 1e-9).all()
    itae = r.metrics.itae
    assert itae["x"] + itae["y"] + itae["z"] < ITAE_POS_MAX[trajectory][controller]
    print(
        f"\nITAE {controller:6s} {plant:6s} {trajectory:16s} "
        + " ".join(f"{a}={v:.3f}" for a, v in itae.items())
    )
    return itae


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("trajectory", ("spiral-infinity", "spiral-cylinder"))
def test_spirals(controller, plant, trajectory):
    check_flight(controller, plant, trajectory)


@pytest.mark.slow
@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_square_survey(controller, plant):
    check_flight(controller, plant, "square")


def test_stsmc_beats_smc_on_the_thesis_comparison_case():
    """Table 6.2's case (spiral cylinder, 30 s): with the same surface and the same tuning
    budget, STSMC has lower ITAE than SMC in every axis on the thesis plant."""
    s = fly(FlightSpec("stsmc", "thesis", "spiral-cylinder")).metrics.itae
    m = fly(FlightSpec("smc", "thesis", "spiral-cylinder")).metrics.itae
    assert all(s[a] < m[a] for a in s), (s, m)
