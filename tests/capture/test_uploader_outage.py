"""The uploader against a capture service that is down for 60 s (simulated clock), and a post whose
answer is lost: everything posted afterwards, exactly once."""

from __future__ import annotations

import json

import httpx

from survey.capture.queue import CaptureQueue
from survey.capture.uploader import BACKOFF_CAP_S, Uploader, backoff_s


class FakeService:
    """httpx transport: connection refused until `up_at_s` (simulated), then the service's dedup by
    content (201 new, 200 known). `lose_answer_once`: the first successful post's answer is lost."""

    def __init__(self, clock, up_at_s: float, lose_answer_once: bool = False) -> None:
        self.clock, self.up_at_s, self.lose = clock, up_at_s, lose_answer_once
        self.stored: dict[bytes, dict] = {}
        self.requests = 0

    def __call__(self, request: httpx.Request) -> httpx.Response:
        self.requests += 1
        if self.clock() < self.up_at_s:
            raise httpx.ConnectError("connection refused", request=request)
        body = request.read()
        key = body[body.index(b"\xff\xd8") : body.index(b"\xff\xd9") + 2]
        meta = json.loads(body.split(b'name="metadata"\r\n\r\n')[1].split(b"\r\n--")[0])
        created = key not in self.stored
        self.stored.setdefault(key, meta)
        if created and self.lose:
            self.lose = False
            raise httpx.ReadTimeout("answer lost", request=request)
        return httpx.Response(201 if created else 200, json={"id": f"id{len(self.stored)}"})


def _queue_with_captures(tmp_path, n: int) -> CaptureQueue:
    q = CaptureQueue(tmp_path / "q.sqlite")
    for seq in range(n):
        assert q.record_trigger("m", seq, "CAMERA_TRIGGER", float(seq), 1.7e9 + seq, float(seq))
        q.record_shot(
            "m",
            seq,
            f"100GOPRO/GOPR{seq:04d}.JPG",
            {"camera_model": "HERO9 Black"},
            {
                "lat": 10.4,
                "lon": 37.9,
                "relative_alt_m": 5.0,
                "alt_amsl_m": 505.0,
                "gsd_mm_px": 1.73,
                "source": "test",
                "accuracy_h_m": 0.5,
                "accuracy_v_m": 1.0,
                "utc": "2026-12-18T12:00:00Z",
            },
        )
        f = tmp_path / f"p{seq}.jpg"
        f.write_bytes(b"\xff\xd8" + bytes([seq]) * 100 + b"\xff\xd9")
        q.record_fetched("m", seq, str(f), "x", 104)
        q.record_tagged("m", seq, str(f))
    return q


def test_service_down_60_s_then_everything_posted_once(tmp_path):
    now = [0.0]
    svc = FakeService(lambda: now[0], up_at_s=60.0)
    q = _queue_with_captures(tmp_path, 9)
    up = Uploader(
        q,
        "http://svc",
        client=httpx.Client(base_url="http://svc", transport=httpx.MockTransport(svc)),
        clock=lambda: now[0],
    )
    while now[0] < 200.0 and q.counts()["posted"] < 9:
        up.run_once()
        now[0] += 0.5  # the uploader thread wakes every 0.5 s
    counts = q.counts()
    print(
        f"outage 60 s: posted {counts['posted']}, lost {9 - counts['posted']}, duplicated "
        f"{len(svc.stored) and 9 - len(svc.stored)}, requests {svc.requests}, all posted at t = {now[0]:.1f} s"
    )
    assert counts["posted"] == 9 and len(svc.stored) == 9
    assert 60.0 <= now[0] <= 60.0 + BACKOFF_CAP_S * 1.2 + 1.0  # backoff capped: back within ~36 s
    # Backoff, not hammering: under 2 tries per capture per doubling while down
    assert svc.requests < 9 * 8


def test_post_whose_answer_is_lost_is_counted_once(tmp_path):
    now = [0.0]
    svc = FakeService(lambda: now[0], up_at_s=0.0, lose_answer_once=True)
    q = _queue_with_captures(tmp_path, 3)
    up = Uploader(
        q,
        "http://svc",
        client=httpx.Client(base_url="http://svc", transport=httpx.MockTransport(svc)),
        clock=lambda: now[0],
    )
    for _ in range(20):
        up.run_once()
        now[0] += 1.0
    assert q.counts()["posted"] == 3 and len(svc.stored) == 3
    assert up.duplicates == 1  # the re-post of the lost answer came back 200 "already known"


def test_backoff_doubles_and_caps():
    import random

    rng = random.Random(1)
    ds = [backoff_s(a, rng) for a in range(8)]
    assert 0.8 <= ds[0] <= 1.2 and 1.6 <= ds[1] <= 2.4 and all(d <= BACKOFF_CAP_S * 1.2 for d in ds)


def test_a_trigger_seen_twice_is_one_capture(tmp_path):
    q = CaptureQueue(tmp_path / "q.sqlite")
    assert q.record_trigger("m", 4, "CAMERA_TRIGGER", 1.0, None, 1.0)
    assert not q.record_trigger("m", 4, "CAMERA_TRIGGER", 1.0, None, 1.1)
    assert q.counts()["triggered"] == 1


def test_uploader_thread_and_a_draining_caller_post_each_capture_once(tmp_path):
    """`survey capture` drains the queue from its main thread while the uploader thread still runs (at
    exit): with a slow service both used to read the same due rows and post each twice."""
    import threading
    import time

    class SlowService(FakeService):
        def __call__(self, request: httpx.Request) -> httpx.Response:
            time.sleep(0.05)  # the service is counting: answers are slow
            return super().__call__(request)

    svc = SlowService(time.time, up_at_s=0.0)
    q = _queue_with_captures(tmp_path, 6)
    up = Uploader(
        q, "http://svc", client=httpx.Client(base_url="http://svc", transport=httpx.MockTransport(svc))
    )
    threads = [threading.Thread(target=up.run_once) for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(30.0)
    assert q.counts()["posted"] == 6
    assert svc.requests == 6 and up.duplicates == 0  # one request per capture, none "already known"
