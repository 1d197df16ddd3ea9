"""`survey fly` against `sitl run` on free loopback ports, and its errors on bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from survey.camera import camera_by_name
from survey.export import write_file
from survey.field import parse_field
from survey.field_demo import READY_RE, Child, free_port
from survey.fly import (
    EXIT_ARM_REFUSED,
    EXIT_BAD_INPUT,
    EXIT_MISSION_REFUSED,
    EXIT_NO_VEHICLE,
    enum_name,
    read_captures,
    wire_items,
)
from survey.mission import MissionItem
from survey.plan import make_plan, thesis_preset_options

from .fake_vehicle import FakeVehicle, M

REPO = Path(__file__).resolve().parents[2]


def survey_fly(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "survey.fly", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def tiny_plan(tmp_path: Path):
    """12 x 6 m, one 6 m lane: take-off, speed, 2 photos 6 m apart, land (8 items)."""
    fld = parse_field("12x6m")
    plan = make_plan(fld, thesis_preset_options(spacing_m=6.0, photo_spacing_m=6.0))
    path = write_file(plan, tmp_path / "tiny.plan")
    return fld, plan, path


def test_wire_items_convert_frames_and_positions():
    nan = math.nan
    items = [
        MissionItem(22, 3, (0, 0, 0, nan, 10.4232523, 37.8881862, 5.0)),
        MissionItem(178, 2, (1, 2.0, -1, 0, 0, 0, 0)),
        MissionItem(21, 3, (0, 0, 0, nan, nan, nan, nan)),
    ]
    w = wire_items(items)
    assert [i.seq for i in w] == [0, 1, 2]
    assert (w[0].frame, w[0].x, w[0].y, w[0].z) == (6, 104232523, 378881862, 5.0)  # GLOBAL_RELATIVE_ALT_INT
    assert (w[1].frame, w[1].param2, w[1].x, w[1].y) == (2, 2.0, 0, 0)  # MAV_FRAME_MISSION unchanged
    assert (w[2].x, w[2].y, w[2].z) == (0, 0, 0.0)  # no position: PX4 lands where it is
    assert math.isnan(w[0].param4)  # NaN yaw travels as NaN ("keep heading")


def test_capture_list_writes_missing_values_as_null(tmp_path):
    from survey.fly import Capture, FlightReport, write_captures

    nan = math.nan
    c = Capture(
        "m1",
        0,
        1,
        12.5,
        "2026-01-01T00:00:00+00:00",
        10.4,
        37.9,
        2455.0,
        5.0,
        nan,
        nan,
        nan,
        "vehicle GLOBAL_POSITION_INT at CAMERA_TRIGGER",
        1.73,
        (36.1, 36.1),
    )
    write_captures(
        FlightReport("m1", "p.plan", "udpin:x", "gopro-hero9-thesis", 1.0, 8, captures=[c]),
        tmp_path / "c.json",
    )
    got = read_captures(tmp_path / "c.json")["captures"][0]
    assert got["roll_deg"] is None and got["lat"] == 10.4 and got["footprint_m"] == [36.1, 36.1]


def test_result_names_come_from_pymavlinks_tables():
    assert enum_name("MAV_RESULT", 2) == "DENIED"
    assert enum_name("MAV_RESULT", 1) == "TEMPORARILY_REJECTED"
    assert enum_name("MAV_MISSION_RESULT", 15) == "OPERATION_CANCELLED"
    assert enum_name("MAV_MISSION_RESULT", 2) == "UNSUPPORTED_FRAME"
    assert enum_name("MAV_RESULT", 200) == "?"


def test_missing_plan_is_a_clear_error(tmp_path):
    r = survey_fly(str(tmp_path / "nope.plan"), "--connect", "udpin:127.0.0.1:1", timeout_s=60)
    assert r.returncode == EXIT_BAD_INPUT
    assert "plan file not found" in r.stderr and "Traceback" not in r.stderr


def test_corrupt_plan_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.plan"
    bad.write_text("{not json")
    r = survey_fly(str(bad), timeout_s=60)
    assert r.returncode == EXIT_BAD_INPUT
    assert "not valid JSON" in r.stderr and "Traceback" not in r.stderr


def test_no_vehicle_is_a_clear_error(tmp_path):
    _, _, plan = tiny_plan(tmp_path)
    port = free_port()
    r = survey_fly(
        str(plan),
        "--connect",
        f"udpin:127.0.0.1:{port}",
        "--heartbeat-timeout",
        "1.5",
        "--captures-out",
        str(tmp_path / "c.json"),
        timeout_s=60,
    )
    assert r.returncode == EXIT_NO_VEHICLE
    assert "no vehicle heartbeat" in r.stderr and "Traceback" not in r.stderr
    doc = read_captures(tmp_path / "c.json")  # the (empty) record is still written, with the reason
    assert doc["captures"] == [] and "no vehicle heartbeat" in doc["error"]


def test_arming_refused_prints_the_vehicles_reason(tmp_path):
    _, plan, plan_path = tiny_plan(tmp_path)
    port = free_port()
    with FakeVehicle(port) as v:
        r = survey_fly(
            str(plan_path), "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "30", timeout_s=60
        )
    assert r.returncode == EXIT_ARM_REFUSED, r.stderr
    assert "arming refused: COMMAND_ACK DENIED (2)" in r.stderr
    assert "Preflight Fail: battery low" in r.stderr and "Traceback" not in r.stderr
    assert sorted(v.items) == list(range(8))  # the whole mission went up before arming was tried


def test_vehicle_that_never_takes_off_is_reported(tmp_path):
    _, plan, plan_path = tiny_plan(tmp_path)
    port = free_port()
    with FakeVehicle(port, arm_result=M.MAV_RESULT_ACCEPTED):
        r = survey_fly(
            str(plan_path), "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "30", timeout_s=60
        )
    assert r.returncode == EXIT_ARM_REFUSED, r.stderr
    assert "disarmed without taking off" in r.stderr and "auto preflight disarming" in r.stderr


def test_mission_refused_prints_the_ack_result(tmp_path):
    _, plan, plan_path = tiny_plan(tmp_path)
    port = free_port()
    with FakeVehicle(port, mission_result=M.MAV_MISSION_NO_SPACE):
        r = survey_fly(
            str(plan_path), "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "30", timeout_s=60
        )
    assert r.returncode == EXIT_MISSION_REFUSED, r.stderr
    assert "mission refused: MISSION_ACK NO_SPACE (4)" in r.stderr and "fake says no" in r.stderr


def test_fly_tiny_plan_on_sitl_records_photos_at_the_planned_points(tmp_path):
    fld, plan, plan_path = tiny_plan(tmp_path)
    # A terrain-frame waypoint, which this vehicle (like PX4 without terrain data) refuses.
    doc = json.loads(plan_path.read_text())
    terrain = json.loads(json.dumps(doc))
    survey_items = terrain["mission"]["items"][2]["TransectStyleComplexItem"]["Items"]
    survey_items[0]["frame"] = 10
    terrain_path = tmp_path / "terrain.plan"
    terrain_path.write_text(json.dumps(terrain))
    gcs, api = free_port(), free_port()
    vehicle = Child(
        "sitl",
        [
            sys.executable,
            "-m",
            "sitl.cli",
            "run",
            "--gcs-port",
            str(gcs),
            "--api-port",
            str(api),
            "--gcs-bind-port",
            "0",
            "--api-bind-port",
            "0",
            "--speed",
            "20",
            "--controller",
            "stsmc",
            "--quiet",
        ],
        tmp_path / "sitl.log",
    )
    try:
        vehicle.wait_for(READY_RE, 60.0)
        refused = survey_fly(str(terrain_path), "--connect", f"udpin:127.0.0.1:{gcs}", timeout_s=60)
        out = tmp_path / "captures.json"
        r = survey_fly(
            str(plan_path),
            "--connect",
            f"udpin:127.0.0.1:{gcs}",
            "--captures-out",
            str(out),
            "--mission-id",
            "tiny-1",
            "--timeout",
            "150",
            "--json",
            timeout_s=200,
        )
    finally:
        vehicle.stop()
    assert refused.returncode == EXIT_MISSION_REFUSED, refused.stderr[-2000:]
    assert "mission refused: MISSION_ACK UNSUPPORTED_FRAME (2)" in refused.stderr
    assert r.returncode == 0, r.stderr[-3000:]
    report = json.loads(r.stdout)
    assert report == read_captures(out)
    assert report["completed"] and report["items"] == 8 and report["reached"] == list(range(8))
    # progress lines, and the vehicle's own words, on stderr
    assert "fly: item" in r.stderr and "Mission finished" in r.stderr
    caps = report["captures"]
    assert len(caps) == 2 == report["expected_photos"]
    cam = camera_by_name("gopro-hero9-thesis")
    planned = plan.captures_xy
    for i, c in enumerate(caps):
        assert c["mission_id"] == "tiny-1" and c["index"] == i and c["time_utc"]
        (x,), (y,) = fld.to_local([c["lon"]], [c["lat"]])
        miss = min(math.hypot(x - px, y - py) for px, py in planned)
        assert miss < 1.0, f"photo {i} {miss:.2f} m from the nearest planned capture point"
        assert c["relative_alt_m"] == pytest.approx(5.0, abs=0.3)
        assert c["gsd_mm_px"] == pytest.approx(cam.gsd_mm_px(c["relative_alt_m"] - 1.0))
        assert c["footprint_m"][0] == pytest.approx(cam.footprint_m(c["relative_alt_m"] - 1.0)[0])
        assert all(math.isfinite(c[k]) for k in ("roll_deg", "pitch_deg", "yaw_deg"))
        # our pairing (vehicle position at CAMERA_TRIGGER) agrees with the sim camera's own report
        cr = c["camera_reported"]
        (cx,), (cy,) = fld.to_local([cr["lon"]], [cr["lat"]])
        assert math.hypot(cx - x, cy - y) < 0.5
    # photos are one pitch (6 m) apart along the lane
    (x0, x1), (y0, y1) = fld.to_local([c["lon"] for c in caps], [c["lat"] for c in caps])
    assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(6.0, abs=1.0)
