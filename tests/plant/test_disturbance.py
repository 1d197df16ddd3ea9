"""Disturbance schedules: pulses, sums, the thesis scenario."""

import pytest

from flightcore.types import NO_WRENCH, Wrench
from sitl.plant.disturbance import PulseDisturbance, SumDisturbance, thesis_disturbance


def test_thesis_scenario_values():
    d = thesis_disturbance()
    assert d(14.99) == NO_WRENCH
    assert d(15.0).force_world_n == (0.0, 0.0, -0.7)
    assert d(21.999).force_world_n == (0.0, 0.0, -0.7)
    assert d(22.0) == NO_WRENCH
    assert d(67.0).torque_body_nm == (0.0, -0.099, 0.0)
    assert d(70.0) == NO_WRENCH
    assert d(90.0).torque_body_nm == (-0.1, 0.0, 0.0)
    assert d(97.9).torque_body_nm == (-0.1, 0.0, 0.0)
    assert d(98.0) == NO_WRENCH


def test_overlapping_pulses_and_sums_add():
    a = PulseDisturbance(
        [(0.0, 2.0, Wrench((1.0, 0.0, 0.0), (0.0, 0.0, 0.1))), (1.0, 3.0, Wrench((0.5, 0.0, 0.0)))]
    )
    b = PulseDisturbance([(1.5, 2.5, Wrench((0.0, 2.0, 0.0)))])
    total = a + b
    assert isinstance(total, SumDisturbance)
    assert total(1.75).force_world_n == (1.5, 2.0, 0.0)
    assert total(1.75).torque_body_nm == (0.0, 0.0, 0.1)
    assert total(2.7).force_world_n == (0.5, 0.0, 0.0)
    assert (total + thesis_disturbance())(16.0).force_world_n == (0.0, 0.0, -0.7)
    assert len((total + thesis_disturbance()).parts) == 3


@pytest.mark.parametrize(
    "bad, msg",
    [
        ([(2.0, 1.0, Wrench())], "t_start_s < t_end_s"),
        ([(0.0, 1.0, (1.0, 0.0, 0.0))], "must be a Wrench"),
        ([(0.0, 1.0)], "expected"),
        ([(0.0, 1.0, Wrench((float("nan"), 0.0, 0.0)))], "finite"),
    ],
)
def test_bad_pulses_named(bad, msg):
    with pytest.raises(ValueError, match=msg):
        PulseDisturbance(bad)
