"""Mode transitions and refusals, arming checks, disarm rules (commander logic, no plant)."""

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode, OffboardSetpoint, VehicleBackend
from flightcore.commander import Commander
from flightcore.commander.arming import AutoDisarm
from flightcore.commander.battery import BatteryReading
from flightcore.estimation.samples import GpsSample
from flightcore.params import VehicleParams
from flightcore.types import VehicleState

HOME = (10.4232523, 37.8881862, 2450.0)
ACC, TEMP, DEN, UNS = (
    mavlink.MAV_RESULT_ACCEPTED,
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    mavlink.MAV_RESULT_DENIED,
    mavlink.MAV_RESULT_UNSUPPORTED,
)


class Reads:
    """A battery port that always reads `remaining` (a power module's report)."""

    def __init__(self, remaining: float) -> None:
        self.remaining = remaining

    def read(self, t_s: float) -> BatteryReading:
        return BatteryReading(t_s, 11.1, 1.0, 100.0, self.remaining)


def make(**kw):
    c = Commander(VehicleParams(), *HOME, **kw)
    c.update(0.01, VehicleState.at_rest(t_s=0.01))
    return c


def texts(c):
    return [e.data["text"] for e in c.drain_events() if e.kind == "statustext"]


def test_implements_vehicle_backend():
    assert isinstance(make(), VehicleBackend)


def test_initial_state_and_arm_disarm_idempotent():
    c = make()
    assert c.mode is FlightMode.AUTO_LOITER and not c.armed
    assert c.arm().result == ACC and c.arm().result == ACC and c.armed
    assert c.disarm().result == ACC and c.disarm().result == ACC and not c.armed
    t = texts(c)
    assert t.count("Armed by external command") == 1


@pytest.mark.parametrize(
    "mode", [FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.STABILIZED, FlightMode.ACRO]
)
def test_manual_modes_refused_without_rc(mode):
    c = make()
    r = c.set_mode(mode)
    assert r.result != ACC and "manual control" in r.reason
    assert c.mode is FlightMode.AUTO_LOITER
    assert any("manual control" in t for t in texts(c))


def test_mission_mode_needs_a_mission():
    c = make()
    r = c.set_mode(FlightMode.AUTO_MISSION)
    assert r.result == TEMP and "valid mission" in r.reason
    assert c.start_mission().result == DEN


def test_offboard_needs_fresh_setpoints():
    c = make()
    r = c.set_mode(FlightMode.OFFBOARD)
    assert r.result == TEMP and "setpoint" in r.reason
    sp = OffboardSetpoint(0.0, 2552, mavlink.MAV_FRAME_LOCAL_NED, position_ned_m=(0.0, 0.0, -2.0))
    c.offboard_setpoint(sp)
    c.update(2.0, VehicleState.at_rest(t_s=2.0))  # 2 s later: older than COM_OF_LOSS_T = 1 s
    r = c.set_mode(FlightMode.OFFBOARD)
    assert r.result == TEMP and "COM_OF_LOSS_T" in r.reason
    c.offboard_setpoint(sp)
    assert c.set_mode(FlightMode.OFFBOARD).result == ACC
    assert c.mode is FlightMode.OFFBOARD


def test_land_and_rtl_cannot_be_armed_into():
    c = make()
    assert c.set_mode(FlightMode.AUTO_LAND).result == ACC
    r = c.arm()
    assert r.result == TEMP and "AUTO_LAND" in r.reason and not c.armed
    assert c.arm(force=True).result == ACC and c.armed  # force bypasses the checks


def test_nan_and_garbage_never_raise():
    c = make()
    assert c.takeoff(math.inf).result == DEN
    assert c.takeoff("5").result == DEN  # type: ignore[arg-type]
    assert c.reposition(math.nan, math.nan, math.inf).result == DEN
    assert c.change_speed(math.nan).result == DEN
    assert c.set_mission_current(math.nan).result == DEN  # type: ignore[arg-type]
    assert c.set_mission_current(7).result == DEN
    assert c.set_mode("POSCTL").result == DEN  # type: ignore[arg-type]
    assert c.camera_command(206, ("x",)).result == DEN  # type: ignore[arg-type]
    assert c.camera_command(9999, ()).result == UNS
    c.offboard_setpoint(OffboardSetpoint(0.0, 0, 1, position_ned_m=(math.nan, 0.0, 0.0)))
    c.offboard_setpoint("junk")  # type: ignore[arg-type]
    c.on_gcs_heartbeat(math.nan)
    assert c.update(math.nan, VehicleState.at_rest()) is None
    bad = VehicleState(1.0, (math.nan, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
    c.update(1.0, bad)
    assert c.arm().result == TEMP  # the estimate is not valid any more
    assert any("Offboard setpoint rejected" in t for t in texts(c))


def test_takeoff_nan_uses_mis_takeoff_alt_and_is_allowed_disarmed():
    c = make()
    assert c.takeoff(HOME[2] - 1.0).result == DEN  # below the vehicle
    c.parameters.set("MIS_TAKEOFF_ALT", 4.0)
    assert c.takeoff(math.nan, math.nan, math.nan, math.nan).result == ACC
    assert c.mode is FlightMode.AUTO_TAKEOFF and not c.armed  # QGC arms after the ACK
    ref = c.update(0.02, VehicleState.at_rest(t_s=0.02))
    assert ref is None  # disarmed: motors stopped
    assert c.arm().result == ACC
    refs = [c.update(0.02 + 0.01 * k, VehicleState.at_rest(t_s=0.02 + 0.01 * k)) for k in range(1, 1000)]
    assert refs[-1].position_m[2] == pytest.approx(4.0)


def test_arming_checks():
    c = make(battery=Reads(0.1))
    r = c.arm()
    assert r.result == TEMP and "battery low" in r.reason
    c = make()
    c.parameters.set("COM_ARM_WO_GPS", 0)
    c.update(
        0.02,
        VehicleState.at_rest(t_s=0.02),
        gps=GpsSample(0.02, HOME[0], HOME[1], HOME[2], (0, 0, 0), fix_type=1),
    )
    r = c.arm()
    assert r.result == TEMP and "GPS" in r.reason
    assert not c.telemetry().health.prearm_check
    c.update(0.03, VehicleState.at_rest(t_s=0.03), estimator_healthy=False)
    assert "estimate" in c.arm().reason
    assert c.arm(force=True).result == ACC


def test_disarm_in_air_needs_force():
    c = make()
    c.arm()
    # Taking off: only a reference lifts the vehicle (idling motors at 3 m would be an estimate
    # glitch, which the land detector does not take for a takeoff).
    assert c.takeoff().result == ACC
    flying = VehicleState(1.0, (0.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
    for k in range(20):
        c.update(1.0 + 0.01 * k, flying)
    assert (
        c.landed_state == mavlink.MAV_LANDED_STATE_TAKEOFF
        or c.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    )
    r = c.disarm()
    assert r.result == TEMP and "not landed" in r.reason and c.armed
    assert c.disarm(force=True).result == ACC and not c.armed


def test_preflight_auto_disarm():
    c = make()
    c.arm()
    for k in range(1, 1200):
        c.update(0.01 + 0.01 * k, VehicleState.at_rest(t_s=0.01 + 0.01 * k))
    assert not c.armed  # COM_DISARM_PRFLT = 10 s
    assert "Disarmed by auto preflight disarming" in texts(c)


def test_auto_disarm_timer_unit():
    a = AutoDisarm()
    a.on_arm(0.0)
    assert a.update(1.0, True, False, 2.0, 10.0) is None  # flying
    assert a.update(2.0, True, True, 2.0, 10.0) is None  # just landed
    assert a.update(4.1, True, True, 2.0, 10.0) == "Disarmed by landing"
    a.on_arm(0.0)
    assert a.update(5.0, True, True, -1.0, -1.0) is None and a.update(50.0, True, True, -1.0, -1.0) is None


def test_telemetry_is_ned_from_the_estimate():
    c = make()
    est = VehicleState(
        2.0, (1.0, 2.0, 3.0), (0.5, -0.25, 1.0), (0.1, 0.2, 0.0), (0.0,) * 3, (0.01, 0.02, 0.03)
    )
    c.update(2.0, est)
    t = c.telemetry()
    assert t.position_ned_m == pytest.approx((2.0, 1.0, -3.0))
    assert t.velocity_ned_m_s == pytest.approx((-0.25, 0.5, -1.0))
    assert t.attitude_rpy_rad == pytest.approx((0.1, -0.2, math.pi / 2))  # psi 0 = facing East
    assert t.body_rate_frd_rad_s == pytest.approx((0.01, -0.02, -0.03))
    assert t.heading_deg == 90 and t.climb_rate_m_s == pytest.approx(1.0)
    assert t.relative_alt_m == pytest.approx(3.0, abs=1e-6)
    assert t.time_boot_ms == 2000 and t.mission_state == 1  # NO_MISSION
    # 2 m north is 2 / 110.6 km of latitude at 10.4 deg N
    assert (t.lat_deg - HOME[0]) * 110_600 == pytest.approx(2.0, rel=0.01)
    w, x, y, z = t.attitude_quaternion
    assert w * w + x * x + y * y + z * z == pytest.approx(1.0)
