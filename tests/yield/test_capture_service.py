"""The capture service over real HTTP on loopback, in a subprocess that the tests kill (SIGKILL)."""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from PIL import Image

from survey.counting.blob import BlobDetector
from survey.synthetic import CanopySpec, generate_canopy

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")
pytestmark = pytest.mark.vision  # FastAPI and uvicorn come with the vision extra

HERE = Path(__file__).parent
TOKEN = "s3cret-token"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, tmp: Path, delay_s: float = 0.0) -> None:
        self.db, self.log, self.delay_s = tmp / "captures.sqlite", tmp / "counts.log", delay_s
        self.proc: subprocess.Popen | None = None
        self.url = ""

    def start(self) -> Server:
        port = _free_port()
        self.url = f"http://127.0.0.1:{port}"
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
        self.proc = subprocess.Popen(
            [
                sys.executable,
                str(HERE / "service_runner.py"),
                str(self.db),
                str(port),
                TOKEN,
                str(self.delay_s),
                str(self.log),
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {self.proc.stderr.read().decode()}")
            try:
                if httpx.get(self.url + "/healthz", timeout=1).status_code == 200:
                    return self
            except httpx.TransportError:
                time.sleep(0.1)
        raise RuntimeError("server did not start in 30 s")

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.kill()


@pytest.fixture
def server(tmp_path):
    s = Server(tmp_path).start()
    yield s
    s.stop()


def _png(seed: int, size: int = 384, density: float = 200.0) -> tuple[bytes, int]:
    c = generate_canopy(CanopySpec(width_px=size, height_px=size, heads_per_m2=density), seed=seed)
    buf = io.BytesIO()
    Image.fromarray(c.image_rgb).save(buf, format="PNG")
    return buf.getvalue(), len(BlobDetector().detect(c.image_rgb))


def _meta(i: int, mission: str = "m1") -> str:
    return json.dumps(
        {
            "mission_id": mission,
            "time": f"2026-06-01T10:00:{i:02d}Z",
            "lat": 10.4233 + i * 1e-4,
            "lon": 37.8882,
            "altitude_m": 5.0,
            "capture_index": i,
            "gsd_mm_px": 0.5,
        }
    )


def _post(
    url: str, data: bytes, meta: str, token: str | None = TOKEN, name: str = "x.png", ctype: str = "image/png"
) -> httpx.Response:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    return httpx.post(
        url + "/captures",
        files={"image": (name, data, ctype)},
        data={"metadata": meta},
        headers=headers,
        timeout=30,
    )


def _auth() -> dict:
    return {"Authorization": f"Bearer {TOKEN}"}


def _wait_done(url: str, ids: list[str], timeout_s: float = 60) -> list[dict]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        recs = [httpx.get(f"{url}/captures/{i}", headers=_auth(), timeout=10).json() for i in ids]
        if all(r["status"] in ("done", "failed") for r in recs):
            return recs
        time.sleep(0.2)
    raise AssertionError(f"not all counted in {timeout_s} s: {[r['status'] for r in recs]}")


def test_upload_count_duplicate_and_mission_results(server):
    img, expected = _png(1)
    r = _post(server.url, img, _meta(0))
    assert r.status_code == 201, r.text
    rec = r.json()
    assert rec["duplicate"] is False and rec["status"] in ("queued", "counting", "done")
    assert rec["width_px"] == 384 and rec["area_m2"] == pytest.approx(384 * 384 * 0.5e-3**2)
    again = _post(server.url, img, _meta(5))  # same bytes, other metadata: still the same capture
    assert again.status_code == 200 and again.json()["duplicate"] is True
    assert again.json()["id"] == rec["id"]
    img2, expected2 = _png(2)
    rec2 = _post(server.url, img2, _meta(1)).json()
    done = _wait_done(server.url, [rec["id"], rec2["id"]])
    assert [d["heads"] for d in done] == [expected, expected2]
    assert all(d["attempts"] == 1 for d in done)

    y = httpx.get(f"{server.url}/missions/m1/yield", headers=_auth(), timeout=10).json()
    assert y["n_captures"] == 2 and y["n_counted"] == 2 and y["heads_total"] == expected + expected2
    dens = [e / rec["area_m2"] for e in (expected, expected2)]
    assert y["heads_per_m2"] == pytest.approx(np.mean(dens))
    assert y["yield_kg_m2"] == pytest.approx(np.mean(dens) * 28 * 0.034 / 1000)
    lo, hi = y["yield_t_ha_ci95"]
    assert lo <= y["yield_t_ha"] <= hi
    gj = httpx.get(f"{server.url}/missions/m1/map.geojson", headers=_auth(), timeout=10).json()
    assert gj["type"] == "FeatureCollection" and len(gj["features"]) == 2
    assert gj["features"][0]["geometry"]["coordinates"] == [37.8882, 10.4233]
    assert gj["features"][0]["properties"]["heads_per_m2"] == pytest.approx(dens[0])
    fp = httpx.get(
        f"{server.url}/missions/m1/map.geojson?footprints=true", headers=_auth(), timeout=10
    ).json()
    ring = fp["features"][0]["geometry"]["coordinates"][0]
    assert len(ring) == 5 and ring[0] == ring[-1]
    assert (max(p[1] for p in ring) - min(p[1] for p in ring)) * 111_320 == pytest.approx(0.192, rel=1e-3)


def test_bad_token_oversized_corrupt_and_non_image_are_refused(server):
    img, _ = _png(3)
    assert _post(server.url, img, _meta(0), token=None).status_code == 401
    assert _post(server.url, img, _meta(0), token="wrong").status_code == 401
    assert httpx.get(f"{server.url}/captures/abc", timeout=5).status_code == 401
    big = img + b"\0" * 3_100_000  # over the runner's 3 MB limit
    assert _post(server.url, big, _meta(0)).status_code == 413
    corrupt = img[: len(img) // 2]
    r = _post(server.url, corrupt, _meta(0))
    assert r.status_code == 422 and "corrupt" in r.json()["detail"]
    r = _post(server.url, b"%PDF-1.4 not an image", _meta(0), name="x.pdf", ctype="application/pdf")
    assert r.status_code == 415
    assert _post(server.url, b"", _meta(0)).status_code == 415
    assert _post(server.url, img, "{not json").status_code == 422
    assert _post(server.url, img, json.dumps({"mission_id": "m1", "lat": 123})).status_code == 422
    health = httpx.get(f"{server.url}/healthz", timeout=5).json()
    assert sum(health["queue"].values()) == 0  # nothing refused was stored
    assert httpx.get(f"{server.url}/missions/none/yield", headers=_auth(), timeout=5).status_code == 404


@pytest.mark.slow
def test_kill_mid_batch_and_restart_counts_every_capture_exactly_once(tmp_path):
    n = 10
    images = [_png(100 + i, size=256) for i in range(n)]
    s = Server(tmp_path, delay_s=1.0).start()  # 10 s of work: the kill lands mid-batch
    try:
        ids = [_post(s.url, img, _meta(i, "kill")).json()["id"] for i, (img, _) in enumerate(images)]
        assert len(set(ids)) == n
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # kill once some, not all, are counted
            q = httpx.get(s.url + "/healthz", timeout=5).json()["queue"]
            if q["done"] >= 2:
                break
            time.sleep(0.05)
        s.kill()
    finally:
        s.stop()
    assert 2 <= q["done"] < n
    s2 = Server(tmp_path, delay_s=0.0).start()
    try:
        # Re-posting after the restart must not create or recount anything.
        assert _post(s2.url, images[0][0], _meta(0, "kill")).json()["duplicate"] is True
        recs = _wait_done(s2.url, ids)
        assert [r["status"] for r in recs] == ["done"] * n
        assert [r["heads"] for r in recs] == [e for _, e in images]
        y = httpx.get(f"{s2.url}/missions/kill/yield", headers=_auth(), timeout=10).json()
        assert y["n_captures"] == n and y["n_counted"] == n and y["heads_total"] == sum(e for _, e in images)
        # At most one capture was mid-count when killed; it is recounted (attempts 2), none twice done.
        assert sum(r["attempts"] for r in recs) <= n + 1
    finally:
        s2.stop()
    log = s.log.read_text().split("\n")
    pids = {ln.split()[0] for ln in log if ln}
    assert len(pids) == 2  # work was done by both the killed server and its successor
