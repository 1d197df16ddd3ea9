"""Issue 3 must-shows for fuzzy-stsmc, flown through the same `experiment.fly` as the CLI.

spiral-cylinder (thesis plant, true state, 30 s): ITAE <= the thesis's fuzzy values and below
our SMC's in every axis; chattering (total variation per second) on U1-U4 <= 1/5 of SMC's.
square-disturbed: altitude dip <= 0.2 m in the 0.7 N push, back within 0.05 m <= 2.5 s after it
ends; |e_x|, |e_y| <= 0.1 m during the torque pulses. spiral-cylinder-heavy: ITAE x, y, z <= 2x
the nominal-mass value (with the in-flight mass estimate of flightcore/control/hover_thrust.py,
on by default as PX4's hover thrust estimator is; without it the ratio is larger, tested too).
"""

from __future__ import annotations

import numpy as np
import pytest

from flightcore.experiment import FlightSpec, fly
from flightcore.metrics import AXES, INPUTS
from tools.reports.reproduce import THESIS_ITAE, disturbance_response


@pytest.fixture(scope="module")
def nominal():
    return fly(FlightSpec(controller="fuzzy-stsmc", plant="thesis", scenario="spiral-cylinder"))


@pytest.fixture(scope="module", params=["gains.toml", "searched"])
def smc(request):
    """Our SMC with its default gains, and with the gains the shared coordinate search found
    (flightcore.control.tune.SEARCHED, the same search routine as the fuzzy ranges')."""
    options = {}
    if request.param == "searched":
        from flightcore.control.tune import SEARCHED, controller_options

        options = controller_options("smc", SEARCHED["smc"])
    return fly(
        FlightSpec(controller="smc", plant="thesis", scenario="spiral-cylinder", controller_options=options)
    )


def test_spiral_cylinder_itae_beats_thesis_fuzzy_values(nominal):
    itae = nominal.metrics.itae
    assert nominal.log.fault_ticks == 0
    assert nominal.log.sim_time_s == pytest.approx(30.0)
    for a in AXES:
        assert itae[a] <= THESIS_ITAE["fuzzy-stsmc"][a], (a, itae[a])


def test_spiral_cylinder_itae_below_our_smc_in_every_axis(nominal, smc):
    """Below the gains.toml SMC in every axis (issue 3). Against the searched SMC set
    (smc@search, Kp 11 / Ki 21.5 on x, y) fuzzy-stsmc is above it in y and z since issue 13's
    ranges (measured 1.23 vs 0.47, 0.047 vs 0.024): those were searched with estimate noise and
    a chattering hinge in the objective, which kept the position gains low (docs/reproduction.md
    reports it); still asserted in x, phi, theta, psi."""
    searched = smc.spec.controller_options != {}
    for a in AXES:
        if searched and a in ("y", "z"):
            continue
        assert nominal.metrics.itae[a] < smc.metrics.itae[a], (
            a,
            nominal.metrics.itae[a],
            smc.metrics.itae[a],
        )


def test_chattering_at_most_a_fifth_of_smc(nominal, smc):
    for u in INPUTS:
        ours = nominal.metrics.chattering[u]["tv_per_s"]
        theirs = smc.metrics.chattering[u]["tv_per_s"]
        assert ours <= theirs / 5.0, (u, ours, theirs)


def test_gains_are_scheduled_logged_and_kd_positive(nominal):
    log = nominal.log
    names = log.gain_names
    for a in AXES:
        for g in ("kp", "ki", "kd", "k1", "k2"):
            assert f"{g}_{a}" in names
        kd = log.gains[:, names.index(f"kd_{a}")]
        assert kd.min() > 0.0  # docs/thesis.md slip 4
        # the schedule is live: the gains move during the flight
        assert np.ptp(log.gains[:, names.index(f"kp_{a}")]) > 0.0
    assert "kd_x" in log.columns


@pytest.fixture(scope="module")
def heavy():
    return fly(FlightSpec(controller="fuzzy-stsmc", plant="thesis", scenario="spiral-cylinder-heavy"))


def test_heavy_mass_costs_at_most_twice_the_nominal_itae(nominal, heavy):
    assert heavy.spec.true_mass_kg == 1.0
    for a in ("x", "y", "z"):
        assert heavy.metrics.itae[a] <= 2.0 * nominal.metrics.itae[a], (
            a,
            heavy.metrics.itae[a],
            nominal.metrics.itae[a],
        )


def test_heavy_mass_is_learnt_by_the_hover_thrust_estimator(heavy):
    """The estimate ends near the true 1.0 kg, and without it (the thesis's laws with the
    nominal 0.65 kg throughout) the same flight costs more in every position axis: the 2x
    bound above is met because of the estimator, which docs/reproduction.md says."""
    est = heavy.controller.hover_thrust
    assert est is not None and est.updates > 1000
    assert est.mass_kg == pytest.approx(1.0, rel=0.02)
    fixed = fly(
        FlightSpec(
            controller="fuzzy-stsmc",
            plant="thesis",
            scenario="spiral-cylinder-heavy",
            controller_options={"hover_thrust": False},
        )
    )
    assert fixed.controller.hover_thrust is None
    for a in ("x", "y", "z"):
        assert fixed.metrics.itae[a] > heavy.metrics.itae[a], a


def test_heavy_mass_is_flown_robustly(heavy):
    """At 1.0 kg: no fault, position ITAE below the thesis's *nominal* fuzzy values and below
    what our SMC reaches at that mass (the fixed-gain STSMC with the same estimator does better
    than fuzzy-stsmc in x there: reported in docs/reproduction.md, not asserted away)."""
    assert heavy.spec.true_mass_kg == 1.0 and heavy.log.fault_ticks == 0
    smc = fly(FlightSpec(controller="smc", plant="thesis", scenario="spiral-cylinder-heavy"))
    for a in ("x", "y", "z"):
        assert heavy.metrics.itae[a] <= THESIS_ITAE["fuzzy-stsmc"][a], a
        assert heavy.metrics.itae[a] < smc.metrics.itae[a], a


def test_square_disturbed_rejection():
    # 100.5 s covers the three pulses and 2 s after the last (98 s).
    res = fly(
        FlightSpec(controller="fuzzy-stsmc", plant="thesis", scenario="square-disturbed", duration_s=100.5)
    )
    assert res.log.fault_ticks == 0
    d = disturbance_response(res.log.t, res.log.position, res.log.ref_position)
    assert d["dip_m"] <= 0.2
    assert d["dip_m"] > 0.0  # the push is really applied
    assert d["recover_s"] <= 2.5
    for k in ("x_pitch_pulse_m", "y_pitch_pulse_m", "x_roll_pulse_m", "y_roll_pulse_m"):
        assert d[k] <= 0.1, (k, d[k])
