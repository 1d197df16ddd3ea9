"""The battery as the commander sees it: a measurement, read through a port.

A real vehicle measures its pack (a power module's voltage and current, or a smart battery's
report); the commander only reads what was measured: `BatteryPort.read(t_s)` returns the latest
`BatteryReading`. Where nothing measures the battery (HIL over the simulator API, which carries no
battery data, or a commander built without a port) every reading is `not measured` (NaN): the
battery arming check and the battery failsafe then stand down and the telemetry reports the
values as unknown, as PX4 does with no battery configured. The simulated pack of `sitl run` is
`sitl.battery.SimulatedBattery`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

NAN = math.nan


@dataclass(frozen=True, slots=True)
class BatteryReading:
    """One battery measurement at `t_s` (s, the vehicle clock); NaN = not measured."""

    t_s: float
    voltage_v: float = NAN
    current_a: float = NAN
    consumed_mah: float = NAN
    remaining: float = NAN  # fraction 0..1

    @property
    def measured(self) -> bool:
        """A usable charge estimate (the failsafe and the arming check need `remaining`)."""
        return math.isfinite(self.remaining) and 0.0 <= self.remaining <= 1.0


class BatteryPort(Protocol):
    """Where the commander reads the battery from."""

    def read(self, t_s: float) -> BatteryReading:
        """The latest measurement at or before `t_s`."""
        ...


class NotMeasured:
    """The port of a vehicle whose battery nothing measures: every reading is NaN."""

    def read(self, t_s: float) -> BatteryReading:
        return BatteryReading(t_s)
