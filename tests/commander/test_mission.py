"""Missions: the upload check refuses what cannot be flown; the executor flies takeoff,
waypoints (with camera distance triggering), DO_JUMP, RTL and landing in closed loop."""

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode, MissionItem
from flightcore.commander.geo import LocalFrame
from flightcore.commander.mission import check_mission

from .commander_loop import HOME, ClosedLoop

REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MIS = mavlink.MAV_FRAME_MISSION
FRAME = LocalFrame(*HOME)


def wp(seq, x, y, z, cmd=mavlink.MAV_CMD_NAV_WAYPOINT, frame=REL, p1=0.0, p2=0.0, p3=0.0, p4=math.nan):
    lat, lon, _ = FRAME.to_geodetic((x, y, 0.0))
    return MissionItem(
        seq, frame, cmd, int(seq == 0), 1, p1, p2, p3, p4, round(lat * 1e7), round(lon * 1e7), z
    )


def do(seq, cmd, p1=0.0, p2=0.0, p3=0.0, p4=0.0):
    return MissionItem(seq, MIS, cmd, 0, 1, p1, p2, p3, p4, 0, 0, 0.0)


def renumber(items):
    return [
        MissionItem(
            i,
            *(
                getattr(it, f)
                for f in (
                    "frame",
                    "command",
                    "current",
                    "autocontinue",
                    "param1",
                    "param2",
                    "param3",
                    "param4",
                    "x",
                    "y",
                    "z",
                )
            ),
        )
        for i, it in enumerate(items)
    ]


def test_check_accepts_a_survey_mission():
    items = renumber(
        [
            wp(0, 0, 0, 5, mavlink.MAV_CMD_NAV_TAKEOFF),
            do(0, 206, 5.0),
            wp(0, 10, 0, 5),
            do(0, 178, 1, 2.0, -1),
            wp(0, 10, 10, math.nan, p1=2.0, p2=1.0),
            do(0, 177, 2, 1),
            do(0, mavlink.MAV_CMD_NAV_DELAY, 1.0),
            do(0, mavlink.MAV_CMD_NAV_LOITER_TIME, 2.0),
            do(0, 2000, 0, 1.0, 3),
            do(0, 2001),
            do(0, 203, 0, 0, 0, 0),
            wp(0, 0, 0, 0, mavlink.MAV_CMD_NAV_LAND),
            do(0, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH),
        ]
    )
    # LOITER_TIME with no position uses the frame of a DO item: give it a global frame
    items[7] = MissionItem(7, REL, mavlink.MAV_CMD_NAV_LOITER_TIME, 0, 1, 2.0, 0, 0, 0, 0, 0, math.nan)
    r = check_mission(items, HOME[2])
    assert r.result == mavlink.MAV_MISSION_ACCEPTED, r.reason


@pytest.mark.parametrize(
    "item,code,words",
    [
        (
            do(1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -90),
            mavlink.MAV_MISSION_UNSUPPORTED,
            "DO_GIMBAL_MANAGER_PITCHYAW",
        ),
        (do(1, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF), mavlink.MAV_MISSION_UNSUPPORTED, "not supported"),
        (
            MissionItem(1, mavlink.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, 0, 10, 10, -5),
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
            "frame",
        ),
        (
            MissionItem(
                1, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 16, 0, 1, 0, 0, 0, 0, 104232523, 378881862, 5
            ),
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
            "frame",
        ),
        (do(1, 177, 9, 1), mavlink.MAV_MISSION_INVALID_PARAM1, "jump target"),
        (do(1, 177, 1, 1), mavlink.MAV_MISSION_INVALID_PARAM1, "jump target"),
        (do(1, 177, 0, -1), mavlink.MAV_MISSION_INVALID_PARAM2, "repeat"),
        (do(1, mavlink.MAV_CMD_NAV_DELAY, -1, 12, 0), mavlink.MAV_MISSION_UNSUPPORTED, "time-of-day"),
        (wp(1, 5, 5, -3), mavlink.MAV_MISSION_INVALID_PARAM7, "below home"),
        (
            MissionItem(1, REL, 16, 0, 1, 0, 0, 0, 0, 0, 0, 5),
            mavlink.MAV_MISSION_INVALID_PARAM5_X,
            "latitude",
        ),
        (wp(1, 5, 5, 5, p1=-2), mavlink.MAV_MISSION_INVALID_PARAM1, "hold"),
        (do(1, 2000, 0, -1.0, 3), mavlink.MAV_MISSION_INVALID, "IMAGE_START_CAPTURE"),
        (
            MissionItem(2, REL, 16, 0, 1, 0, 0, 0, 0, 104232523, 378881862, 5),
            mavlink.MAV_MISSION_INVALID_SEQUENCE,
            "seq",
        ),
    ],
)
def test_check_refuses_with_reason(item, code, words):
    items = [wp(0, 0, 0, 5, mavlink.MAV_CMD_NAV_TAKEOFF), item]
    r = check_mission(items, HOME[2])
    assert r.result == code
    assert words in r.reason and "item 1" in r.reason


def test_backend_check_never_raises():
    cl = ClosedLoop()
    assert cl.cmd.check_mission([object()]).result == mavlink.MAV_MISSION_ERROR  # type: ignore[list-item]
    assert cl.cmd.check_mission([]).result == mavlink.MAV_MISSION_ACCEPTED
    cl.cmd.set_mission([])
    assert cl.cmd.set_mode(FlightMode.AUTO_MISSION).result != mavlink.MAV_RESULT_ACCEPTED


def _events(cl, kind):
    return [e.data for e in cl.events if e.kind == kind]


@pytest.mark.parametrize("estimator", ["truth", "ekf"])
def test_survey_mission_closed_loop(estimator):
    """Takeoff, 4 waypoints of a 20 m square at 5 m with a camera shot every 5 m, RTL, land,
    disarm, flown by the STSMC on the thesis plant (on the true state, and on the EKF with
    px4-sitl sensor noise). `pytest -s` prints the tracking error."""
    cl = ClosedLoop(estimator=estimator)
    cl.cmd.parameters.set("RTL_RETURN_ALT", 8.0)
    cl.cmd.parameters.set("RTL_DESCEND_ALT", 4.0)
    items = renumber(
        [
            wp(0, 0, 0, 5, mavlink.MAV_CMD_NAV_TAKEOFF),
            do(0, 206, 5.0),
            wp(0, 20, 0, 5),
            wp(0, 20, 20, 5),
            wp(0, 0, 20, 5, p1=1.0),
            wp(0, 0, 0, 5),
            do(0, 206, 0.0),
            do(0, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH),
        ]
    )
    assert cl.cmd.check_mission(items).result == mavlink.MAV_MISSION_ACCEPTED
    cl.cmd.set_mission(items)
    cl.settle(0.5)
    assert cl.cmd.set_mode(FlightMode.AUTO_MISSION).result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.cmd.telemetry().mission_state == 2  # NOT_STARTED
    assert cl.cmd.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_RTL, 90.0)
    assert cl.cmd.telemetry().mission_state == 5  # COMPLETE
    assert cl.run_until(lambda: not cl.cmd.armed, 40.0)
    reached = [d["seq"] for d in _events(cl, "mission_item_reached")]
    assert reached == list(range(len(items)))
    tol = 0.1 if estimator == "truth" else 0.3  # the EKF's vertical error
    assert cl.trace.max_z == pytest.approx(8.0, abs=tol)  # climbed to RTL_RETURN_ALT
    p = cl.plant.state.position_m
    assert math.hypot(p[0], p[1]) < 0.3 + 2 * tol and p[2] < 0.05  # landed at home
    # camera: first shot when enabled, then one per 5 m of ground distance: 80 m of square
    shots = _events(cl, "camera_image_captured")
    assert 15 <= len(shots) <= 18
    assert [s["index"] for s in shots] == list(range(len(shots)))
    assert len(_events(cl, "camera_trigger")) == len(shots)
    for a, b in zip(shots[1:], shots[2:]):  # positions are the estimate's, as a camera logs them
        assert math.hypot(b["x_m"] - a["x_m"], b["y_m"] - a["y_m"]) == pytest.approx(5.0, abs=0.3)
    assert all(abs(s["relative_alt_m"] - 5.0) < tol for s in shots[1:])
    # the reference was tracked: true position vs reference along the mission
    tr = cl.trace
    print(
        f"\nsurvey mission ({estimator}): {cl.t:.1f} s, |ref - true| horizontal RMS "
        f"{tr.rms(tr.err_xy):.3f} m (max {max(tr.err_xy):.3f}), vertical RMS {tr.rms(tr.err_z):.3f} m, "
        f"estimate error horizontal RMS {tr.rms(tr.est_err_xy):.3f} m, vertical {tr.rms(tr.est_err_z):.3f} m, "
        f"{len(shots)} photos"
    )
    if estimator == "truth":
        assert tr.rms(tr.err_xy) < 0.05 and max(tr.err_xy) < 0.2 and tr.rms(tr.err_z) < 0.05
    else:
        assert tr.rms(tr.err_xy) < 0.3 and max(tr.err_xy) < 0.6 and tr.rms(tr.err_z) < 0.2
    assert "Mission finished, returning to launch" in cl.texts()


def test_do_jump_repeats():
    cl = ClosedLoop()
    items = renumber(
        [
            wp(0, 0, 0, 3, mavlink.MAV_CMD_NAV_TAKEOFF),
            wp(0, 4, 0, 3),
            wp(0, 0, 0, 3),
            do(0, 177, 1, 2),
            wp(0, 0, 0, 0, mavlink.MAV_CMD_NAV_LAND),
        ]
    )
    cl.cmd.set_mission(items)
    cl.settle(0.2)
    assert cl.cmd.start_mission().result == mavlink.MAV_RESULT_ACCEPTED  # MISSION_START arms
    assert cl.cmd.armed
    assert cl.run_until(lambda: not cl.cmd.armed, 90.0)
    reached = [d["seq"] for d in _events(cl, "mission_item_reached")]
    # 1, 2 flown three times (once + 2 repeats), the jump passed through 3 times, then land
    assert reached == [0, 1, 2, 3, 1, 2, 3, 1, 2, 3, 4]
    assert cl.cmd.telemetry().mission_state == 5
    assert "Mission finished, landed" in cl.texts()


def test_mission_from_ground_without_takeoff_item_climbs_first():
    cl = ClosedLoop()
    cl.cmd.parameters.set("MIS_TAKEOFF_ALT", 3.0)
    items = renumber([wp(0, 5, 0, 2), wp(0, 0, 0, 0, mavlink.MAV_CMD_NAV_LAND)])
    cl.cmd.set_mission(items)
    cl.settle(0.2)
    cl.cmd.start_mission()
    assert cl.run_until(lambda: not cl.cmd.armed, 60.0)
    assert cl.trace.max_z == pytest.approx(3.0, abs=0.05)
    assert [d["seq"] for d in _events(cl, "mission_item_reached")] == [0, 1]


def test_mavsdk_flow_takeoff_then_mission_then_rtl_and_rearm():
    """MAVSDK's sequence: arm (in Hold), takeoff(), upload 4 waypoints, DO_SET_MODE Mission in
    the air, mission finished -> loiter, return_to_launch(), auto-disarm, and arm again."""
    cl = ClosedLoop()
    cl.cmd.parameters.set("MIS_TAKEOFF_ALT", 5.0)
    cl.cmd.parameters.set("RTL_RETURN_ALT", 5.0)
    cl.settle(0.2)
    assert cl.cmd.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.cmd.takeoff(math.nan, math.nan, math.nan, math.nan).result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LOITER, 10.0)
    items = renumber([wp(0, 10, 0, 5), wp(0, 10, 10, 5), wp(0, 0, 10, 5), wp(0, 0, 0, 5)])
    cl.cmd.set_mission(items)
    assert cl.cmd.set_mode(FlightMode.AUTO_MISSION).result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.run_until(lambda: cl.cmd.telemetry().mission_state == 5, 60.0)
    assert cl.cmd.mode is FlightMode.AUTO_LOITER and "Mission finished, loitering" in cl.texts()
    assert [d["seq"] for d in _events(cl, "mission_item_reached")] == [0, 1, 2, 3]
    assert cl.cmd.return_to_launch().result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.run_until(lambda: not cl.cmd.armed, 30.0)
    assert cl.cmd.mode is FlightMode.AUTO_LOITER  # left RTL on disarm, so arming works again
    assert cl.cmd.arm().result == mavlink.MAV_RESULT_ACCEPTED
