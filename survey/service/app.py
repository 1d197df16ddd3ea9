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
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI, File, Form, HTTPException, Query, Request, UploadFile
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from survey.counting.detector import Detector, ImageReadError
from survey.counting.imageio import decode_image_format
from survey.service.store import CaptureStore, NewCapture
from survey.service.worker import CountingWorker
from survey.calibration import (CalibrationError, RatioCalibration, calibrate_against, capture_aliases,
                                whole_count)
from survey.yield_model import Agronomy, YieldInputError, calibrated_field_yield, field_estimate

_EXTENSIONS = {"JPEG": ".jpg", "MPO": ".jpg", "PNG": ".png", "TIFF": ".tif", "BMP": ".bmp",
               "WEBP": ".webp"}
_M_PER_DEG_LAT = 111_320.0  # spherical approximation, good to ~0.5 % for footprint drawing


@dataclass(frozen=True)
class ServiceConfig:
    """Server settings. ``token`` None disables auth; sizes in bytes."""

    db_path: Path
    images_dir: Path | None = None
    token: str | None = None
    max_upload_bytes: int = 40 * 1024 * 1024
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
    capture_index: int | None = Field(default=None, ge=0)
    gsd_mm_px: float | None = Field(default=None, gt=0, le=1000)
    footprint_m: tuple[float, float] | None = Field(default=None, description="ground width, height (m)")

    @model_validator(mode="after")
    def _positive_footprint(self) -> "CaptureMeta":
        if self.footprint_m is not None and not all(v > 0 and math.isfinite(v) for v in self.footprint_m):
            raise ValueError("footprint_m must be two positive numbers (m)")
        return self


def _public(record: dict) -> dict:
    out = {k: v for k, v in record.items() if k not in ("image_path",)}
    area, heads = record.get("area_m2"), record.get("heads")
    out["heads_per_m2"] = heads / area if (heads is not None and area) else None
    return out


def create_app(config: ServiceConfig, detector: Detector, start_worker: bool = True) -> FastAPI:
    store = CaptureStore(config.db_path, config.images_dir)
    worker = CountingWorker(store, detector)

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
            raise HTTPException(401, "missing or wrong token (send 'Authorization: Bearer TOKEN')",
                                headers={"WWW-Authenticate": "Bearer"})

    @app.middleware("http")
    async def limit_body(request: Request, call_next):
        # Refuse an oversized upload from its Content-Length before reading it.
        length = request.headers.get("content-length")
        if length is not None and length.isdigit() and int(length) > config.max_upload_bytes + 65536:
            return JSONResponse({"detail": f"upload larger than {config.max_upload_bytes} bytes"}, 413)
        return await call_next(request)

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
            fmt, width, height = decode_image_format(data, image.filename or "upload")
        except ImageReadError as exc:
            raise HTTPException(415 if exc.unsupported else 422, str(exc)) from None
        fw, fh = meta.footprint_m if meta.footprint_m else (None, None)
        new = NewCapture(meta.mission_id, width, height, _EXTENSIONS[fmt], meta.capture_index,
                         meta.time, meta.lat, meta.lon, meta.altitude_m, meta.yaw_deg,
                         meta.gsd_mm_px, fw, fh)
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
    def mission_yield(mission_id: str, kernels_per_head: float | None = Query(None),
                      kernel_weight_g: float | None = Query(None),
                      kernels_per_head_sd: float | None = Query(None, ge=0),
                      kernel_weight_g_sd: float | None = Query(None, ge=0)) -> dict:
        rows = store.mission(mission_id)
        if not rows:
            raise HTTPException(404, f"no captures for mission {mission_id}")
        kph = kernels_per_head if kernels_per_head is not None else config.kernels_per_head
        kw = kernel_weight_g if kernel_weight_g is not None else config.kernel_weight_g
        done = [r for r in rows if r["status"] == "done"]
        with_area = [r for r in done if r["area_m2"]]
        out: dict[str, Any] = {
            "mission_id": mission_id, "n_captures": len(rows), "n_counted": len(done),
            "n_pending": sum(r["status"] in ("queued", "counting") for r in rows),
            "n_failed": sum(r["status"] == "failed" for r in rows),
            "heads_total": sum(r["heads"] for r in done),
        }
        notes = []
        if len(with_area) < len(done):
            notes.append(f"{len(done) - len(with_area)} counted capture(s) have no GSD/footprint: "
                         "not in the density")
        if out["n_pending"]:
            notes.append(f"{out['n_pending']} capture(s) not counted yet")
        if not with_area:
            raise HTTPException(409, "no counted capture with a known area yet; " + "; ".join(notes))
        densities = [r["heads"] / r["area_m2"] for r in with_area]
        if kph is None or kw is None:
            raise HTTPException(422, "give kernels_per_head and kernel_weight_g (query parameters) "
                                     "or start the server with defaults")
        try:
            est = field_estimate(densities, kph, kw).to_dict()
            stored = store.calibration(mission_id)
            if stored is not None and len(densities) >= 2:
                agro = Agronomy(kph, kw, kernels_per_head_sd if kernels_per_head_sd is not None
                                else config.kernels_per_head_sd,
                                kernel_weight_g_sd if kernel_weight_g_sd is not None else config.kernel_weight_g_sd)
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
            props = {k: r[k] for k in ("id", "capture_index", "status", "heads", "area_m2", "time")}
            props["heads_per_m2"] = _public(r)["heads_per_m2"]
            geom = {"type": "Point", "coordinates": [r["lon"], r["lat"]]}
            if footprints and r["area_m2"]:
                geom = _footprint_polygon(r)
            feats.append({"type": "Feature", "geometry": geom, "properties": props})
        return JSONResponse({"type": "FeatureCollection", "features": feats},
                            media_type="application/geo+json")

    return app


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
