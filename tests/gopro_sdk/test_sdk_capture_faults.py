"""Issue 11's failure scenarios end to end through the SDK backend: `CaptureProcess` (the queue, the
geotags, the uploader) on a scripted PX4-like autopilot (CAMERA_TRIGGER), `--camera gopro` on the
fake HERO9 through the SDK's seams, and a capture service that de-duplicates by content (201 new,
200 known). Each scenario injects its fault on one of four triggers and counts, per trigger: posted
(in the service), failed (recorded in the queue with its reason, never posted), lost (neither) and
duplicated (in the service more than once). The counts are printed (`-s`) as `FAULT name: {...}`."""

from __future__ import annotations

import hashlib
import json
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest

from survey.capture.gopro.fake import FakeHero9
from survey.capture.port import CameraError
from survey.capture.process import CaptureOptions, CaptureProcess
from survey.capture.queue import CaptureQueue
from survey.capture.uploader import Uploader
from tests.capture.capture_helpers import FakeAutopilot, free_port
from tests.gopro_sdk.conftest import sdk_camera

SHOTS = 4
FAULT_AT = 1


class Service:
    """`POST /captures` with the service's content de-duplication (201 new, 200 already known)."""

    def __init__(self) -> None:
        self.stored: dict[str, list[int]] = {}  # sha256 of the photo -> trigger seqs posted with it
        self.requests = 0

    def __call__(self, request: httpx.Request) -> httpx.Response:
        self.requests += 1
        body = request.read()
        jpeg = body[body.index(b"\xff\xd8") : body.rindex(b"\xff\xd9") + 2]
        meta = json.loads(body.split(b'name="metadata"\r\n\r\n')[1].split(b"\r\n--")[0])
        key = hashlib.sha256(jpeg).hexdigest()
        created = key not in self.stored
        self.stored.setdefault(key, []).append(meta["trigger_seq"])
        return httpx.Response(201 if created else 200, json={"id": key[:16]})


def fly(
    tmp_path: Path,
    fake: FakeHero9,
    fault: Callable[[FakeHero9], None] | None = None,
    gap_s: float = 0.6,
    **camera: Any,
) -> dict[str, Any]:
    """Four CAMERA_TRIGGERs, `fault` applied to the fake just before trigger FAULT_AT; waits until
    every trigger is posted or failed (or 60 s), stops the process and counts."""
    port = free_port()
    service = Service()
    log: list[str] = []
    cam = sdk_camera(fake, **camera)
    opts = CaptureOptions(
        connect=f"udpin:127.0.0.1:{port}",
        mission_id="faults",
        out=tmp_path / "cap",
        service_url="http://service.invalid",
        drain_timeout_s=60.0,
    )
    with FakeAutopilot(port, 52.0, 5.0) as ap:
        proc = CaptureProcess(opts, cam, log=log.append)
        proc.uploader = Uploader(
            proc.queue,
            "http://service.invalid",
            client=httpx.Client(base_url="http://service.invalid", transport=httpx.MockTransport(service)),
            log=log.append,
        )
        outcome: dict[str, Any] = {}

        def run() -> None:
            try:
                outcome["summary"] = proc.run()
            except CameraError as exc:
                outcome["error"] = str(exc)

        th = threading.Thread(target=run, daemon=True)
        th.start()
        deadline = time.monotonic() + 30
        while not proc.camera_ready.is_set() and th.is_alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        if proc.camera_ready.is_set():
            time.sleep(1.0)  # positions and the clock map flowing
            for i in range(SHOTS):
                if i == FAULT_AT and fault is not None:
                    fault(fake)
                ap.trigger()
                time.sleep(gap_s)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                c = proc.queue.counts()
                if c.get("posted", 0) + c.get("failed", 0) >= SHOTS:
                    break
                time.sleep(0.2)
        proc.stop()
        th.join(120)
        triggers = ap.seq if proc.camera_ready.is_set() else 0
    q = CaptureQueue(opts.out / "queue.sqlite")
    rows = q.all()
    q.close()
    posted_seqs = [s for seqs in service.stored.values() for s in seqs[:1]]
    failed = {r["seq"]: r["last_error"] for r in rows if r["state"] == "failed"}
    report = {
        "triggers": triggers,
        "posted": len(set(posted_seqs)),
        "failed": len(failed),
        "lost": triggers - len(set(posted_seqs) | set(failed)),
        "duplicated": len(posted_seqs) - len(set(posted_seqs)),
        "service_requests": service.requests,
        "camera_opens": cam.opens,
        "ble_connects": fake.connects,
        "failed_why": sorted(failed.values()),
        "fetch_retries": sum(1 for line in log if line.startswith("capture: fetch of #")),
        "error": outcome.get("error"),
    }
    return report


def _report(name: str, report: dict[str, Any]) -> None:
    print(f"FAULT {name}: {json.dumps(report)}")


def test_no_fault_all_posted_once(tmp_path):
    with FakeHero9(encoding_s=0.2) as fake:
        r = fly(tmp_path, fake)
    _report("none", r)
    assert r["fetch_retries"] == 0 and r["ble_connects"] == 1
    assert (r["triggers"], r["posted"], r["failed"], r["lost"], r["duplicated"]) == (SHOTS, SHOTS, 0, 0, 0)


def test_ble_drop_mid_shot(tmp_path):
    def fault(fake: FakeHero9) -> None:
        fake.drop_ble_on_shutter = True

    with FakeHero9(encoding_s=0.2) as fake:
        r = fly(tmp_path, fake, fault, gap_s=1.5)
    _report("ble_drop_mid_shot", r)
    assert (r["posted"], r["failed"], r["lost"], r["duplicated"]) == (SHOTS, 0, 0, 0)
    assert r["ble_connects"] == 2  # reconnected once, found the photo on the card


def test_http_down_while_encoding(tmp_path):
    def fault(fake: FakeHero9) -> None:
        fake.http_down_after_encoding_s = 1.0

    with FakeHero9(encoding_s=0.2) as fake:
        r = fly(tmp_path, fake, fault, gap_s=2.5)
        refused = fake.http_refused_while_encoding
    _report("http_down_while_encoding", {**r, "http_refused": refused})
    assert refused >= 1
    assert (r["posted"], r["failed"], r["lost"], r["duplicated"]) == (SHOTS, 0, 0, 0)


def test_no_new_file_after_the_shot(tmp_path):
    def fault(fake: FakeHero9) -> None:
        fake.no_file_after_shot = True

        def back() -> None:  # the next shot makes a file again
            time.sleep(0.9)
            fake.no_file_after_shot = False

        threading.Thread(target=back, daemon=True).start()

    with FakeHero9(encoding_s=0.2) as fake:
        r = fly(tmp_path, fake, fault, gap_s=1.5, media_wait_s=0.5)
    _report("no_new_file", r)
    assert (r["posted"], r["failed"], r["lost"], r["duplicated"]) == (SHOTS - 1, 1, 0, 0)
    assert "no new file on the card" in r["failed_why"][0]


def test_truncated_download(tmp_path):
    def fault(fake: FakeHero9) -> None:
        fake.truncate_downloads = 1

    with FakeHero9(encoding_s=0.2) as fake:
        r = fly(tmp_path, fake, fault)
        left = fake.truncate_downloads
    _report("truncated_download", r)
    assert left == 0 and r["fetch_retries"] == 1  # one download was cut short, refused, fetched again
    assert (r["posted"], r["failed"], r["lost"], r["duplicated"]) == (SHOTS, 0, 0, 0)


@pytest.mark.parametrize(
    "name,kw,why",
    [("sd_full", {"sd_full": True}, "SD card full"), ("battery_low", {"battery_pct": 5}, "battery low")],
)
def test_refused_before_take_off(tmp_path, name, kw, why):
    with FakeHero9(**kw) as fake:
        r = fly(tmp_path, fake)
    _report(name, r)
    assert why in (r["error"] or "") and r["triggers"] == 0 and r["posted"] == 0 and r["lost"] == 0


def test_camera_asleep(tmp_path):
    with FakeHero9(encoding_s=0.2, sleep_after_s=1.0) as fake:
        # keep-alives off: the camera sleeps between shots 1.5 s apart; each shot wakes it
        r = fly(tmp_path, fake, gap_s=1.5, keep_alive_s=3600.0)
        slept = fake.slept
    _report("camera_asleep", {**r, "slept": slept})
    # every shot after a sleep woke it (a connect); it may sleep once more after the last shot
    assert slept >= 1 and 2 <= r["ble_connects"] <= 1 + slept
    assert (r["posted"], r["failed"], r["lost"], r["duplicated"]) == (SHOTS, 0, 0, 0)


def test_clock_far_off(tmp_path):
    with FakeHero9(encoding_s=0.2, clock_offset_s=3 * 86_400.0) as fake:
        r = fly(tmp_path, fake)
        offset = fake.clock_offset_s
    _report("clock_far_off", {**r, "camera_clock_offset_after_s": round(offset, 2)})
    assert abs(offset) < 1.5
    assert (r["posted"], r["failed"], r["lost"], r["duplicated"]) == (SHOTS, 0, 0, 0)
