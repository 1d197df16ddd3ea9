"""The companion offboard procedure (flightcore.offboard) against an in-process `sitl run` vehicle
(sitl.offboard_link: simulated time, the bridge's SET_ATTITUDE_TARGET decoder, no
sockets), so the numbers are deterministic: the default fuzzy-stsmc flying the spiral and the
square on attitude setpoints, the start-up rules, and every way out ending in HOLD or LAND."""

from __future__ import annotations

import math

import pytest

from flightcore.api.vehicle import FlightMode
from flightcore.control.registry import make_controller
from flightcore.offboard import AutopilotState, OffboardRefused, OffboardSession
from flightcore.params import VehicleParams
from flightcore.scenarios import make_trajectory
from sitl.offboard_link import InProcessAutopilotLink

P = VehicleParams()


def session(link, name="fuzzy-stsmc", **kw):
    return OffboardSession(link, make_controller(name, P), **kw)


def texts(link):
    return [e.data["text"] for e in link.app.commander.drain_events() if e.kind == "statustext"]


def test_fuzzy_stsmc_flies_the_spiral_on_attitude_setpoints():
    link = InProcessAutopilotLink()
    with session(link) as s:
        s.start()
        r = s.fly(make_trajectory("spiral-cylinder", 8.0), 8.0)
    assert r.completed and r.reason is None and r.end_mode == "AUTO_LAND"
    assert r.setpoint_rate_hz == pytest.approx(100.0, rel=0.02)
    tr = r.tracking()
    # measured (EKF, seed 0): RMS x 0.041, y 0.056, z 0.014 m, max 0.21 m with the issue-3 fuzzy
    # ranges; with the issue-13 ranges (noise-aware scheduling, retuned for the EKF) x 0.063,
    # y 0.123 m: the retune trades y on this spiral (docs/reproduction.md says where fixed gains win)
    assert tr["x"]["rms_m"] < 0.1 and tr["y"]["rms_m"] < 0.15 and tr["z"]["rms_m"] < 0.05
    assert max(tr[a]["max_abs_m"] for a in "xyz") < 0.4
    # the hover-thrust estimate converges on the vehicle's hover throttle
    assert r.hover_throttle == pytest.approx(link.app.store["MPC_THR_HOVER"])
    assert r.hover_throttle_estimate == pytest.approx(r.hover_throttle, rel=0.05)
    # LAND was commanded and finishes: landed and disarmed
    link.app.run_for(30.0, until=lambda: not link.app.commander.armed)
    assert not link.app.commander.armed


def test_square_on_attitude_setpoints():
    link = InProcessAutopilotLink()
    with session(link) as s:
        s.start()
        r = s.fly(make_trajectory("square"), 24.0)  # climb 5 m, 18 m leg, 12 s of the 100 m leg
    assert r.completed and r.end_mode == "AUTO_LAND"
    tr = r.tracking()
    assert tr["x"]["rms_m"] < 0.1 and tr["y"]["rms_m"] < 0.1 and tr["z"]["rms_m"] < 0.1
    moved = r.position_m[-1] - r.position_m[0]
    assert moved[1] == pytest.approx(18.0, abs=0.3) and moved[0] > 5.0  # 18 m leg, then along x


class NoPosition(InProcessAutopilotLink):
    def next_state(self, timeout_s):
        st = super().next_state(timeout_s)
        return AutopilotState(st.time_s, None, st.armed, st.mode, st.landed_state, 0.0)


def test_refuses_to_start_without_a_position_estimate():
    link = NoPosition()
    with (
        pytest.raises(OffboardRefused, match="no position estimate"),
        session(link, estimate_timeout_s=0.2) as s,
    ):
        s.start()
    c = link.app.commander
    assert not c.armed and c.mode is not FlightMode.OFFBOARD and link.sent == 0


def test_setpoints_stream_before_offboard_is_requested():
    link = InProcessAutopilotLink()
    seen = []
    orig = link.request_mode

    def spy(name):
        seen.append((name, link.sent, link.app.now_s))
        orig(name)

    link.request_mode = spy
    with session(link) as s:
        s.start()
    name, sent, t = seen[0]
    assert name == "OFFBOARD" and sent >= 100  # 1 s at 100 Hz before the first request
    assert link.app.commander.mode is FlightMode.OFFBOARD and link.app.commander.armed


class Interrupted(InProcessAutopilotLink):
    """Ctrl-C arrives while flying (KeyboardInterrupt out of the loop, as SIGINT raises it)."""

    def __init__(self, after_s, **kw):
        super().__init__(**kw)
        self.after_s = after_s
        self.fired = False

    def next_state(self, timeout_s):
        st = super().next_state(timeout_s)
        if not self.fired and st is not None and st.mode == "OFFBOARD" and self.app.now_s > self.after_s:
            self.fired = True
            raise KeyboardInterrupt
        return st


@pytest.mark.parametrize("on_exit, shown", [("HOLD", FlightMode.AUTO_LOITER), ("LAND", FlightMode.AUTO_LAND)])
def test_ctrl_c_commands_hold_or_land(on_exit, shown):
    link = Interrupted(after_s=8.0)
    with pytest.raises(KeyboardInterrupt), session(link, on_exit=on_exit) as s:
        s.start()
        s.fly(make_trajectory("spiral-cylinder", 8.0))
    c = link.app.commander
    assert s.exit_mode == on_exit and c.mode is shown and c.armed
    z = link.app.plant.state.position_m[2]
    assert z > 2.0  # still flying, the autopilot in charge
    if shown is FlightMode.AUTO_LOITER:
        link.app.run_for(5.0)
        assert math.hypot(*link.app.plant.state.velocity_m_s) < 0.2
    else:
        link.app.run_for(40.0, until=lambda: not c.armed)
        assert not c.armed


class Dropout(InProcessAutopilotLink):
    """The link dies (no telemetry, setpoints lost) from `start_s` for `length_s` of vehicle time."""

    def __init__(self, start_s, length_s, **kw):
        super().__init__(**kw)
        self.start_s, self.end_s = start_s, start_s + length_s

    def next_state(self, timeout_s):
        self.silent = self.start_s <= self.app.now_s < self.end_s
        return super().next_state(timeout_s)


@pytest.mark.parametrize("obl_act, px4_mode", [(0, FlightMode.POSCTL), (4, FlightMode.AUTO_LAND)])
def test_link_loss_px4_failsafe_then_companion_holds(obl_act, px4_mode):
    link = Dropout(start_s=7.0, length_s=3.0)
    link.app.store.set("COM_OBL_RC_ACT", obl_act)
    modes = []
    orig = link.request_mode
    link.request_mode = lambda name: (modes.append((name, link.app.commander.mode)), orig(name))
    with session(link, link_timeout_s=0.05) as s:
        s.start()
        r = s.fly(make_trajectory("spiral-cylinder", 8.0))
    c = link.app.commander
    # PX4's side: COM_OF_LOSS_T after the last setpoint, COM_OBL_RC_ACT, with its STATUSTEXT
    said = [t for t in texts(link) if "no offboard setpoint" in t]
    assert said and "COM_OF_LOSS_T" in said[0]
    # the companion's side: lost, then regained; it found the autopilot in the failsafe mode and
    # commanded HOLD itself (it never asked for OFFBOARD again)
    assert not r.completed and "lost, then regained" in r.reason
    assert modes[-1] == ("HOLD", px4_mode) and all(m[0] != "OFFBOARD" for m in modes[1:])
    assert c.mode is FlightMode.AUTO_LOITER and c.armed and link.app.plant.state.position_m[2] > 1.0


def test_autopilot_leaving_offboard_is_not_fought():
    link = InProcessAutopilotLink()
    requests = []
    orig = link.request_mode
    link.request_mode = lambda name: (requests.append(name), orig(name))

    with session(link) as s:
        s.start()
        link_next = link.next_state

        def next_state(timeout_s):  # a GCS switches to Hold in flight
            st = link_next(timeout_s)
            if link.app.now_s > 9.0 and link.app.commander.mode is FlightMode.OFFBOARD:
                link.app.commander.set_mode(FlightMode.AUTO_LOITER)
            return st

        link.next_state = next_state
        r = s.fly(make_trajectory("spiral-cylinder", 8.0))
    assert not r.completed and "left OFFBOARD (now AUTO_LOITER)" in r.reason
    assert requests == ["OFFBOARD"]  # nothing asked after the takeover
    assert link.app.commander.mode is FlightMode.AUTO_LOITER


class SilentHeartbeat(InProcessAutopilotLink):
    """Telemetry keeps coming but the autopilot's HEARTBEAT stops 8 s into the flight."""

    def next_state(self, timeout_s):
        st = super().next_state(timeout_s)
        if st is not None and self.app.now_s > 8.0:
            st = AutopilotState(
                st.time_s, st.estimate, st.armed, st.mode, st.landed_state, 3.0 + (self.app.now_s - 8.0)
            )
        return st


def test_heartbeat_loss_stops_the_stream_and_px4_fails_safe():
    link = SilentHeartbeat()
    with session(link) as s:
        s.start()
        r = s.fly(make_trajectory("spiral-cylinder", 8.0))
    sent = link.sent
    assert not r.completed and "no HEARTBEAT" in r.reason
    link.app.run_for(2.0)  # nothing streams any more: PX4's COM_OF_LOSS_T failsafe takes over
    assert link.sent == sent and link.app.commander.mode is FlightMode.POSCTL


def test_diverging_flight_is_stopped_into_hold():
    link = InProcessAutopilotLink()
    with session(link, max_error_m=0.05) as s:  # tighter than the spiral's start transient
        s.start()
        r = s.fly(make_trajectory("spiral-cylinder", 8.0))
    assert not r.completed and "position error" in r.reason and s.exit_mode == "HOLD"
    assert link.app.commander.mode is FlightMode.AUTO_LOITER and link.app.commander.armed
