"""A small lockstep closed loop for commander tests: plant -> (sensors ->) the flight stack
(flightcore.vehicle.FlightStack: EKF or truth, the commander, the controller, the motor policy)
-> plant, all in simulated time (no sockets, no clocks)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from flightcore.api.parameters import ParamStore
from flightcore.commander import Commander
from flightcore.commander.geo import LocalFrame
from flightcore.commander.params import ensure_registered
from flightcore.control.registry import make_controller
from flightcore.estimation.samples import EscSample
from flightcore.params import VehicleParams
from flightcore.ports import load_plant_class
from flightcore.types import VehicleState
from flightcore.vehicle import FlightStack, make_estimator
from sitl.battery import SimulatedBattery
from sitl.sensors import SensorConfig, SensorSuite

HOME = (10.4232523, 37.8881862, 2450.0)


@dataclass
class Trace:
    t: list[float] = field(default_factory=list)
    err_xy: list[float] = field(default_factory=list)  # |ref - true| horizontal, while flying
    err_z: list[float] = field(default_factory=list)
    est_err_xy: list[float] = field(default_factory=list)
    est_err_z: list[float] = field(default_factory=list)
    max_z: float = 0.0

    def rms(self, xs: list[float]) -> float:
        return math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else 0.0


class ClosedLoop:
    def __init__(
        self,
        estimator: str = "truth",
        controller: str = "stsmc",
        seed: int = 3,
        params: VehicleParams | None = None,
        dt_s: float = 0.002,
        commander: Commander | None = None,
    ) -> None:
        self.params = params or VehicleParams()
        self.dt = dt_s
        self.frame = LocalFrame(*HOME)
        # The simulated pack (sitl's model) the commander reads through its battery port.
        store = ensure_registered(ParamStore())
        self.battery = SimulatedBattery(store, self.params.k_drag_nm_s2)
        self.cmd = commander or Commander(self.params, *HOME, parameters=store, battery=self.battery)
        self.plant = load_plant_class("thesis")(self.params)
        self.plant.reset(VehicleState.at_rest(psi_rad=math.pi / 2))  # facing North, as PX4 SITL
        self.t = 0.0
        self.sensors = (
            SensorSuite(SensorConfig.preset("px4-sitl"), self.frame, seed=seed)
            if estimator == "ekf"
            else None
        )
        # Every part runs each step (dt_s): the commander and the estimate at the step rate.
        self.stack = FlightStack(
            make_controller(controller, self.params),
            make_estimator(estimator, self.frame),
            self.cmd,
            params=self.params,
        )
        self.events: list = []
        self.trace = Trace()

    def step(self) -> None:
        true = self.plant.state
        frame = None
        if self.sensors is not None:
            frame = replace(self.sensors.sample(true), esc=EscSample(self.t, true.rotor_speed_rad_s))
        self.battery.step(self.t, true.rotor_speed_rad_s, self.cmd.armed)
        rotors = self.stack.step(self.t, frame, true)
        ref, est = self.stack.reference, self.stack.estimate
        if ref is not None and true.position_m[2] > 0.3:
            self.trace.t.append(self.t)
            self.trace.err_xy.append(
                math.hypot(ref.position_m[0] - true.position_m[0], ref.position_m[1] - true.position_m[1])
            )
            self.trace.err_z.append(ref.position_m[2] - true.position_m[2])
            self.trace.est_err_xy.append(
                math.hypot(est.position_m[0] - true.position_m[0], est.position_m[1] - true.position_m[1])
            )
            self.trace.est_err_z.append(est.position_m[2] - true.position_m[2])
        self.trace.max_z = max(self.trace.max_z, true.position_m[2])
        self.plant.step(rotors, self.dt)
        self.t += self.dt
        self.events.extend(self.cmd.drain_events())

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.dt))):
            self.step()

    def run_until(self, cond, timeout_s: float) -> bool:
        end = self.t + timeout_s
        while self.t < end:
            self.step()
            if cond():
                return True
        return False

    def texts(self) -> list[str]:
        return [e.data["text"] for e in self.events if e.kind == "statustext"]

    def settle(self, seconds: float = 1.0) -> None:
        """Let the estimator align and get its first GPS fixes on the ground."""
        self.run(seconds)


def airborne(alt_m: float = 5.0, dt_s: float = 0.004) -> ClosedLoop:
    """A truth-estimator closed loop armed, taken off to `alt_m` and holding (AUTO.LOITER)."""
    from flightcore.api.vehicle import FlightMode

    cl = ClosedLoop(dt_s=dt_s)
    cl.cmd.parameters.set("MIS_TAKEOFF_ALT", alt_m)
    cl.settle(0.2)
    assert cl.cmd.arm().result == 0
    cl.cmd.takeoff()
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LOITER, 15.0)
    return cl
