"""Issue 16 findings 10-13: valid HTTP with hostile content, against the capture service in
process (Starlette's TestClient / a raw ASGI call; no sockets).

Sources: RFC 9110 §15.5.14 (413 Content Too Large: "the server MAY terminate the request ... the
server is refusing to process a request because the request content is larger than the server
is willing or able to process"); RFC 9110 §15.5.21 (422 Unprocessable Content, well-formed content
the server cannot process); RFC 8259 §6 (only integers in [-(2**53)+1, 2**53-1] are interoperable)
and §6 (Infinity/NaN are not permitted in JSON); OWASP File Upload Cheat Sheet ("set a file size
limit", decompression bombs) and OWASP API4:2023 Unrestricted Resource Consumption.
"""

from __future__ import annotations

import asyncio
import io
import json
import struct
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from survey.counting.blob import BlobDetector
from survey.synthetic import CanopySpec, generate_canopy

# after importorskip, so that a missing vision extra skips these tests instead of failing them
pytest.importorskip("fastapi")
from fastapi.testclient import TestClient

from survey.service import app as service_app
from survey.service.app import ServiceConfig, create_app

pytestmark = pytest.mark.vision


def _png(w=64, h=48, value=90) -> bytes:
    """A small flat image (distinct per `value`): valid, counts 0 heads."""
    buf = io.BytesIO()
    Image.fromarray(np.full((h, w, 3), value, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _canopy_png(seed: int) -> bytes:
    """A synthetic wheat canopy photo (heads to count, so a yield can be computed)."""
    c = generate_canopy(CanopySpec(width_px=256, height_px=256, heads_per_m2=300.0), seed=seed)
    buf = io.BytesIO()
    Image.fromarray(c.image_rgb).save(buf, format="PNG")
    return buf.getvalue()


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def black_png_bytes(width: int, height: int) -> bytes:
    """A valid all-black greyscale PNG of width x height, compressed row by row (never holds the
    pixels: a 120 MP image is ~120 kB of bytes and ~0.1 GB fed through zlib)."""
    z = zlib.compressobj(9)
    rows = (b"\x00" * (width + 1)) * 64
    parts = []
    for done in range(0, height, 64):
        n = min(64, height - done)
        parts.append(z.compress(rows if n == 64 else rows[: n * (width + 1)]))
    parts.append(z.flush())
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", b"".join(parts)) + _chunk(b"IEND", b"")
    )


def _meta(**kw) -> str:
    base = {"mission_id": "m1", "lat": 10.4233, "lon": 37.8882, "capture_index": 0, "gsd_mm_px": 0.5}
    base.update(kw)
    return json.dumps(base)


@pytest.fixture
def service(tmp_path):
    cfg = ServiceConfig(
        db_path=tmp_path / "c.sqlite", max_upload_bytes=3_000_000, kernels_per_head=28, kernel_weight_g=0.034
    )
    app = create_app(cfg, BlobDetector(), start_worker=False)
    with TestClient(app) as client:
        yield client, app


def _post(client, data: bytes, meta: str):
    return client.post("/captures", files={"image": ("x.png", data, "image/png")}, data={"metadata": meta})


def _stored(app) -> tuple[int, int]:
    store = app.state.store
    files = [p for p in Path(store.images_dir).rglob("*") if p.is_file()]
    return len(store.raw("SELECT id FROM captures")), len(files)


def _count_all(app) -> None:
    while app.state.worker.process_one():
        pass


def test_f10_non_finite_area_is_refused_and_never_aggregated(service):
    """Finding 10: footprint_m [1e200, 1e200] overflows to an infinite area. Validate to 422
    before anything is stored; the mission's yield and map stay answerable (200)."""
    client, app = service
    assert _post(client, _canopy_png(1), _meta(capture_index=1)).status_code == 201
    r = _post(client, _canopy_png(2), _meta(capture_index=2, gsd_mm_px=None, footprint_m=[1e200, 1e200]))
    assert r.status_code == 422 and "footprint" in r.text
    assert _stored(app) == (1, 1)
    _count_all(app)
    assert client.get("/missions/m1/yield").status_code == 200
    assert client.get("/missions/m1/map.geojson?footprints=true").status_code == 200


def test_f10_a_non_finite_row_already_in_the_store_is_left_out_of_the_aggregate(service):
    """The aggregate never takes a non-finite row (e.g. one written before the fix)."""
    client, app = service
    for i in range(2):
        assert _post(client, _canopy_png(10 + i), _meta(capture_index=i)).status_code == 201
    _count_all(app)
    before = client.get("/missions/m1/yield").json()
    rid = app.state.store.raw("SELECT id FROM captures LIMIT 1")[0]["id"]
    app.state.store._db.execute("UPDATE captures SET area_m2 = ? WHERE id = ?", (float("inf"), rid))
    r = client.get("/missions/m1/yield")
    assert r.status_code == 200
    assert r.json()["n_counted"] == before["n_counted"]
    assert any("area" in w for w in r.json()["warnings"])
    assert client.get("/missions/m1/map.geojson?footprints=true").status_code == 200


def test_f11_capture_index_beyond_2_63_is_refused_and_leaves_nothing(service):
    """Finding 11: capture_index >= 2**63 answered 500 and left an orphan image file. A refused
    request leaves nothing behind: 422 (RFC 8259 §6: integers beyond 2**53-1 are not portable)."""
    client, app = service
    r = _post(client, _png(), _meta(capture_index=2**63))
    assert r.status_code == 422 and "capture_index" in r.text
    assert _stored(app) == (0, 0)


def test_f11_a_store_failure_after_the_file_is_written_removes_the_file(service, monkeypatch):
    """Whatever fails after the image is written (here the row insert), the file goes too."""
    client, app = service
    store = app.state.store

    class Boom:
        def __init__(self, db):
            self.db = db

        def execute(self, sql, *a):
            if sql.startswith("INSERT"):
                raise OverflowError("Python int too large to convert to SQLite INTEGER")
            return self.db.execute(sql, *a)

    monkeypatch.setattr(store, "_db", Boom(store._db))
    with pytest.raises(OverflowError):
        _post(client, _png(), _meta())
    monkeypatch.undo()
    assert _stored(app) == (0, 0)


def test_f12_120_megapixel_png_is_refused_before_it_is_decoded(service, monkeypatch):
    """Finding 12: a ~120 kB black 120 MP PNG cost ~1.7 GB per request. The service decodes under
    a pixel budget (ServiceConfig.max_pixels, documented) and refuses above it from the header,
    before any pixel is decoded (413: content larger than the server is willing to process)."""
    client, app = service
    data = black_png_bytes(10_954, 10_954)  # 119.99 MP
    assert len(data) < 400_000
    decoded = []
    monkeypatch.setattr(Image.Image, "load", lambda self, *a: decoded.append(1))
    r = _post(client, data, _meta())
    assert r.status_code == 413 and "px" in r.text
    assert decoded == []
    assert _stored(app) == (0, 0)


def test_f12_decodes_are_bounded_in_number(tmp_path, monkeypatch):
    """Four large uploads at once: at most `max_concurrent_decodes` are decoded at a time, so the
    peak memory is bounded by (that number) x (the per-image pixel budget)."""
    cfg = ServiceConfig(db_path=tmp_path / "c.sqlite", max_concurrent_decodes=2)
    app = create_app(cfg, BlobDetector(), start_worker=False)
    active, peak, lock = [0], [0], threading.Lock()
    real = service_app.decode_image_format

    def slow_decode(*a, **kw):
        with lock:
            active[0] += 1
            peak[0] = max(peak[0], active[0])
        time.sleep(0.2)
        try:
            return real(*a, **kw)
        finally:
            with lock:
                active[0] -= 1

    monkeypatch.setattr(service_app, "decode_image_format", slow_decode)
    with TestClient(app) as client:
        threads = [
            threading.Thread(target=_post, args=(client, _png(value=10 + i), _meta(capture_index=i)))
            for i in range(4)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(app.state.store.raw("SELECT id FROM captures")) == 4
    assert peak[0] <= 2


def _asgi_post_chunked(app, total_bytes: int, chunk: int = 64 * 1024) -> tuple[int, int]:
    """POST /captures with a multipart body of `total_bytes`, streamed in chunks without
    Content-Length (as chunked transfer coding arrives at an ASGI app). Returns (status, bytes
    the app pulled from the client)."""
    boundary = b"XbOuNdArY"
    head = (
        b"--"
        + boundary
        + b'\r\nContent-Disposition: form-data; name="metadata"\r\n\r\n'
        + _meta().encode()
        + b"\r\n--"
        + boundary
        + b'\r\nContent-Disposition: form-data; name="image"; filename="x.png"\r\n'
        b"Content-Type: image/png\r\n\r\n"
    )
    pulled = [0]
    zero = b"\x00" * chunk

    async def receive():
        sent = pulled[0]
        if sent == 0:
            body = head
        else:
            body = zero[: max(0, min(chunk, total_bytes - sent))]
        pulled[0] += len(body)
        return {"type": "http.request", "body": body, "more_body": pulled[0] < total_bytes}

    status = []

    async def send(message):
        if message["type"] == "http.response.start":
            status.append(message["status"])

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/captures",
        "raw_path": b"/captures",
        "query_string": b"",
        "root_path": "",
        "server": ("127.0.0.1", 80),
        "client": ("127.0.0.1", 5),
        "headers": [
            (b"host", b"127.0.0.1"),
            (b"transfer-encoding", b"chunked"),
            (b"content-type", b"multipart/form-data; boundary=" + boundary),
        ],
    }
    asyncio.run(app(scope, receive, send))
    return status[0], pulled[0]


def test_f13_chunked_upload_without_content_length_stops_at_the_limit(tmp_path):
    """Finding 13: a chunked body with no Content-Length was spooled in full (400 MiB) before the
    413. The service stops reading at the limit (here 1 MiB, configurable) and answers 413; the
    400 MiB stream is generated lazily, one 64 kB chunk at a time."""
    limit = 1 << 20
    app = create_app(
        ServiceConfig(db_path=tmp_path / "c.sqlite", max_upload_bytes=limit),
        BlobDetector(),
        start_worker=False,
    )
    status, pulled = _asgi_post_chunked(app, 400 << 20)
    assert status == 413
    assert pulled <= limit + 65536 + 2 * 64 * 1024


# --- the rest of the class: a hostile set of valid HTTP with hostile content -------------------
def _jpeg_with_orientation(orientation: int) -> bytes:
    im = Image.fromarray(np.full((40, 80, 3), 120, np.uint8))
    exif = Image.Exif()
    exif[0x0112] = orientation
    buf = io.BytesIO()
    im.save(buf, format="JPEG", exif=exif)
    return buf.getvalue()


_GOOD = {"mission_id": "m1", "lat": 10.4233, "lon": 37.8882, "capture_index": 5, "gsd_mm_px": 0.5}
_RAW_META = {  # metadata texts (valid JSON, or JSON with the non-standard literals Python writes)
    "footprint_1e200": _meta(gsd_mm_px=None, footprint_m=[1e200, 1e200]),
    "footprint_1e-300": _meta(gsd_mm_px=None, footprint_m=[1e-300, 1e-300]),
    "footprint_inf": json.dumps(_GOOD | {"gsd_mm_px": None, "footprint_m": [float("inf"), 1.0]}),
    "footprint_nan": json.dumps(_GOOD | {"gsd_mm_px": None, "footprint_m": [float("nan"), 1.0]}),
    "footprint_three": _meta(gsd_mm_px=None, footprint_m=[1, 2, 3]),
    "gsd_nan": json.dumps(_GOOD | {"gsd_mm_px": float("nan")}),
    "gsd_inf": json.dumps(_GOOD | {"gsd_mm_px": float("inf")}),
    "lat_nan": json.dumps(_GOOD | {"lat": float("nan")}),
    "lat_1e309": json.dumps(_GOOD).replace('"lat": 10.4233', '"lat": 1e309'),
    "altitude_-inf": json.dumps(_GOOD | {"altitude_m": float("-inf")}),
    "yaw_nan": json.dumps(_GOOD | {"yaw_deg": float("nan")}),
    "index_2^63": _meta(capture_index=2**63),
    "index_2^64": _meta(capture_index=2**64),
    "index_2^53": _meta(capture_index=2**53),
    "index_-1": _meta(capture_index=-1),
    "index_float_1e20": _meta(capture_index=1e20),
    "mission_traversal": _meta(mission_id="../../etc"),
    "mission_long": _meta(mission_id="m" * 5000),
    "mission_nul": _meta(mission_id="m\u0000x"),
    "time_huge": _meta(time="2026-" + "9" * 100_000),
    "extra_field": _meta(owner="x"),
    "not_an_object": json.dumps([1, 2]),
    "deep_nesting": "[" * 10_000 + "]" * 10_000,
    "metadata_2MB": json.dumps(_GOOD | {"time": "x" * 2_000_000}),
}


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG whose header claims width x height with no pixel data (truncated bomb)."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IEND", b"")


_IMAGES = {
    "empty": b"",
    "truncated_png": _png()[:60],
    "header_100k_x_100k": _png_header_only(100_000, 100_000),
    "black_120MP": black_png_bytes(10_954, 10_954),
    "black_60MP": black_png_bytes(7_746, 7_746),
    "gif": b"GIF89a\x01\x00\x01\x00\x00\x00\x00;",
    "text": b"hello",
}


def _assert_refused_cleanly(client, app, r, baseline):
    assert 400 <= r.status_code < 500, (r.status_code, r.text[:200])
    assert _stored(app) == baseline
    assert client.get("/missions/m1/yield").status_code == 200
    assert client.get("/missions/m1/map.geojson?footprints=true").status_code == 200


@pytest.fixture
def seeded(service):
    client, app = service
    assert _post(client, _canopy_png(99), _meta(capture_index=0)).status_code == 201
    _count_all(app)
    return client, app, _stored(app)


@pytest.mark.parametrize("name", sorted(_RAW_META))
def test_hostile_metadata_is_refused_with_4xx_and_nothing_stored(seeded, name):
    client, app, baseline = seeded
    try:
        r = _post(client, _png(value=33), _RAW_META[name])
    except Exception as exc:  # a server exception re-raised by the TestClient is a 500
        pytest.fail(f"server error: {type(exc).__name__}: {exc}")
    if name == "index_2^53" and r.status_code == 201:
        pytest.fail("2**53 is beyond the interoperable JSON integers (RFC 8259 §6)")
    _assert_refused_cleanly(client, app, r, baseline)


@pytest.mark.parametrize("name", sorted(_IMAGES))
def test_hostile_images_are_refused_with_4xx_and_nothing_stored(seeded, name):
    client, app, baseline = seeded
    try:
        r = _post(client, _IMAGES[name], _meta(capture_index=7))
    except Exception as exc:
        pytest.fail(f"server error: {type(exc).__name__}: {exc}")
    _assert_refused_cleanly(client, app, r, baseline)
    if name in ("header_100k_x_100k", "black_120MP", "black_60MP"):
        assert r.status_code == 413


@pytest.mark.parametrize("orientation,expected", [(1, (80, 40)), (6, (40, 80)), (8, (40, 80))])
def test_exif_rotated_jpeg_reports_its_displayed_size(service, orientation, expected):
    """Validation without the RGB conversion still reports the size as displayed (EXIF 5-8 swap)."""
    client, app = service
    r = _post(client, _jpeg_with_orientation(orientation), _meta(capture_index=orientation))
    assert r.status_code == 201 and (r.json()["width_px"], r.json()["height_px"]) == expected


@pytest.mark.parametrize("declared", ["huge", "none"])
@pytest.mark.parametrize("total_mib", [2, 64])
def test_hostile_oversized_bodies_stop_at_the_limit(tmp_path, declared, total_mib):
    limit = 1 << 20
    app = create_app(
        ServiceConfig(db_path=tmp_path / "c.sqlite", max_upload_bytes=limit),
        BlobDetector(),
        start_worker=False,
    )
    if declared == "none":
        status, pulled = _asgi_post_chunked(app, total_mib << 20)
        assert status == 413 and pulled <= limit + 65536 + 2 * 64 * 1024
    else:
        with TestClient(app) as client:
            r = client.post(
                "/captures",
                content=b"x" * 10,
                headers={
                    "content-length": str(total_mib << 20),
                    "content-type": "multipart/form-data; boundary=b",
                },
            )
            assert r.status_code == 413
