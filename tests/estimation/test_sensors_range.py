"""The barometer model stays real-valued and in range for any altitude (a diverged flight once
fed a negative pressure to the ISA power law and the EKF got a complex altitude)."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sitl.sensors import altitude_at_pressure, pressure_at_altitude


@given(st.floats(min_value=-1e6, max_value=1e6))
def test_baro_altitude_is_real_and_finite(alt_m):
    p = pressure_at_altitude(alt_m)
    assert isinstance(p, float) and 1000.0 <= p <= 120000.0
    h = altitude_at_pressure(p - 5000.0)  # noise pushing the reading out of range
    assert isinstance(h, float) and math.isfinite(h)


def test_round_trip_inside_the_range():
    for alt in (-300.0, 0.0, 2450.0, 9000.0):
        assert altitude_at_pressure(pressure_at_altitude(alt)) == pytest.approx(alt, abs=1e-6)
