"""The simulated LiPo pack: it drains with the power the rotors absorb. The flight stack never
simulates its battery (a real vehicle measures it); it reads `flightcore.commander.battery.BatteryPort`,
which `SimulatedBattery` implements for `sitl run` and the closed-loop tests.

Power: each rotor absorbs its drag torque times its speed, P_rotor = k_D * omega^3 (the thesis's
rotor drag torque k_D omega^2, eq. 3.29, times omega); the electrical power drawn is
P = sum(P_rotor) / eta + P_avionics, eta the motor+ESC efficiency. At hover (225.7 rad/s,
Section 3.2) that is 4 * 7.5e-7 * 225.7^3 = 34.5 W of shaft power, ~46 W electrical at eta = 0.75,
~4 A from a 3S pack: a 2200 mAh pack hovers about 30 minutes, which is typical for this size.

Voltage: open-circuit cell voltage from a piecewise-linear LiPo discharge curve against state of
charge, minus I * R_internal. Remaining fraction is coulomb counting (PX4 does the same once
BAT1_CAPACITY is set).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightcore.api.parameters import ParamStore
from flightcore.commander.battery import BatteryReading
from flightcore.types import Vec4

# (state of charge, open-circuit cell voltage V): a typical LiPo curve (flat 3.7-3.9 V plateau,
# knee below 10 %).
_OCV_CURVE: tuple[tuple[float, float], ...] = (
    (0.0, 3.30),
    (0.05, 3.55),
    (0.10, 3.68),
    (0.20, 3.73),
    (0.40, 3.80),
    (0.60, 3.88),
    (0.80, 4.00),
    (0.95, 4.12),
    (1.0, 4.20),
)


@dataclass(frozen=True, slots=True)
class BatteryParams:
    cells: int = 3
    capacity_mah: float = 2200.0
    r_internal_ohm_per_cell: float = 0.005
    efficiency: float = 0.75  # motor + ESC (electrical -> shaft)
    avionics_w: float = 3.0  # flight controller, companion computer and camera

    def __post_init__(self) -> None:
        if (
            self.cells < 1
            or self.capacity_mah <= 0
            or not 0 < self.efficiency <= 1
            or self.r_internal_ohm_per_cell < 0
            or self.avionics_w < 0
        ):
            raise ValueError(f"invalid battery parameters: {self!r}")


@dataclass(frozen=True, slots=True)
class BatteryState:
    voltage_v: float
    current_a: float
    consumed_mah: float
    remaining: float  # fraction 0..1
    power_w: float


def open_circuit_cell_voltage(soc: float) -> float:
    soc = min(1.0, max(0.0, soc))
    for (s0, v0), (s1, v1) in zip(_OCV_CURVE, _OCV_CURVE[1:]):
        if soc <= s1:
            return v0 + (v1 - v0) * (soc - s0) / (s1 - s0)
    return _OCV_CURVE[-1][1]


def rotor_shaft_power_w(rotor_speed_rad_s: Vec4, k_drag_nm_s2: float) -> float:
    """Sum of k_D |omega|^3 over the four rotors (drag torque x speed)."""
    return sum(k_drag_nm_s2 * abs(w) ** 3 for w in rotor_speed_rad_s)


class Battery:
    """Stateful pack: call `step` once per tick with the rotor speeds."""

    def __init__(
        self,
        params: BatteryParams = BatteryParams(),
        k_drag_nm_s2: float = 7.5e-7,
        initial_remaining: float = 1.0,
    ) -> None:
        if not 0.0 <= initial_remaining <= 1.0:
            raise ValueError(f"initial_remaining must be in [0, 1], got {initial_remaining!r}")
        self.params = params
        self.k_drag_nm_s2 = k_drag_nm_s2
        self._consumed_mah = (1.0 - initial_remaining) * params.capacity_mah
        self._state = self._make_state(0.0, 0.0)

    @property
    def state(self) -> BatteryState:
        return self._state

    def set_params(self, params: BatteryParams) -> None:
        """Change capacity/cells (parameter update) keeping the charge fraction used so far."""
        frac_used = self._consumed_mah / self.params.capacity_mah
        self.params = params
        self._consumed_mah = frac_used * params.capacity_mah
        self._state = self._make_state(self._state.current_a, self._state.power_w)

    def step(self, rotor_speed_rad_s: Vec4, dt_s: float, armed: bool = True) -> BatteryState:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            return self._state
        shaft = rotor_shaft_power_w(rotor_speed_rad_s, self.k_drag_nm_s2) if armed else 0.0
        if not math.isfinite(shaft):
            shaft = 0.0
        power = shaft / self.params.efficiency + self.params.avionics_w
        # Solve P = V I with V = Voc - I R (take the physical, smaller root).
        voc = self._voc()
        r = self.params.r_internal_ohm_per_cell * self.params.cells
        if r > 0.0:
            disc = voc * voc - 4.0 * r * power
            current = (voc - math.sqrt(disc)) / (2.0 * r) if disc > 0.0 else voc / (2.0 * r)
        else:
            current = power / voc
        self._consumed_mah = min(
            self.params.capacity_mah, self._consumed_mah + current * dt_s / 3.6
        )  # A s -> mAh
        self._state = self._make_state(current, power)
        return self._state

    def _remaining(self) -> float:
        return max(0.0, 1.0 - self._consumed_mah / self.params.capacity_mah)

    def _voc(self) -> float:
        return self.params.cells * open_circuit_cell_voltage(self._remaining())

    def _make_state(self, current_a: float, power_w: float) -> BatteryState:
        v = self._voc() - current_a * self.params.r_internal_ohm_per_cell * self.params.cells
        return BatteryState(v, current_a, self._consumed_mah, self._remaining(), power_w)


class SimulatedBattery:
    """`Battery` behind the commander's battery port: the simulator steps it with the rotors'
    true speeds; its pack follows the vehicle's BAT1_N_CELLS / BAT1_CAPACITY / BAT1_R_INTERNAL
    parameters (read from `parameters` at each step, so a GCS's change takes effect, keeping the
    fraction of charge used so far). Implements `flightcore.commander.battery.BatteryPort`."""

    def __init__(
        self,
        parameters: ParamStore,
        k_drag_nm_s2: float,
        initial_remaining: float = 1.0,
        start_time_s: float = 0.0,
    ) -> None:
        if not 0.0 <= initial_remaining <= 1.0:
            raise ValueError(f"initial_remaining must be in [0, 1], got {initial_remaining!r}")
        self._store = parameters
        self._k_drag_nm_s2 = k_drag_nm_s2
        self._initial_remaining = initial_remaining
        self._model: Battery | None = None  # built on first use: the BAT1_* parameters exist by then
        self._t_s = float(start_time_s)

    @property
    def model(self) -> Battery:
        if self._model is None:
            self._model = Battery(self._params(), self._k_drag_nm_s2, self._initial_remaining)
        return self._model

    def _params(self) -> BatteryParams:
        return BatteryParams(
            cells=int(self._store["BAT1_N_CELLS"]),
            capacity_mah=float(self._store["BAT1_CAPACITY"]),
            r_internal_ohm_per_cell=float(self._store["BAT1_R_INTERNAL"]),
        )

    def step(self, t_s: float, rotor_speed_rad_s: Vec4, armed: bool) -> BatteryState:
        """Drain from the previous step to `t_s` at the power these rotor speeds absorb (disarmed:
        the avionics only). A time that does not move forward drains nothing."""
        dt = t_s - self._t_s if math.isfinite(t_s) else 0.0
        if dt > 0.0:
            self._t_s = t_s
        bp = self.model.params
        want = self._params()
        if (bp.cells, bp.capacity_mah, bp.r_internal_ohm_per_cell) != (
            want.cells,
            want.capacity_mah,
            want.r_internal_ohm_per_cell,
        ):
            self.model.set_params(want)
        return self.model.step(rotor_speed_rad_s, dt, armed)

    def read(self, t_s: float) -> BatteryReading:
        s = self.model.state
        return BatteryReading(self._t_s, s.voltage_v, s.current_a, s.consumed_mah, s.remaining)
