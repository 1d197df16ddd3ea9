"""A scripted PX4-like vehicle on pymavlink for `survey fly`'s refusal paths: it beats, reports
ready (home + pre-arm bit), runs the MISSION_ITEM_INT upload, and answers arming as told."""

from __future__ import annotations

import os
import threading
import time

# before the import: pymavlink reads MAVLINK20 when it is imported
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

M = mavutil.mavlink


class FakeVehicle:
    def __init__(
        self,
        gcs_port: int,
        mission_result: int = M.MAV_MISSION_ACCEPTED,
        arm_result: int = M.MAV_RESULT_DENIED,
        arm_text: str = "Preflight Fail: battery low (12% < 20%)",
    ):
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{gcs_port}", source_system=1, source_component=1, dialect="common"
        )
        self.mission_result = mission_result
        self.arm_result = arm_result
        self.arm_text = arm_text
        self.received: list[str] = []
        self.items: dict[int, object] = {}
        self._count = 0
        self._running = True
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> FakeVehicle:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._running = False
        self._thread.join(2.0)
        self.conn.close()

    def _ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000)

    def _run(self) -> None:
        mav = self.conn.mav
        last = 0.0
        while self._running:
            now = time.monotonic()
            if now - last > 0.2:
                last = now
                mav.heartbeat_send(
                    M.MAV_TYPE_QUADROTOR,
                    M.MAV_AUTOPILOT_PX4,
                    M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    0,
                    M.MAV_STATE_STANDBY,
                )
                prearm = M.MAV_SYS_STATUS_PREARM_CHECK
                mav.sys_status_send(prearm, prearm, prearm, 100, 12600, -1, 12, 0, 0, 0, 0, 0, 0)
                mav.home_position_send(104232523, 378881862, 2450000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            t = msg.get_type()
            self.received.append(t)
            if t == "MISSION_COUNT":
                self._count = msg.count
                self.items.clear()
                mav.mission_request_int_send(255, 190, 0, M.MAV_MISSION_TYPE_MISSION)
            elif t == "MISSION_ITEM_INT":
                self.items[msg.seq] = msg
                if msg.seq + 1 < self._count:
                    mav.mission_request_int_send(255, 190, msg.seq + 1, M.MAV_MISSION_TYPE_MISSION)
                else:
                    mav.mission_ack_send(255, 190, self.mission_result, M.MAV_MISSION_TYPE_MISSION)
                    if self.mission_result != M.MAV_MISSION_ACCEPTED:
                        mav.statustext_send(M.MAV_SEVERITY_CRITICAL, b"Mission rejected: fake says no")
            elif t == "COMMAND_LONG" and msg.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
                mav.command_ack_send(msg.command, self.arm_result)
                if self.arm_result != M.MAV_RESULT_ACCEPTED:
                    mav.statustext_send(M.MAV_SEVERITY_CRITICAL, self.arm_text.encode())
            elif t == "COMMAND_LONG":  # accepted, but this vehicle never arms nor flies
                mav.command_ack_send(msg.command, M.MAV_RESULT_ACCEPTED)
                if msg.command == M.MAV_CMD_MISSION_START:
                    mav.statustext_send(M.MAV_SEVERITY_INFO, b"Disarmed by auto preflight disarming")
