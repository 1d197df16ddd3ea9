"""FastAPI routes of the capture service.

``POST /captures``            multipart: ``image`` (file) + ``metadata`` (JSON text, `CaptureMeta`);
                              201 new, 200 already known (same bytes), 401/413/415/422 refused.
``GET /captures/{id}``        the record: status (queued, counting, done, failed), heads, density.
``GET /missions/{id}/yield``  mean density, its SE and 95 % interval, yield (needs kernels per head
                              and kernel weight: query parameters or the server's defaults).
``PUT /missions/{id}/calibration``  JSON ``{"hand_counts": {capture: heads, ...}}`` (capture index or
                              id): fits the ratio calibration (`survey.calibration`) on those captures'
                              detector counts and stores it with the mission; 422 on bad counts.
``GET /missions/{id}/yield``  with a stored calibration: calibrated density and yield beside the raw
                              ones, and a 95 % interval with sampling, calibration and agronomic
                              (``kernels_per_head_sd``, ``kernel_weight_g_sd``) uncertainty.
``GET /missions/{id}/map.geojson``  one Point per capture (density, heads); with
                              ``?footprints=true`` the ground footprint polygons instead.
``GET /healthz``              queue counts (no token needed).
"""

from __future__ import annotations

import math
import secrets
import threading
from contextlib import asynccontextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI, File, Form, HTTPException, Query, Request, UploadFile
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from survey.calibration import (
    CalibrationError,
    RatioCalibration,
    calibrate_against,
    capture_aliases,
    whole_count,
)
from survey.counting.detector import Detector, ImageReadError
from survey.counting.imageio import ImageTooLargeError, decode_image_format
from survey.service.limits import BodySizeLimit
from survey.service.store import CaptureStore, NewCapture
from survey.service.worker import CountingWorker
from survey.yield_model import Agronomy, YieldInputError, calibrated_field_yield, field_estimate

_EXTENSIONS = {"JPEG": ".jpg", "MPO": ".jpg", "PNG": ".png", "TIFF": ".tif", "BMP": ".bmp", "WEBP": ".webp"}
_M_PER_DEG_LAT = 111_320.0  # spherical approximation, good to ~0.5 % for footprint drawing
# A photo's ground footprint larger than this is not a photo of a field plot (a 20 MP frame at
# 120 m with a 1.2 cm GSD covers ~60 m): refused, so an area is always a finite product.
MAX_FOOTPRINT_M = 10_000.0
# RFC 8259 §6: integers beyond 2**53 - 1 are not interoperable in JSON (nor fit SQLite's INTEGER).
MAX_JSON_INT = 2**53 - 1
PROVENANCE_FIELDS = (
    "camera_model",
    "camera_serial",
    "lens",
    "file_name",
    "trigger_seq",
    "geotag_source",
    "geotag_accuracy_h_m",
    "geotag_accuracy_v_m",
    "roll_deg",
    "pitch_deg",
)


@dataclass(frozen=True)
class ServiceConfig:
    """Server settings. ``token`` None disables auth; sizes in bytes."""

    db_path: Path
    images_dir: Path | None = None
    token: str | None = None
    max_upload_bytes: int = 40 * 1024 * 1024
    # Decode budget (issue 16 #12): images above max_pixels are refused from their header (413);
    # at most max_concurrent_decodes uploads are decoded at once, so validation needs at most
    # about max_concurrent_decodes x max_pixels x 4 bytes (2 x 50 MP x 4 B = 0.4 GB) on top of the
    # request bodies. 50 MP covers the cameras we fly (GoPro HERO: 27 MP) and full-frame 45 MP.
    max_pixels: int = 50_000_000
    max_concurrent_decodes: int = 2
    kernels_per_head: float | None = None
    kernel_weight_g: float | None = None
    kernels_per_head_sd: float = 0.0
    kernel_weight_g_sd: float = 0.0


class CalibrationBody(BaseModel):
    """Hand counts of a mission's photos: capture (index or id) → heads counted by a person."""

    model_config = ConfigDict(extra="forbid")

    hand_counts: dict[str, Any]


class CaptureMeta(BaseModel):
    """Metadata posted with each photo. Either ``gsd_mm_px`` or ``footprint_m`` gives its area."""

    model_config = ConfigDict(extra="forbid")

    mission_id: str = Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:-]+$")
    time: str | None = Field(default=None, max_length=64, description="ISO 8601 capture time")
    lat: float | None = Field(default=None, ge=-90, le=90, description="degrees")
    lon: float | None = Field(default=None, ge=-180, le=180, description="degrees")
    altitude_m: float | None = Field(default=None, ge=-500, le=10_000)
    yaw_deg: float | None = Field(default=None, ge=-360, le=360, description="heading, from north")
    capture_index: int | None = Field(default=None, ge=0, le=MAX_JSON_INT)
    gsd_mm_px: float | None = Field(default=None, gt=0, le=1000)
    footprint_m: tuple[float, float] | None = Field(default=None, description="ground width, height (m)")
    # Provenance (`survey capture`): the camera, its file, the trigger, the geotag and its quality.
    camera_model: str | None = Field(default=None, max_length=64)
    camera_serial: str | None = Field(default=None, max_length=64)
    lens: str | None = Field(default=None, max_length=32, description="e.g. Wide, Linear")
    file_name: str | None = Field(default=None, max_length=255, description="the camera's file name")
    trigger_seq: int | None = Field(default=None, ge=0, le=MAX_JSON_INT)
    geotag_source: str | None = Field(default=None, max_length=300)
    geotag_accuracy_h_m: float | None = Field(default=None, ge=0, le=100_000)
    geotag_accuracy_v_m: float | None = Field(default=None, ge=0, le=100_000)
    roll_deg: float | None = Field(default=None, ge=-180, le=180)
    pitch_deg: float | None = Field(default=None, ge=-90, le=90)

    def provenance(self) -> dict | None:
        d = {k: getattr(self, k) for k in PROVENANCE_FIELDS if getattr(self, k) is not None}
        return d or None

    @model_validator(mode="after")
    def _positive_footprint(self) -> CaptureMeta:
        if self.footprint_m is not None and not all(0 < v <= MAX_FOOTPRINT_M for v in self.footprint_m):
            raise ValueError(f"footprint_m must be two positive numbers up to {MAX_FOOTPRINT_M:.0f} m")
        if self.footprint_m is not None and not self.footprint_m[0] * self.footprint_m[1] > 0:
            raise ValueError("footprint_m gives no area (its product underflows to 0 m²)")
        return self


def _usable_area(record: dict) -> float | None:
    """The row's ground area if it is a finite positive number, else None: an aggregate never
    takes a non-finite row (issue 16 #10; rows stored before the validation are left out)."""
    area = record.get("area_m2")
    return area if isinstance(area, (int, float)) and math.isfinite(area) and area > 0 else None


def _json_safe(value: Any) -> Any:
    """JSON has no Infinity/NaN (RFC 8259 §6): such a stored float is shown as null."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _public(record: dict) -> dict:
    out = {k: _json_safe(v) for k, v in record.items() if k not in ("image_path",)}
    area, heads = _usable_area(record), record.get("heads")
    out["heads_per_m2"] = heads / area if (heads is not None and area) else None
    return out


def create_app(config: ServiceConfig, detector: Detector, start_worker: bool = True) -> FastAPI:
    store = CaptureStore(config.db_path, config.images_dir)
    worker = CountingWorker(store, detector)
    decode_slots = threading.BoundedSemaphore(config.max_concurrent_decodes)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if start_worker:
            worker.start()
        yield
        worker.stop()
        store.close()

    app = FastAPI(title="wheatcopter capture service", lifespan=lifespan)
    app.state.store, app.state.worker, app.state.config = store, worker, config

    def require_token(request: Request) -> None:
        if config.token is None:
            return
        got = request.headers.get("authorization", "")
        scheme, _, value = got.partition(" ")
        if scheme.lower() != "bearer" or not secrets.compare_digest(value.encode(), config.token.encode()):
            raise HTTPException(
                401,
                "missing or wrong token (send 'Authorization: Bearer TOKEN')",
                headers={"WWW-Authenticate": "Bearer"},
            )

    # Refuse an oversized body from its Content-Length, or, without one (chunked), stop reading
    # it at the limit (issue 16 #13); 64 kB of slack for the multipart headers and metadata.
    app.add_middleware(
        BodySizeLimit,
        max_bytes=config.max_upload_bytes + 65536,
        detail=f"upload larger than {config.max_upload_bytes} bytes",
    )

    @app.get("/healthz")
    def healthz() -> dict:
        return {"ok": True, "queue": store.status_counts()}

    @app.post("/captures", dependencies=[Depends(require_token)])
    def post_capture(image: UploadFile = File(...), metadata: str = Form(...)) -> JSONResponse:
        try:
            meta = CaptureMeta.model_validate_json(metadata)
        except ValidationError as exc:
            raise HTTPException(422, f"bad metadata: {exc.errors(include_url=False)}") from None
        data = image.file.read(config.max_upload_bytes + 1)
        if len(data) > config.max_upload_bytes:
            raise HTTPException(413, f"upload larger than {config.max_upload_bytes} bytes")
        try:
            with decode_slots:
                fmt, width, height = decode_image_format(
                    data, image.filename or "upload", max_pixels=config.max_pixels
                )
        except ImageTooLargeError as exc:
            raise HTTPException(413, str(exc)) from None
        except ImageReadError as exc:
            raise HTTPException(415 if exc.unsupported else 422, str(exc)) from None
        fw, fh = meta.footprint_m if meta.footprint_m else (None, None)
        new = NewCapture(
            meta.mission_id,
            width,
            height,
            _EXTENSIONS[fmt],
            meta.capture_index,
            meta.time,
            meta.lat,
            meta.lon,
            meta.altitude_m,
            meta.yaw_deg,
            meta.gsd_mm_px,
            fw,
            fh,
        )
        new = replace(new, provenance=meta.provenance())
        record, created = store.add(data, new)
        if created:
            worker.notify()
        body = _public(record) | {"duplicate": not created}
        return JSONResponse(body, status_code=201 if created else 200)

    @app.get("/captures/{capture_id}", dependencies=[Depends(require_token)])
    def get_capture(capture_id: str) -> dict:
        record = store.get(capture_id)
        if record is None:
            raise HTTPException(404, f"no capture {capture_id}")
        return _public(record)

    @app.get("/missions/{mission_id}/yield", dependencies=[Depends(require_token)])
    def mission_yield(
        mission_id: str,
        kernels_per_head: float | None = Query(None),
        kernel_weight_g: float | None = Query(None),
        kernels_per_head_sd: float | None = Query(None, ge=0),
        kernel_weight_g_sd: float | None = Query(None, ge=0),
    ) -> dict:
        rows = store.mission(mission_id)
        if not rows:
            raise HTTPException(404, f"no captures for mission {mission_id}")
        kph = kernels_per_head if kernels_per_head is not None else config.kernels_per_head
        kw = kernel_weight_g if kernel_weight_g is not None else config.kernel_weight_g
        done = [r for r in rows if r["status"] == "done"]
        with_area = [r for r in done if _usable_area(r)]
        out: dict[str, Any] = {
            "mission_id": mission_id,
            "n_captures": len(rows),
            "n_counted": len(done),
            "n_pending": sum(r["status"] in ("queued", "counting") for r in rows),
            "n_failed": sum(r["status"] == "failed" for r in rows),
            "heads_total": sum(r["heads"] for r in done),
        }
        notes = []
        if len(with_area) < len(done):
            notes.append(
                f"{len(done) - len(with_area)} counted capture(s) have no usable area "
                "(no GSD/footprint, or not a finite number): not in the density"
            )
        if out["n_pending"]:
            notes.append(f"{out['n_pending']} capture(s) not counted yet")
        if not with_area:
            raise HTTPException(409, "no counted capture with a known area yet; " + "; ".join(notes))
        densities = [r["heads"] / _usable_area(r) for r in with_area]
        if kph is None or kw is None:
            raise HTTPException(
                422,
                "give kernels_per_head and kernel_weight_g (query parameters) "
                "or start the server with defaults",
            )
        try:
            est = field_estimate(densities, kph, kw).to_dict()
            stored = store.calibration(mission_id)
            if stored is not None and len(densities) >= 2:
                agro = Agronomy(
                    kph,
                    kw,
                    kernels_per_head_sd if kernels_per_head_sd is not None else config.kernels_per_head_sd,
                    kernel_weight_g_sd if kernel_weight_g_sd is not None else config.kernel_weight_g_sd,
                )
                cal = RatioCalibration.from_dict(stored)
                est["calibrated"] = calibrated_field_yield(densities, agro, cal).to_dict()
                est["calibration"] = cal.to_dict()
        except (YieldInputError, CalibrationError) as exc:
            raise HTTPException(422, str(exc)) from None
        est["warnings"] = notes + est["warnings"]
        return out | est

    @app.put("/missions/{mission_id}/calibration", dependencies=[Depends(require_token)])
    def put_calibration(mission_id: str, body: CalibrationBody) -> dict:
        rows = store.mission(mission_id)
        if not rows:
            raise HTTPException(404, f"no captures for mission {mission_id}")
        try:
            hand = {str(k): whole_count(v, f"capture {k!r}") for k, v in body.hand_counts.items()}
            cal = calibrate_against(hand, capture_aliases(rows), f"mission {mission_id}")
        except CalibrationError as exc:
            raise HTTPException(422, str(exc)) from None
        store.set_calibration(mission_id, cal.to_dict())
        return {"mission_id": mission_id, "calibration": cal.to_dict()}

    @app.get("/missions/{mission_id}/map.geojson", dependencies=[Depends(require_token)])
    def mission_map(mission_id: str, footprints: bool = False) -> JSONResponse:
        rows = store.mission(mission_id)
        if not rows:
            raise HTTPException(404, f"no captures for mission {mission_id}")
        feats = []
        for r in rows:
            if r["lat"] is None or r["lon"] is None:
                continue
            pub = _public(r)
            props = {
                k: pub[k]
                for k in ("id", "capture_index", "status", "heads", "area_m2", "time", "heads_per_m2")
            }
            geom = {"type": "Point", "coordinates": [r["lon"], r["lat"]]}
            if footprints and _usable_area(r) and _footprint_finite(r):
                geom = _footprint_polygon(r)
            feats.append({"type": "Feature", "geometry": geom, "properties": props})
        return JSONResponse(
            {"type": "FeatureCollection", "features": feats}, media_type="application/geo+json"
        )

    return app


def _footprint_finite(r: dict) -> bool:
    """Footprint sides (or GSD) are finite numbers, so the polygon is drawable."""
    values = (r["footprint_w_m"], r["footprint_h_m"]) if r["footprint_w_m"] is not None else (r["gsd_mm_px"],)
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def _footprint_polygon(r: dict) -> dict:
    """Ground footprint as a lon/lat polygon around the capture point, rotated by its yaw."""
    if r["footprint_w_m"] is not None:
        w, h = r["footprint_w_m"], r["footprint_h_m"]
    else:
        g = r["gsd_mm_px"] / 1000.0
        w, h = r["width_px"] * g, r["height_px"] * g
    yaw = math.radians(r["yaw_deg"] or 0.0)
    m_per_deg_lon = _M_PER_DEG_LAT * math.cos(math.radians(r["lat"]))
    ring = []
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)):
        x, y = sx * w / 2, sy * h / 2  # image right, image up (= heading) in metres
        east = x * math.cos(yaw) + y * math.sin(yaw)
        north = -x * math.sin(yaw) + y * math.cos(yaw)
        ring.append([r["lon"] + east / m_per_deg_lon, r["lat"] + north / _M_PER_DEG_LAT])
    return {"type": "Polygon", "coordinates": [ring]}
