"""An `AutopilotLink` (flightcore.offboard) straight onto an in-process `sitl run` vehicle: no
sockets, simulated time, so offboard flights are deterministic (tests, `tools.reports.offboard_study`).

Each `next_state` advances the vehicle one telemetry period (100 Hz: what `flightcore offboard`
asks PX4 for) and reports the commander's telemetry as LOCAL_POSITION_NED + ATTITUDE + HEARTBEAT
would; setpoints are packed as SET_ATTITUDE_TARGET and go through the bridge's own decoder
(`mavlink_bridge.offboard.decode`, the type_mask rules), arriving `delay_s` later (the link's
latency, rounded up to the telemetry period). `silent` = True drops the link both ways.

    link = InProcessAutopilotLink(estimator="ekf")
    with OffboardSession(link, make_controller("fuzzy-stsmc", VehicleParams())) as s:
        s.start(); result = s.fly(make_trajectory("spiral-cylinder", 8.0))
"""

from __future__ import annotations

import collections
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from flightcore.commander import frames
from flightcore.offboard import AutopilotState
from flightcore.rotations import euler_rates
from flightcore.types import VehicleState
from mavlink_bridge.offboard import Rejected, decode
from mavlink_bridge.offboard_client import ATTITUDE_WITH_YAW_RATE_MASK, MODE_NAMES
from sitl.app import VehicleApp
from sitl.config import AppConfig


class InProcessAutopilotLink:
    def __init__(
        self, app: VehicleApp | None = None, rate_hz: float = 100.0, delay_s: float = 0.0, **config
    ) -> None:
        base: dict[str, Any] = dict(speed=0.0, network=False, controller="stsmc", status_interval_s=0.0)
        base.update(config)
        self.app = app or VehicleApp(AppConfig(**base), status_stream=None)
        self.period = 1.0 / rate_hz
        self.delay_s = delay_s
        self.params: dict[str, float] = {}
        self._pending: collections.deque[tuple[float, Any]] = collections.deque()  # (due s, message)
        self.silent = False  # True: the link is down (no telemetry, setpoints lost)
        self.sent = 0

    def next_state(self, timeout_s: float) -> AutopilotState | None:
        app = self.app
        app.run_for(self.period)
        while self._pending and self._pending[0][0] <= app.now_s + 1e-9:
            sp = decode(self._pending.popleft()[1], app.now_s)
            if not isinstance(sp, Rejected):  # a refused setpoint is dropped, as the server does
                app.commander.offboard_setpoint(sp)
        if self.silent:
            return None
        c = app.commander
        t = c.telemetry()
        phi, theta, psi = frames.euler_ned_to_enu(t.attitude_rpy_rad)
        rates = frames.flu_to_frd(t.body_rate_frd_rad_s)
        t_s = t.time_boot_ms / 1000.0
        est = VehicleState(
            t_s,
            frames.ned_to_enu(t.position_ned_m),
            frames.ned_to_enu(t.velocity_ned_m_s),
            (phi, theta, psi),
            euler_rates(phi, theta, rates),
            rates,
        )
        return AutopilotState(t_s, est, c.armed, c.mode.name, c.landed_state, 0.0)

    def send_attitude_target(self, time_s, q_ned_frd, thrust, body_yaw_rate_frd_rad_s) -> None:
        if self.silent:
            return
        msg = mavlink.MAVLink_set_attitude_target_message(
            int(time_s * 1000),
            1,
            1,
            ATTITUDE_WITH_YAW_RATE_MASK,
            q_ned_frd,
            0.0,
            0.0,
            body_yaw_rate_frd_rad_s,
            thrust,
        )
        self._pending.append((self.app.now_s + self.delay_s, msg))
        self.sent += 1

    def request_mode(self, name: str) -> None:
        self.last = self.app.commander.set_mode(MODE_NAMES[name])

    def request_arm(self) -> None:
        self.last = self.app.commander.arm()

    def request_param(self, name: str) -> None:
        self.params[name] = float(self.app.store[name])

    def mode_refusal(self):
        r = getattr(self, "last", None)
        return None if r is None or r.result == mavlink.MAV_RESULT_ACCEPTED else r.reason

    def close(self) -> None:
        pass
