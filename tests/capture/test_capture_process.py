"""`survey capture` against a scripted autopilot: kill -9 mid-flight and restart (nothing lost or posted
twice), autopilot link lost (captures keep queueing, geotags say so), the trigger-time geotag."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import time
from pathlib import Path

import httpx
import pytest

from .capture_helpers import REPO, FakeAutopilot, capture_cmd, capture_service, free_port, write_plan

pytestmark = pytest.mark.slow


def _start(args: list[str], log: Path) -> subprocess.Popen:
    import os

    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}
    return subprocess.Popen(
        args, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=open(log, "a"), text=True
    )


def _wait_log(log: Path, text: str, count: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if log.exists() and log.read_text().count(text) >= count:
            return
        time.sleep(0.05)
    raise TimeoutError(f"{count} x {text!r} not in {log} within {timeout_s} s:\n{log.read_text()[-2000:]}")


def _service_records(url: str, mission: str) -> list[dict]:
    with httpx.Client(base_url=url) as c:
        r = c.get(f"/missions/{mission}/map.geojson")
        ids = [f["properties"]["id"] for f in r.json()["features"]] if r.status_code == 200 else []
        return [c.get(f"/captures/{i}").json() for i in ids]


def test_kill_9_mid_flight_and_restart_loses_and_duplicates_nothing(tmp_path):
    plan_path, plan = write_plan(tmp_path / "plan")
    port = free_port()
    out, log, mission = tmp_path / "cap", tmp_path / "capture.log", "kill9"
    lat0, lon0 = plan.field.to_lonlat([6.0], [2.0])[1][0], plan.field.to_lonlat([6.0], [2.0])[0][0]
    with capture_service(tmp_path / "svc.sqlite") as url, FakeAutopilot(port, lat0, lon0) as ap:
        # 640 x 480 photos: rendering takes long enough that photos are still in the pipeline at the kill
        args = capture_cmd(port, plan_path, out, mission, url, "--sim-frame", "640x480")
        first = _start(args, log)
        _wait_log(log, "survey capture: ready", 1, 30)
        time.sleep(1.5)  # clock sync, ground truth flowing
        for _ in range(4):
            ap.trigger()
            time.sleep(0.25)
        _wait_log(log, "capture: #3 ", 1, 20)  # the 4th shot is taken; renders/posts still pending
        first.send_signal(signal.SIGKILL)
        first.wait(10)
        killed_states = {r["state"] for r in _queue_rows(out)}
        second = _start(args, log)
        _wait_log(log, "survey capture: ready", 2, 30)
        time.sleep(1.0)
        for _ in range(3):
            ap.trigger()
            time.sleep(0.25)
        _wait_log(log, "capture: #6 ", 1, 20)
        second.send_signal(signal.SIGINT)
        assert second.wait(90) == 0, log.read_text()[-3000:]
        records = _service_records(url, mission)
    rows = _queue_rows(out)
    seqs = sorted(r["provenance"]["trigger_seq"] for r in records)
    posted = [r for r in rows if r["state"] == "posted"]
    report = {
        "triggers": ap.seq,
        "posted": len(posted),
        "in_service": len(records),
        "lost": ap.seq - len(set(seqs)),
        "duplicated": len(seqs) - len(set(seqs)),
        "states_at_kill": sorted(killed_states),
    }
    (tmp_path / "fault_kill9.json").write_text(json.dumps(report))
    print("kill -9:", report)
    assert killed_states - {"posted"}, "the kill should have caught photos mid-pipeline"
    assert seqs == list(range(ap.seq)), report
    assert report["lost"] == 0 and report["duplicated"] == 0 and len(posted) == ap.seq


def _queue_rows(out: Path) -> list[dict]:
    from survey.capture.queue import CaptureQueue

    q = CaptureQueue(out / "queue.sqlite")
    try:
        return q.all()
    finally:
        q.close()


def test_link_lost_captures_keep_queueing_and_geotags_say_so(tmp_path):
    plan_path, plan = write_plan(tmp_path / "plan")
    port = free_port()
    out, log, mission = tmp_path / "cap", tmp_path / "capture.log", "linklost"
    lon0, lat0 = (v[0] for v in plan.field.to_lonlat([6.0], [2.0]))
    with FakeAutopilot(port, lat0, lon0) as ap:
        proc = _start(capture_cmd(port, plan_path, out, mission, None, "--sim-frame", "160x120"), log)
        _wait_log(log, "survey capture: ready", 1, 30)
        time.sleep(1.5)
        # Camera Protocol v2: an interval sequence on our component, timed on the companion's clock
        ap.conn.mav.command_long_send(1, 100, 2000, 0, 0, 0.5, 6, 0, 0, 0, 0)
        _wait_log(log, "capture: #1 ", 1, 10)
        ap.link_up = False  # the autopilot goes silent: no positions, no truth
        _wait_log(log, "capture: #5 ", 1, 20)
        proc.send_signal(signal.SIGINT)
        proc.wait(60)
    rows = _queue_rows(out)
    assert len(rows) == 6
    lost = [
        r
        for r in rows
        if "link lost" in (r["geotag"] or {}).get("source", "")
        or "nearest sample" in (r["geotag"] or {}).get("source", "")
    ]
    ok = [r for r in rows if r not in lost]
    assert ok and lost, [r["geotag"]["source"] for r in rows]
    for r in lost:
        assert r["geotag"]["accuracy_h_m"] > ok[0]["geotag"]["accuracy_h_m"] + 1.0
    # the sim camera has no truth after the link went: those photos fail, recorded, not dropped
    states = {r["state"] for r in rows}
    assert states <= {"tagged", "failed"}
    print("link lost:", [(r["seq"], r["state"], r["geotag"]["source"][:60]) for r in rows])


def test_geotag_is_interpolated_at_the_trigger_time(tmp_path):
    """2 m/s North, triggers between 50 Hz samples: geotag within 5 cm of the truth at trigger time, EXIF
    GPS (read by Pillow) equal to the geotag, an estimate 0.2 m East of the truth shows as 0.2 m error."""
    from survey.capture.exif import read_gps

    plan_path, plan = write_plan(tmp_path / "plan")
    port = free_port()
    out, log = tmp_path / "cap", tmp_path / "capture.log"
    lon0, lat0 = (v[0] for v in plan.field.to_lonlat([6.0], [2.0]))
    with FakeAutopilot(port, lat0, lon0, true_offset_m=0.2) as ap:
        proc = _start(capture_cmd(port, plan_path, out, "geo", None, "--sim-frame", "160x120"), log)
        _wait_log(log, "survey capture: ready", 1, 30)
        time.sleep(1.5)
        shots = []
        for _ in range(3):
            shots.append(ap.trigger())
            time.sleep(0.33)
        _wait_log(log, "capture: #2 ", 1, 10)
        proc.send_signal(signal.SIGINT)
        proc.wait(60)
    rows = {r["seq"]: r for r in _queue_rows(out)}
    for seq, t in shots:
        g = rows[seq]["geotag"]
        lat_true, lon_true = ap.true_latlon(t)
        north_err = (g["lat"] - lat_true) * 111_320.0
        east_err = (g["lon"] - lon_true) * 111_320.0 * math.cos(math.radians(lat_true))
        assert abs(north_err) < 0.05 and abs(east_err - 0.2) < 0.05, (north_err, east_err)
        tp = rows[seq]["shot"]["extra"]["true_pose"]  # the sim camera photographed from the truth
        assert abs((tp["lat"] - lat_true) * 111_320.0) < 0.05 and abs(tp["lon"] - lon_true) < 1e-7
        elat, elon, _ = read_gps(Path(rows[seq]["tagged_path"]))
        assert abs(elat - g["lat"]) < 1e-8 and abs(elon - g["lon"]) < 1e-8
        assert (
            "interpolated at CAMERA_TRIGGER time" in g["source"]
            and g["utc_source"] == "autopilot SYSTEM_TIME"
        )
    sidecar = (out / "geo.txt").read_text().splitlines()
    assert sidecar[0] == "EPSG:4326" and len(sidecar) == 4
    assert (out / "geotags_pix4d.csv").read_text().startswith("imagename,latitude,longitude,altitude")


def test_mavlink_camera_backend_takes_re_requests_and_fetches(tmp_path):
    """--camera mavlink: IMAGE_START_CAPTURE to component 100 on each CAMERA_TRIGGER, the lost first
    CAMERA_IMAGE_CAPTURED re-requested by index, the file fetched from its URL, geotagged."""
    from .capture_helpers import FakeAutopilotWithCamera

    plan_path, plan = write_plan(tmp_path / "plan")
    port = free_port()
    out, log = tmp_path / "cap", tmp_path / "capture.log"
    (tmp_path / "cam").mkdir()
    lon0, lat0 = (v[0] for v in plan.field.to_lonlat([6.0], [2.0]))
    with FakeAutopilotWithCamera(port, lat0, lon0, tmp_path / "cam") as ap:
        args = capture_cmd(port, plan_path, out, "mav", None)
        args[args.index("--camera") + 1] = "mavlink"
        proc = _start(args, log)
        _wait_log(log, "survey capture: ready", 1, 30)
        time.sleep(1.0)
        for _ in range(2):
            ap.trigger()
            time.sleep(0.3)
        _wait_log(log, "capture: #1 ", 1, 20)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 0, log.read_text()[-2000:]
    rows = _queue_rows(out)
    assert [r["state"] for r in rows] == ["tagged", "tagged"]
    assert ap.re_requests >= 1
    assert [r["shot"]["extra"]["image_index"] for r in rows] == [0, 1]
    assert rows[0]["shot"]["camera_model"] == "HERO9 Black"


def test_plan_trigger_hover_and_capture_at_the_plans_points(tmp_path):
    """--trigger plan: the companion fires once per plan capture point when the vehicle hovers there
    (within --radius, slower than 0.3 m/s); flying past a point fast does not fire."""
    plan_path, plan = write_plan(tmp_path / "plan")
    (px, py) = plan.captures_xy[0]
    lon0, lat0 = (v[0] for v in plan.field.to_lonlat([px], [py]))
    port = free_port()
    out, log = tmp_path / "cap", tmp_path / "capture.log"
    with FakeAutopilot(port, lat0, lon0, speed_m_s=0.0):
        proc = _start(
            capture_cmd(port, plan_path, out, "plan", None, "--trigger", "plan", "--sim-frame", "160x120"),
            log,
        )
        _wait_log(log, "survey capture: ready", 1, 30)
        _wait_log(log, "capture: #0 ", 1, 15)
        time.sleep(1.0)  # still hovering there: no second photo of the same point
        proc.send_signal(signal.SIGINT)
        proc.wait(60)
    rows = _queue_rows(out)
    assert [(r["seq"], r["trigger_source"]) for r in rows] == [(0, "plan capture point 0")]
    assert rows[0]["state"] == "tagged"
