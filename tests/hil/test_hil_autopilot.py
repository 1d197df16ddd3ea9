"""HilAutopilot's per-message rules, without sockets: clock, duplicates, restarts, sensor ids,
the reset bit, clipping and rejection, one reply per sample, the disarmed reply."""

from __future__ import annotations

import math

import pytest

from flightcore.airframe import load_airframe
from flightcore.hil import FIFO_ACCEL_RANGE_M_S2, SensorLossEstimator, SimulatorSensors, build_hil_vehicle
from sitl.config import Home

HOME = (Home().lat_deg, Home().lon_deg, Home().alt_amsl_m)
EPOCH_US = 1_797_076_153_983_000  # jMAVSim starts from wall-clock Unix time
ALL = 0x1BFF


def _sample(t_us, accel=(0.0, 0.0, -9.81), fields=ALL, sensor_id=0, p_hpa=751.4):
    return SimulatorSensors(
        t_us, fields, accel, (0.0, 0.0, 0.0), (0.36, 0.0, 0.02), p_hpa, 2450.0, 15.0, sensor_id
    )


@pytest.fixture
def ap():
    return build_hil_vehicle(load_airframe("thesis"), controller="stsmc", home=HOME).autopilot


def test_clock_starts_at_zero_from_epoch_microseconds(ap):
    ap.on_sensors(_sample(EPOCH_US))
    ap.on_sensors(_sample(EPOCH_US + 4000))
    assert ap.t_s == pytest.approx(0.004)


def test_one_reply_per_id0_sample_disarmed_reply_is_off(ap):
    cmds = [ap.on_sensors(_sample(EPOCH_US + 4000 * k)) for k in range(10)]
    assert all(c is not None for c in cmds) and ap.counters.replies == 10
    assert all(not c.armed and c.controls == (0.0,) * 4 and c.lockstep for c in cmds)
    assert cmds[3].time_us == EPOCH_US + 12000
    assert ap.on_sensors(_sample(EPOCH_US + 40000, sensor_id=1)) is None  # only id 0 drives
    assert ap.counters.ignored_other_ids == 1


def test_duplicate_sample_does_not_step_the_clock(ap):
    ap.on_sensors(_sample(4000))
    ap.on_sensors(_sample(8000))
    again = ap.on_sensors(_sample(8000))
    assert again is not None and ap.counters.duplicates == 1 and ap.t_s == pytest.approx(0.004)


def test_simulator_restart_rebases_the_clock_and_the_estimator(ap):
    for k in range(5):
        ap.on_sensors(_sample(EPOCH_US + 4000 * k))
    old = ap.stack.estimator
    ap.on_sensors(_sample(4000))  # back in time: a new simulator
    assert ap.counters.clock_restarts == 1 and ap.stack.estimator is not old
    assert isinstance(ap.stack.estimator, SensorLossEstimator)
    assert ap.t_s == pytest.approx(0.016 + 0.004)  # our clock goes on
    ap.on_sensors(_sample(8000))
    assert ap.t_s == pytest.approx(0.024)


def test_reset_bit_restarts_the_estimator_and_still_replies(ap):
    ap.on_sensors(_sample(4000))
    old = ap.stack.estimator
    assert ap.on_sensors(_sample(8000, fields=1 << 31)) is not None
    assert ap.counters.resets == 1 and ap.stack.estimator is not old


def test_beyond_fifo_range_is_clipped_beyond_physics_rejected(ap):
    ap.on_sensors(_sample(4000))
    ap.on_sensors(_sample(8000, accel=(0.0, 0.0, -20 * 9.81)))  # a hard touchdown
    assert ap.counters.clipped == 1 and not ap.counters.rejected
    ap.on_sensors(_sample(12000, accel=(0.0, 0.0, -500 * 9.81)))
    assert ap.counters.rejected == {"impossible accel": 1}
    ap.on_sensors(_sample(16000, accel=(math.nan, 0.0, 0.0)))
    ap.on_sensors(_sample(20000, p_hpa=math.inf))
    ap.on_sensors(_sample(24000, p_hpa=5000.0))
    assert ap.counters.rejected == {
        "impossible accel": 1,
        "non-finite accel": 1,
        "non-finite baro": 1,
        "pressure beyond sensor range": 1,
    }
    assert pytest.approx(16 * 9.80665) == FIFO_ACCEL_RANGE_M_S2


def test_a_nan_in_a_group_not_flagged_is_ignored(ap):
    ap.on_sensors(_sample(4000))
    ap.on_sensors(_sample(8000, accel=(math.nan,) * 3, fields=0x1BFF & ~0b111))  # accel not updated
    assert not ap.counters.rejected
