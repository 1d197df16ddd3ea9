"""The commander reads its battery through a port (flightcore.commander.battery): what a reading
does (arming check, failsafe, telemetry), and a battery that nothing measures."""

import math

import pytest

from flightcore.commander import Commander
from flightcore.commander.battery import BatteryReading, NotMeasured
from flightcore.params import VehicleParams
from flightcore.types import VehicleState

HOME = (10.4232523, 37.8881862, 2450.0)


class Scripted:
    def __init__(self, remaining: float, voltage_v: float = 11.4) -> None:
        self.remaining, self.voltage_v, self.reads = remaining, voltage_v, 0

    def read(self, t_s: float) -> BatteryReading:
        self.reads += 1
        return BatteryReading(t_s, self.voltage_v, 4.0, 150.0, self.remaining)


class Broken:
    def read(self, t_s: float) -> BatteryReading:
        raise OSError("power module not answering")


def _ready(c: Commander, t: float = 0.02) -> None:
    c.parameters.set("COM_ARM_WO_GPS", 1)
    c.update(t, VehicleState.at_rest(t_s=t))


def test_the_reading_is_what_the_telemetry_reports():
    port = Scripted(0.73)
    c = Commander(VehicleParams(), *HOME, battery=port)
    _ready(c)
    tel = c.telemetry()
    assert (
        tel.battery_voltage_v,
        tel.battery_current_a,
        tel.battery_remaining_pct,
        tel.battery_consumed_mah,
    ) == (11.4, 4.0, 73, 150.0)
    assert port.reads >= 1 and c.battery.remaining == 0.73


def test_not_measured_arms_reports_unknown_and_has_no_battery_failsafe():
    for c in (Commander(VehicleParams(), *HOME), Commander(VehicleParams(), *HOME, battery=NotMeasured())):
        _ready(c)
        assert not c.battery.measured
        tel = c.telemetry()
        assert tel.battery_remaining_pct == -1 and math.isnan(tel.battery_voltage_v)
        assert c.arm().result == 0  # no battery check without a measurement (PX4: no battery configured)
        for k in range(2, 200):
            c.update(0.02 * k, VehicleState.at_rest(t_s=0.02 * k))
        assert not [e for e in c.drain_events() if "battery" in str(e.data.get("text", "")).lower()]


@pytest.mark.parametrize("bad", [1.7, -0.2, math.inf])
def test_a_reading_that_is_no_charge_counts_as_not_measured(bad):
    c = Commander(VehicleParams(), *HOME, battery=Scripted(bad))
    _ready(c)
    assert math.isnan(c.battery.remaining) and c.telemetry().battery_remaining_pct == -1
    assert c.arm().result == 0


def test_a_failing_port_is_reported_once_not_raised():
    c = Commander(VehicleParams(), *HOME, battery=Broken())
    for k in range(1, 20):
        c.update(0.02 * k, VehicleState.at_rest(t_s=0.02 * k))
    texts = [e.data["text"] for e in c.drain_events() if e.kind == "statustext"]
    assert sum("battery read failed: power module not answering" in t for t in texts) == 1
    assert not c.battery.measured


def test_a_low_reading_refuses_arming_and_a_falling_one_fires_the_failsafe():
    port = Scripted(0.10)
    c = Commander(VehicleParams(), *HOME, battery=port)
    _ready(c)
    r = c.arm()
    assert r.result != 0 and "battery low" in r.reason
    port.remaining = 0.9
    c.update(0.04, VehicleState.at_rest(t_s=0.04))
    assert c.arm().result == 0
    c.drain_events()
    port.remaining = 0.04  # below BAT_EMERGEN_THR
    c.update(0.06, VehicleState.at_rest(t_s=0.06))
    texts = [e.data["text"] for e in c.drain_events() if e.kind == "statustext"]
    assert any("Emergency battery level: 4% remaining" in t for t in texts)
