"""Scenario presets (issue 3 item 4) and the disturbance lookup by entry point."""

from __future__ import annotations

import pytest

from flightcore.experiment import FlightSpec
from flightcore.scenarios import SCENARIOS, ScenarioError, get_scenario, load_disturbance, make_trajectory


def test_every_scenario_resolves():
    expected = {
        "spiral-infinity": (30.0, None, None),
        "square": (200.0, None, None),
        "square-disturbed": (200.0, "thesis", None),
        "spiral-cylinder": (30.0, None, None),
        "spiral-cylinder-heavy": (30.0, None, 1.0),
    }
    assert set(SCENARIOS) == set(expected)
    for name, (dur, dist, mass) in expected.items():
        spec = FlightSpec(scenario=name).resolved()
        assert (spec.duration_s, spec.disturbance, spec.true_mass_kg) == (dur, dist, mass)
        assert get_scenario(name).trajectory().duration_s >= dur


def test_thesis_disturbance_schedule():
    d = load_disturbance("thesis")
    assert d(14.9).force_world_n == (0.0, 0.0, 0.0)
    assert d(15.0).force_world_n == (0.0, 0.0, -0.7)
    assert d(67.0).torque_body_nm == (0.0, -0.099, 0.0)
    assert d(95.0).torque_body_nm == (-0.1, 0.0, 0.0)
    assert d(98.0).torque_body_nm == (0.0, 0.0, 0.0)


def test_bad_names_and_specs():
    with pytest.raises(ScenarioError, match="unknown scenario"):
        get_scenario("everest")
    with pytest.raises(ScenarioError, match="unknown trajectory"):
        make_trajectory("loop-the-loop")
    with pytest.raises(ScenarioError, match="unknown disturbance"):
        load_disturbance("hurricane")
    with pytest.raises(ValueError, match="exactly one"):
        FlightSpec(trajectory="hover", scenario="square").resolved()
    with pytest.raises(ValueError, match="duration"):
        FlightSpec(trajectory="hover", duration_s=float("inf")).resolved()
    with pytest.raises(ValueError, match="true mass"):
        FlightSpec(trajectory="hover", true_mass_kg=-1.0).resolved()
