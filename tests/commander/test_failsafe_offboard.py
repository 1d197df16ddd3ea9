"""Each failsafe fires with its STATUSTEXT and does its action; offboard position / velocity."""

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode, OffboardSetpoint
from flightcore.commander.failsafe import Action, FailsafeInputs, FailsafeMonitor

from .commander_loop import ClosedLoop

LOCAL = mavlink.MAV_FRAME_LOCAL_NED


def airborne(alt=5.0):
    cl = ClosedLoop()
    cl.cmd.parameters.set("MIS_TAKEOFF_ALT", alt)
    cl.settle(0.2)
    cl.cmd.arm()
    cl.cmd.takeoff()
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LOITER, 15.0)
    return cl


def fired(cl, words):
    return [t for t in cl.texts() if words in t]


def test_gcs_link_loss_triggers_nav_dll_act():
    cl = airborne()
    cl.cmd.parameters.set("NAV_DLL_ACT", 3)  # Land
    cl.cmd.parameters.set("COM_DL_LOSS_T", 5)
    for _ in range(3):  # a GCS beats for a while...
        cl.cmd.on_gcs_heartbeat(cl.t)
        cl.run(1.0)
    t_last = cl.t - 1.0
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LAND, 10.0)
    assert cl.t - t_last == pytest.approx(5.0, abs=0.05)
    msg = fired(cl, "GCS connection lost")
    assert msg and "Land" in msg[0] and "NAV_DLL_ACT=3" in msg[0]
    assert cl.cmd.telemetry().failsafe
    cl.cmd.on_gcs_heartbeat(cl.t)
    cl.run(0.1)
    assert fired(cl, "GCS connection regained")
    assert cl.run_until(lambda: not cl.cmd.armed, 20.0)


def test_gcs_link_loss_disabled_by_default_only_warns():
    cl = airborne()
    cl.cmd.on_gcs_heartbeat(cl.t)
    cl.run(11.0)
    assert cl.cmd.mode is FlightMode.AUTO_LOITER
    assert fired(cl, "GCS connection lost")


def test_offboard_flight_and_loss_failsafe_holds():
    cl = airborne(3.0)
    sp = OffboardSetpoint(cl.t, 2552, LOCAL, position_ned_m=(4.0, 2.0, -6.0), yaw_rad=0.0)
    cl.cmd.offboard_setpoint(sp)
    assert cl.cmd.set_mode(FlightMode.OFFBOARD).result == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(120):  # stream at 20 Hz for 6 s, as MAVSDK does
        cl.cmd.offboard_setpoint(sp)
        cl.run(0.05)
    p = cl.plant.state.position_m
    assert (p[0], p[1], p[2]) == pytest.approx((2.0, 4.0, 6.0), abs=0.05)  # NED (4, 2, -6) = ENU (2, 4, 6)
    assert math.remainder(cl.plant.state.euler_rad[2] - math.pi / 2, 2 * math.pi) == pytest.approx(
        0, abs=0.02
    )
    # velocity setpoints (mask 2503): 1 m/s north
    vel = OffboardSetpoint(cl.t, 2503, LOCAL, velocity_ned_m_s=(1.0, 0.0, 0.0))
    for _ in range(60):
        cl.cmd.offboard_setpoint(vel)
        cl.run(0.05)
    v = cl.plant.state.velocity_m_s
    assert v[1] == pytest.approx(1.0, abs=0.05) and abs(v[0]) < 0.05 and abs(v[2]) < 0.05
    # stop streaming: after COM_OF_LOSS_T (1 s) COM_OBL_RC_ACT=0 -> Position (hold)
    t_stop = cl.t
    assert cl.run_until(lambda: cl.cmd.mode is not FlightMode.OFFBOARD, 3.0)
    assert cl.t - t_stop == pytest.approx(1.0, abs=0.1)
    assert cl.cmd.mode is FlightMode.POSCTL
    assert fired(cl, "no offboard setpoint") and "Position hold" in fired(cl, "no offboard setpoint")[0]
    cl.run(4.0)
    assert math.hypot(*cl.plant.state.velocity_m_s) < 0.05  # braked and holding


def test_geofence_breach_returns():
    cl = airborne(3.0)
    cl.cmd.parameters.set("GF_MAX_HOR_DIST", 10.0)
    cl.cmd.parameters.set("GF_ACTION", 3)  # Return
    cl.cmd.parameters.set("RTL_RETURN_ALT", 5.0)
    lat, lon, _ = cl.frame.to_geodetic((20.0, 0.0, 0.0))
    assert cl.cmd.reposition(lat, lon, math.nan).result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_RTL, 20.0)
    assert 10.0 < math.hypot(*cl.plant.state.position_m[:2]) < 10.6
    msg = fired(cl, "Geofence breached")
    assert msg and "GF_MAX_HOR_DIST" in msg[0] and "Return" in msg[0]
    assert cl.run_until(lambda: not cl.cmd.armed, 40.0)
    assert math.hypot(*cl.plant.state.position_m[:2]) < 0.3


def test_vertical_geofence_holds_by_default():
    cl = airborne(3.0)
    cl.cmd.parameters.set("GF_MAX_VER_DIST", 5.0)
    assert (
        cl.cmd.reposition(math.nan, math.nan, cl.frame.home_alt_m + 8.0).result == mavlink.MAV_RESULT_ACCEPTED
    )
    assert cl.run_until(lambda: bool(fired(cl, "Geofence breached")), 10.0)
    assert cl.cmd.mode is FlightMode.AUTO_LOITER and "Hold" in fired(cl, "Geofence breached")[0]


def test_low_battery_warn_then_rtl_then_land():
    cl = airborne(3.0)
    cl.cmd.parameters.set("COM_LOW_BAT_ACT", 3)
    cl.cmd.parameters.set("BAT1_CAPACITY", 40.0)  # a tiny pack: ~40 s of hover
    assert cl.run_until(lambda: bool(fired(cl, "Low battery")), 30.0)
    assert cl.cmd.mode is FlightMode.AUTO_LOITER  # low = warning only
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_RTL, 30.0)
    assert fired(cl, "Critical battery level") and "Return" in fired(cl, "Critical battery level")[0]
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LAND, 30.0)
    assert "activating Land" in fired(cl, "Emergency battery level")[0]
    assert cl.run_until(lambda: not cl.cmd.armed, 60.0)
    assert cl.plant.state.position_m[2] < 0.05


def test_failsafe_monitor_unit_latching():
    m = FailsafeMonitor()
    p = {
        "COM_DL_LOSS_T": 10,
        "NAV_DLL_ACT": 2,
        "COM_OF_LOSS_T": 1.0,
        "COM_OBL_RC_ACT": 4,
        "GF_MAX_HOR_DIST": 50.0,
        "GF_MAX_VER_DIST": 0.0,
        "GF_ACTION": 5,
        "BAT_LOW_THR": 0.15,
        "BAT_CRIT_THR": 0.07,
        "BAT_EMERGEN_THR": 0.05,
        "COM_LOW_BAT_ACT": 2,
    }.__getitem__

    def x(t, **kw):
        base = dict(
            t_s=t,
            armed=True,
            landed=False,
            mode=FlightMode.AUTO_MISSION,
            last_gcs_heartbeat_s=0.0,
            last_offboard_setpoint_s=None,
            position_rel_home_m=(0.0, 0.0, 5.0),
            battery_remaining=0.9,
        )
        base.update(kw)
        return FailsafeInputs(**base)

    assert m.update(x(5.0), p) == []
    d = m.update(x(10.5), p)
    assert [a.action for a in d] == [Action.RTL]
    assert m.update(x(11.0), p) == []  # latched: fires once
    d = m.update(x(12.0, position_rel_home_m=(60.0, 0.0, 5.0), last_gcs_heartbeat_s=11.9), p)
    assert [a.source for a in d] == ["gcs_link", "geofence"] and d[1].action is Action.LAND
    d = m.update(x(13.0, mode=FlightMode.AUTO_LAND, battery_remaining=0.06, last_gcs_heartbeat_s=12.9), p)
    assert [(a.source, a.action) for a in d] == [("battery", Action.WARN)]  # already landing
    d = m.update(
        x(14.0, mode=FlightMode.OFFBOARD, last_offboard_setpoint_s=12.5, last_gcs_heartbeat_s=13.9), p
    )
    assert [(a.source, a.action) for a in d] == [("offboard", Action.LAND)]


def test_offboard_velocity_with_yaw_turns_smoothly_and_body_frame():
    cl = airborne(3.0)
    yaw0 = cl.plant.state.euler_rad[2]
    # MAVSDK set_velocity_ned: 0.5 m/s east, yaw to NED 90 deg (face east, ENU psi = 0)
    sp = OffboardSetpoint(cl.t, 2503, LOCAL, velocity_ned_m_s=(0.0, 0.5, 0.0), yaw_rad=math.pi / 2)
    cl.cmd.offboard_setpoint(sp)
    assert cl.cmd.set_mode(FlightMode.OFFBOARD).result == mavlink.MAV_RESULT_ACCEPTED
    yaws = []
    for _ in range(80):
        cl.cmd.offboard_setpoint(sp)
        cl.run(0.05)
        yaws.append(cl.plant.state.euler_rad[2])
    rates = [abs(math.remainder(b - a, 2 * math.pi)) / 0.05 for a, b in zip(yaws, yaws[1:])]
    assert max(rates) < math.radians(45.0) * 1.3  # MPC_YAWRAUTO_MAX, no step
    assert math.remainder(yaws[-1], 2 * math.pi) == pytest.approx(0.0, abs=0.03)
    assert abs(math.remainder(yaw0 - yaws[-1], 2 * math.pi)) > 1.0
    assert cl.plant.state.velocity_m_s[0] == pytest.approx(0.5, abs=0.05)
    # BODY_NED velocity: 1 m/s forward while facing east = east in the world
    body = OffboardSetpoint(
        cl.t, 1479, mavlink.MAV_FRAME_BODY_NED, velocity_ned_m_s=(1.0, 0.0, 0.0), yaw_rate_rad_s=0.0
    )
    for _ in range(60):
        cl.cmd.offboard_setpoint(body)
        cl.run(0.05)
    v = cl.plant.state.velocity_m_s
    assert v[0] == pytest.approx(1.0, abs=0.05) and abs(v[1]) < 0.05


def test_position_estimate_loss_lands():
    cl = airborne(3.0)
    t0 = cl.t
    orig = cl.cmd.update

    def unhealthy(*a, **kw):  # the estimator reports no valid position from now on
        kw["estimator_healthy"] = False
        return orig(*a, **kw)

    cl.cmd.update = unhealthy
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LAND, 3.0)
    assert cl.t - t0 == pytest.approx(1.0, abs=0.05)  # COM_POS_FS_DELAY
    assert fired(cl, "position estimate lost")
    assert cl.run_until(lambda: not cl.cmd.armed, 20.0)
