"""`flightcore hil` (HilAutopilot + run_hil over TCP) flying `sitl serve`'s SimulatorApiServer:
the vehicle's reaction to a missed reply, a dropped and restored link, NaN and impossible
samples, and sustained sensor loss (the commander's failsafe path, as PX4).

Each flight: the EKF converges on the ground, the commander arms and takes off (MIS_TAKEOFF_ALT),
holds; the fault is applied once it hovers; the reaction is asserted on the simulator's truth."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from flightcore.airframe import load_airframe
from flightcore.api.vehicle import FlightMode
from flightcore.commander.geo import LocalFrame
from flightcore.hil import build_hil_vehicle, run_hil
from mavlink_bridge import simulator_api as api
from mavlink_bridge.edges import simulator_client
from sitl.config import Home
from sitl.simulator_server import SimulatedVehicle, SimulatorApiServer

HOME = (Home().lat_deg, Home().lon_deg, Home().alt_amsl_m)
AF = load_airframe("thesis")
CONTROLLER = "stsmc"  # as the sitl integration tests (fuzzy-stsmc has its own)
STEP_S = 0.004


class FaultyVehicle(SimulatedVehicle):
    """Sensor faults by simulator step: {step: "nan" | "pressure-jump"}."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.faults: dict[int, str] = {}
        self._jump_pending = False

    def sample(self):
        (acc, gyro, mag, p, alt, temp, fields), fixes = super().sample()
        kind = self.faults.get(self.steps)
        if kind == "nan":
            acc = (math.nan, 0.0, math.inf)
        elif kind == "pressure-jump":
            self._jump_pending = True
        if self._jump_pending and fields & api.BARO_BITS:  # the next sample that has a baro
            p += 5000.0  # +50 hPa in 4 ms
            self._jump_pending = False
        return (acc, gyro, mag, p, alt, temp, fields), fixes


class Flight:
    """Take off with the commander, call `fault(flight)` once hovering, fly on."""

    def __init__(self, duration_s: float, fault, *, step_timeout_s=None, wrap_port=None, after_landing=None):
        self.after_landing = after_landing
        frame = LocalFrame(*HOME)
        self.vehicle = FaultyVehicle(AF, frame=frame, seed=2, record=True)
        self.server = SimulatorApiServer(
            self.vehicle, port=0, free_run=False, speed=None, step_timeout_s=step_timeout_s
        )
        self.said: list[str] = []
        self.hv = build_hil_vehicle(
            AF,
            controller=CONTROLLER,
            estimator="ekf",
            home=HOME,
            say=lambda sev, text: self.said.append(text),
        )
        self.ap = self.hv.autopilot
        self.cmd = self.hv.commander
        self.phase, self.t_fault, self.modes = "wait-healthy", None, []
        th = threading.Thread(target=self.server.serve, daemon=True)
        th.start()
        port = simulator_client(f"tcp:127.0.0.1:{self.server.address[1]}", frame)
        self.port = wrap_port(port) if wrap_port else port
        try:
            run_hil(
                self.port,
                self.ap,
                duration_s=duration_s,
                stall_s=0.2,
                reconnect_timeout_s=10.0,
                on_step=lambda ap: self._script(fault),
            )
        finally:
            self.port.close()
            self.server.stop()
            th.join(5)
            self.server.close()
        self.truth = self.vehicle.log.arrays()

    @property
    def step(self) -> int:
        return round(self.ap.t_s / STEP_S)

    def _script(self, fault) -> None:
        t, cmd = self.ap.t_s, self.cmd
        self.modes.append(cmd.mode)
        if self.phase == "wait-healthy" and t > 2.0 and self.ap.stack.estimator.healthy(t):
            assert cmd.arm().result == 0, "arm refused"
            assert cmd.takeoff().result == 0
            self.phase = "takeoff"
        elif self.phase == "takeoff" and cmd.mode == FlightMode.AUTO_LOITER and cmd.armed:
            self.phase, self.t_hover = "settle", t
        elif self.phase == "settle" and t > self.t_hover + 1.0:
            self.phase, self.t_fault = "fault", t
            self.z_fault = float(self.vehicle.state.position_m[2])
            fault(self)
        elif (
            self.phase == "fault"
            and self.after_landing is not None
            and not cmd.armed
            and cmd.landed_state == 1
        ):  # MAV_LANDED_STATE_ON_GROUND
            self.phase, self.t_landed = "landed", t
            self.after_landing(self)
        elif self.phase == "landed" and t > self.t_landed + 1.5:
            self.phase, self.arm_on_ground = "done", cmd.arm()

    def altitude_excursion(self, seconds: float) -> float:
        t, z = self.truth["t"], self.truth["position"][:, 2]
        w = (t >= self.t_fault) & (t <= self.t_fault + seconds)
        return float(np.max(np.abs(z[w] - self.z_fault)))


@pytest.mark.slow
def test_a_missed_reply_is_resent_and_the_flight_goes_on():
    class DropOne:
        def __init__(self, port):
            self.port, self.drop = port, False

        def __getattr__(self, name):
            return getattr(self.port, name)

        def send(self, cmd):
            if self.drop:  # lost: the simulator (waiting forever) freezes
                self.drop = False
                return
            self.port.send(cmd)

    def fault(f):
        f.port.drop = True

    f = Flight(14.0, fault, wrap_port=DropOne)
    assert f.phase == "fault"
    assert f.ap.counters.stall_resends >= 1
    assert f.server.counters.timeout_steps == 0
    assert f.ap.t_s >= 14.0  # it resumed and flew to the end
    assert f.cmd.armed and f.cmd.mode == FlightMode.AUTO_LOITER
    assert f.altitude_excursion(3.0) < 0.2


@pytest.mark.slow
def test_disconnect_stops_the_motors_and_reconnect_resumes():
    f = Flight(14.0, lambda f: f.server.disconnect())
    c = f.ap.counters
    assert c.link_losses == 1 and c.connections == 2 and c.duplicates == 1
    assert c.clock_restarts == 0
    assert f.server.counters.connections == 2
    assert f.server.counters.disconnects >= 1  # (+1 when the test closes the link at the end)
    assert any("link lost" in s for s in f.said) and any("link back" in s for s in f.said)
    # lockstep waiting forever: no simulated time passed without an autopilot, and the flight
    # resumed on the fresh link
    assert f.cmd.armed and f.cmd.mode == FlightMode.AUTO_LOITER
    assert f.altitude_excursion(3.0) < 0.2


@pytest.mark.slow
def test_nan_and_impossible_samples_are_rejected_counted_and_flown_through():
    def fault(f):
        f.vehicle.faults.update(dict.fromkeys(range(f.step + 5, f.step + 15), "nan"))
        f.vehicle.faults[f.step + 100] = "pressure-jump"

    f = Flight(14.0, fault)
    rej = f.ap.counters.rejected
    assert rej == {"non-finite accel": 10, "impossible pressure jump": 1}
    assert f.ap.counters.replies == f.ap.counters.sensors  # one reply per sample, rejected or not
    assert any("rejected" in s for s in f.said)
    assert f.cmd.armed and f.cmd.mode == FlightMode.AUTO_LOITER
    assert f.altitude_excursion(3.0) < 0.2


@pytest.mark.slow
def test_sustained_sensor_loss_lands_like_px4_and_motors_stay_off_on_the_ground():
    def fault(f):  # 3 s without a valid IMU sample
        f.vehicle.faults.update(dict.fromkeys(range(f.step + 1, f.step + 750), "nan"))

    def lose_again(f):  # on the ground: 2 s without a valid IMU sample again
        f.vehicle.faults.update(dict.fromkeys(range(f.step + 1, f.step + 500), "nan"))

    f = Flight(30.0, fault, after_landing=lose_again)
    after = f.modes[round(f.t_fault / STEP_S) :]
    assert FlightMode.AUTO_LAND in after  # estimate lost -> COM_POS_FS_DELAY -> Land
    assert any("Sensor loss" in s for s in f.said)
    assert sum(f.ap.counters.rejected.values()) >= 700
    assert f.phase == "done"  # landed and disarmed once the data came back
    assert f.truth["position"][-1, 2] == pytest.approx(0.0, abs=1e-9)
    # on the ground with the IMU lost again: arming is refused, the motors stay off
    assert f.arm_on_ground.result != 0
    t = f.truth["t"]
    assert np.all(f.truth["controls"][t > f.t_landed] == 0.0)
