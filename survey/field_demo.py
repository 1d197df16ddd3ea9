"""`survey demo` (`make demo`): the whole field workflow on the embedded default, end to end.

    python -m survey.field_demo [--out out/demo] [--speed 20] [--quick]

1. plan   the thesis's 1 ha field with the thesis preset (`survey plan --preset thesis`): 3 lanes,
          9 photos on the 36 m grid, 5 m altitude, 2 m/s; `.plan` and friends into OUT/plan/;
2. vehicle `sitl run` as a child process on free loopback ports (PX4 SITL layout: the vehicle pushes
          its GCS link to our UDP port), EKF on PX4-SITL-like sensor noise, lockstep --speed F;
3. fly    `survey fly` against it (upload, arm, AUTO.MISSION, progress, land, disarm), while
          `survey capture --camera sim` (the companion, on the vehicle's onboard link; `sitl run
          --camera none`) takes each photo on its CAMERA_TRIGGER (OUT/captures.json is the GCS's list);
4. photos `survey capture` renders each from the vehicle's true pose over the georeferenced synthetic
          field at the plan's GSD (~1.7 mm/px at 4 m), geotags it at the trigger time (EXIF GPS,
          Pix4D/ODM sidecars) and posts it to `survey serve` from its durable queue (OUT/capture/);
5. count  `survey serve` (child process on loopback, started before the flight; `--count local`
          counts the geotagged photos in-process instead) counts them and gives the mission's yield;
          then "hand count" 3 photos (every head in the photo's area, from the synthetic truth) into
          OUT/quadrats.csv, `survey calibrate` the mission with it, and read the yield again: raw and
          calibrated, the calibrated 95 % interval carrying sampling, calibration and the agronomic
          inputs' uncertainty (28 ± 2 kernels/head, 0.034 ± 0.002 g/kernel);
6. report raw and calibrated estimates beside the synthetic field's ground truth, a PNG map (flight
          track from the vehicle's tlog, capture points coloured by detected density over the true
          density) and OUT/summary.json.

The detector is the one shipped in survey/models/ (YOLOv8n, `survey train --preset hero9`, checked
against its model card's SHA-256): nothing is trained or downloaded. `--quick` is the smoke test:
a 24 x 24 m field on a 12 m grid (4 photos), the colour-blob detector (`survey.counting.blob`, no
torch, no training).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flightcore.api.ready_line import READY_RE
from survey.subcommand import add_subcommand, run_standalone

KERNELS_PER_HEAD = 28.0  # thesis Section 6.3.2 case study
KERNEL_WEIGHT_G = 0.034  # 150 kernels = 5.1 g
# Their uncertainty as a field team would give it (a few heads threshed, one 150-kernel sample).
KERNELS_PER_HEAD_SD = 2.0
KERNEL_WEIGHT_G_SD = 0.002
N_HAND_COUNTED = 3  # photos "hand counted" (from the synthetic truth) to calibrate the detector


class DemoError(Exception):
    """A step of the demo failed; the message says which and why."""


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------------------
# The synthetic field: a head density that varies over the field (pure, testable)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DensityField:
    """Heads per m² at (x, y) metres in the field's local frame: a base level, an East-West trend
    and one Gaussian patch of denser wheat (a wetter corner), clipped to the typical 200-800 range."""

    width_m: float
    height_m: float
    base_per_m2: float = 330.0
    trend_per_m2: float = 140.0  # added across the field from West to East
    patch_per_m2: float = 260.0
    patch_xy_frac: tuple[float, float] = (0.3, 0.75)
    patch_sigma_frac: float = 0.28

    def at(self, x_m: float, y_m: float) -> float:
        u = min(1.0, max(0.0, x_m / self.width_m))
        px, py = self.patch_xy_frac[0] * self.width_m, self.patch_xy_frac[1] * self.height_m
        s = self.patch_sigma_frac * max(self.width_m, self.height_m)
        d2 = (x_m - px) ** 2 + (y_m - py) ** 2
        v = self.base_per_m2 + self.trend_per_m2 * u + self.patch_per_m2 * math.exp(-d2 / (2 * s * s))
        return min(800.0, max(200.0, v))

    def field_mean(self, n: int = 200) -> float:
        """Mean density over the rectangle (midpoint rule, n x n): the field's true head density."""
        total = 0.0
        for i in range(n):
            for j in range(n):
                total += self.at((i + 0.5) * self.width_m / n, (j + 0.5) * self.height_m / n)
        return total / (n * n)


# ------------------------------------------------------------------------------------------------
# Child processes: the vehicle and the capture service
# ------------------------------------------------------------------------------------------------
def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Child:
    """A child process whose combined output is collected (and echoed with a prefix if asked)."""

    def __init__(
        self, name: str, args: Sequence[str], log_path: Path, echo: Callable[[str], bool] | None = None
    ):
        self.name = name
        self.lines: list[str] = []
        self.log_path = log_path
        self._echo = echo
        # The children are this interpreter's `-m` modules (sitl.cli, survey.service.cli, ...), run in
        # the caller's working directory: an installed package finds them in site-packages, a
        # checkout on PYTHONPATH through the inherited environment; no source tree is assumed.
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            list(args),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self._log = open(log_path, "w")
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.lines.append(line)
            self._log.write(line + "\n")
            self._log.flush()
            if self._echo is not None and self._echo(line):
                say(f"  [{self.name}] {line}")

    def wait_for(self, pattern: re.Pattern, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        seen = 0
        while time.monotonic() < deadline:
            while seen < len(self.lines):
                m = pattern.search(self.lines[seen])
                seen += 1
                if m:
                    return m
            if self.proc.poll() is not None:
                time.sleep(0.2)  # let the reader drain
                raise DemoError(
                    f"{self.name} exited with {self.proc.returncode} before it was ready:\n"
                    + "\n".join(self.lines[-15:])
                )
            time.sleep(0.05)
        raise DemoError(f"{self.name} not ready within {timeout_s:g} s:\n" + "\n".join(self.lines[-15:]))

    def stop(self, timeout_s: float = 20.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                try:
                    self.proc.wait(60)  # a killed process on a loaded machine can take a while to go
                except subprocess.TimeoutExpired:
                    say(f"{self.name}: did not exit after SIGKILL within 60 s (pid {self.proc.pid})")
        self._thread.join(2.0)
        self._log.close()
        return self.proc.returncode


def track_from_tlog(path: Path, system_id: int = 1) -> list[tuple[float, float, float, float]]:
    """(t_s, lat, lon, relative alt m) of every GLOBAL_POSITION_INT the vehicle sent, from a .tlog."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    if not path.is_file():
        return []
    log = mavutil.mavlink_connection(str(path), dialect="common")
    out, last_t = [], -1.0
    try:
        while True:
            m = log.recv_match(type="GLOBAL_POSITION_INT")
            if m is None:
                break
            if m.get_srcSystem() != system_id:
                continue
            t = m.time_boot_ms / 1000.0
            if t > last_t:  # each message is logged once per link: keep one
                out.append((t, m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000.0))
                last_t = t
    finally:
        log.close()
    return out


# ------------------------------------------------------------------------------------------------
# Counting: through the capture service, or in-process
# ------------------------------------------------------------------------------------------------
def _wait_counted(url: str, samples: list[dict], mission_id: str, timeout_s: float) -> dict:
    """Wait until `survey serve` has counted the mission's captures (posted by `survey capture`);
    fills each sample's heads_detected from its capture record."""
    import httpx

    with httpx.Client(base_url=url, timeout=30.0) as client:
        deadline = time.monotonic() + timeout_s
        last = None
        unanswered = 0
        while time.monotonic() < deadline:
            try:
                r = client.get(f"/missions/{mission_id}/yield")
                if r.status_code == 200 and r.json()["n_pending"] == 0:
                    body = r.json()
                    for s in samples:
                        rec = client.get(f"/captures/{s['capture_id']}").json()
                        s["heads_detected"] = rec.get("heads")
                    return body
            except httpx.TransportError:
                # A service busy counting full frames on a loaded machine can be slow to answer: keep
                # polling until the deadline rather than fail the demo on one slow status request.
                unanswered += 1
                time.sleep(0.3)
                continue
            if r.status_code == 200:
                body = r.json()
                if body["n_counted"] != last:
                    last = body["n_counted"]
                    say(f"count: {body['n_counted']}/{body['n_captures']} counted")
            time.sleep(0.3)
    raise DemoError(
        f"the capture service did not count {len(samples)} photos within {timeout_s:g} s"
        + (f" ({unanswered} status requests unanswered)" if unanswered else "")
    )


def _count_local(detector, samples: list[dict]) -> dict:
    from survey.counting.imageio import load_image_rgb
    from survey.yield_model import field_estimate

    for i, s in enumerate(samples):
        s["heads_detected"] = len(detector.detect(load_image_rgb(Path(s["image"]))))
        say(f"count: sample {i + 1}/{len(samples)}: {s['heads_detected']} heads")
    dens = [s["heads_detected"] / s["sample_area_m2"] for s in samples]
    return field_estimate(dens, KERNELS_PER_HEAD, KERNEL_WEIGHT_G).to_dict()


def hand_counted(samples: list[dict], n: int = N_HAND_COUNTED) -> list[dict]:
    """The photos a person counts: ``n`` spread over the flight (first, middle(s), last)."""
    if len(samples) <= n:
        return list(samples)
    idx = sorted({round(k * (len(samples) - 1) / (n - 1)) for k in range(n)})
    return [samples[i] for i in idx]


def write_quadrats_csv(path: Path, quadrats: list[dict]) -> Path:
    """``capture,hand_heads``: the 'hand counts' (every head in the photo's ground area, from the
    synthetic truth) in the file format `survey calibrate --counts` reads."""
    lines = ["capture,hand_heads"] + [f"{q['index']},{q['true_heads_in_area']}" for q in quadrats]
    path.write_text("\n".join(lines) + "\n")
    return path


def _calibrate_local(samples: list[dict], quadrats_csv: Path, est: dict) -> dict:
    """In-process equivalent of `survey calibrate` + the service's calibrated yield."""
    from survey.calibration import calibrate_against, capture_aliases, read_hand_counts
    from survey.yield_model import Agronomy, calibrated_field_yield

    cal = calibrate_against(
        read_hand_counts(quadrats_csv),
        capture_aliases([{"capture_index": s["index"], "heads": s["heads_detected"]} for s in samples]),
        str(quadrats_csv),
    )
    agro = Agronomy(KERNELS_PER_HEAD, KERNEL_WEIGHT_G, KERNELS_PER_HEAD_SD, KERNEL_WEIGHT_G_SD)
    dens = [s["heads_detected"] / s["sample_area_m2"] for s in samples]
    return {
        **est,
        "calibration": cal.to_dict(),
        "calibrated": calibrated_field_yield(dens, agro, cal).to_dict(),
    }


def _calibrate_service(url: str, mission_id: str, quadrats_csv: Path) -> dict:
    """`survey calibrate --server URL` (the library call), then the mission's yield again."""
    import httpx

    from survey.calibration import CalibrationError, _calibrate_server, read_hand_counts

    try:
        _calibrate_server(url, mission_id, read_hand_counts(quadrats_csv), None)
    except CalibrationError as exc:
        raise DemoError(f"calibration failed: {exc}") from None
    r = httpx.get(
        f"{url}/missions/{mission_id}/yield",
        timeout=30.0,
        params={"kernels_per_head_sd": KERNELS_PER_HEAD_SD, "kernel_weight_g_sd": KERNEL_WEIGHT_G_SD},
    )
    if r.status_code != 200:
        raise DemoError(f"GET /missions/{mission_id}/yield after calibration: {r.status_code} {r.text}")
    return r.json()


# ------------------------------------------------------------------------------------------------
# The demo
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DemoOptions:
    out: Path = Path("out/demo")
    speed: float = 20.0
    quick: bool = False
    controller: str = "stsmc"
    count: str = "service"  # or "local"
    detector: str | None = None  # None: yolo (demo weights), blob with --quick
    fly_timeout_s: float = 900.0
    seed: int = 0
    sim_frame: str | None = (
        None  # survey capture --sim-frame WxH (None: the full 5184 x 3888; --quick: 1296x972)
    )


def run_demo(o: DemoOptions) -> dict:
    from survey.export import write_bundle
    from survey.field import parse_field
    from survey.plan import make_plan, thesis_preset_options

    t_all = time.monotonic()
    out = o.out
    out.mkdir(parents=True, exist_ok=True)
    detector_kind = o.detector or ("blob" if o.quick else "yolo")
    if detector_kind == "yolo":
        import importlib.util

        missing = [m for m in ("torch", "ultralytics") if importlib.util.find_spec(m) is None]
        if missing:  # say so before flying, not after
            raise DemoError(
                f"the YOLO detector needs {', '.join(missing)} (make setup-vision, or "
                f"pip install -e '.[vision]'); or run with --detector blob"
            )

    # 1. plan ------------------------------------------------------------------------------------
    field_spec, overrides = (
        ("24x24m", {"spacing_m": 12.0, "photo_spacing_m": 12.0}) if o.quick else ("1ha", {})
    )
    say(
        f"[1/6] plan: survey plan --preset thesis --field {field_spec}"
        + (" --spacing 12" if o.quick else "")
        + f" --out {out / 'plan'}"
    )
    fld = parse_field(field_spec)
    plan = make_plan(fld, thesis_preset_options(**overrides))
    write_bundle(plan, out / "plan")
    ps = plan.summary()
    say(
        f"      {ps['lanes']} lanes, {ps['captures']} photos, {ps['path_length_m']:.0f} m at "
        f"{plan.options.speed_m_s:g} m/s, {plan.options.altitude_m:g} m; GSD {ps['gsd_mm_px']:.2f} mm/px at nadir"
    )
    for w in ps["warnings"]:
        if w.startswith("GSD"):
            say(f"      warning: {w}")

    # 2. counting service (up before the flight: the companion posts while it flies) --------------
    w_m, h_m = _field_size(plan)
    density = DensityField(w_m, h_m)
    true_mean = density.field_mean()
    gsd = round(float(ps["gsd_mm_px"]), 3)  # the plan's nadir GSD: what the photos are rendered at
    weights = None
    tiling = ["--tile", "640", "--overlap", "96"]  # the blob baseline's; YOLO takes its model card's
    if detector_kind == "yolo":
        from survey.counting.detector import CountingError
        from survey.counting.model_card import shipped_weights

        try:
            weights, card = shipped_weights()
        except CountingError as exc:
            raise DemoError(str(exc)) from None
        lo, hi = card.inference.gsd_mm_px_range
        say(
            f"      count: shipped detector {weights.name} (SHA-256 {card.sha256[:12]}…, trained at {lo:g}-{hi:g} "
            f"mm/px by `{card.command}`; conf {card.inference.conf:g}, tiles {card.inference.tile_px} px)"
        )
        if not lo <= gsd <= hi:
            say(f"      warning: the plan's GSD {gsd:g} mm/px is outside the detector's training range")
        tiling = []
    else:
        say("      count: colour-blob detector (no torch, no training)")
    mission_id = f"demo-{'quick' if o.quick else 'thesis'}-{time.strftime('%Y%m%dT%H%M%S')}"
    service = None
    service_url = None
    if o.count == "service":
        port = free_port(socket.SOCK_STREAM)
        db = out / "captures.sqlite"
        for p in (db, Path(str(db) + "-wal"), Path(str(db) + "-shm")):
            if p.exists():
                p.unlink()
        sargs = [
            sys.executable,
            "-m",
            "survey.service.cli",
            "--db",
            str(db),
            "--port",
            str(port),
            "--host",
            "127.0.0.1",
            "--detector",
            detector_kind,
            "--kernels-per-head",
            str(KERNELS_PER_HEAD),
            "--kernel-weight-g",
            str(KERNEL_WEIGHT_G),
            "--log-level",
            "warning",
            *tiling,
        ]
        if weights is not None:
            sargs += ["--weights", str(weights)]
        say(
            f"      count: survey serve --db {db} --port {port} --detector {detector_kind} (up before the flight)"
        )
        service = Child("serve", sargs, out / "serve.log", echo=lambda line: "error" in line.lower())
        service_url = f"http://127.0.0.1:{port}"
    try:
        if service is not None:
            _wait_http(f"{service_url}/healthz", service, 120.0)
        report, fly_wall, manifest = _fly_with_capture(o, out, plan, mission_id, service_url)
        if not report.captures:
            raise DemoError("the flight recorded no photos")
        achieved = report.duration_s / fly_wall if fly_wall > 0 else math.nan
        samples = _samples_from_manifest(manifest, plan, fld, density)
        if not samples:
            raise DemoError(f"survey capture produced no geotagged photo (log: {out / 'capture.log'})")
        gsd = samples[0]["sample_gsd_mm_px"]
        quadrats = hand_counted(samples)
        quadrats_csv = write_quadrats_csv(out / "quadrats.csv", quadrats)

        # 5. count --------------------------------------------------------------------------------
        if o.count == "service":
            missing = [s["index"] for s in samples if not s.get("capture_id")]
            if missing:
                raise DemoError(
                    f"photos {missing} were not posted by survey capture (log: {out / 'capture.log'})"
                )
            assert service_url is not None  # started in step 1 for --count service
            say(f"[5/6] count: {len(samples)} photos posted by survey capture; waiting for {service_url} ...")
            _wait_counted(service_url, samples, mission_id, 1800.0)
            say(
                f"      survey calibrate --counts {quadrats_csv} --server {service_url} "
                f"--mission {mission_id}   # {len(quadrats)} photos hand counted"
            )
            est = _calibrate_service(service_url, mission_id, quadrats_csv)
        else:
            from survey.counting.factory import build_detector

            say(f"[5/6] count: {len(samples)} photos in this process ...")
            det = (
                build_detector("yolo", weights)
                if detector_kind == "yolo"
                else build_detector(detector_kind, None, tile_px=640, overlap_px=96, gsd_mm_px=gsd)
            )
            est = _calibrate_local(samples, quadrats_csv, _count_local(det, samples))
    finally:
        if service is not None:
            service.stop()

    # 6. report -----------------------------------------------------------------------------------
    from survey.yield_model import estimate_yield, field_estimate

    truth = estimate_yield(true_mean, KERNELS_PER_HEAD, KERNEL_WEIGHT_G)
    sample_truth = field_estimate(
        [s["true_heads_in_area"] / s["sample_area_m2"] for s in samples], KERNELS_PER_HEAD, KERNEL_WEIGHT_G
    )
    cal = est.get("calibrated")
    ci = cal["yield_t_ha_ci95"] if cal else est.get("yield_t_ha_ci95")
    summary: dict[str, Any] = {
        "plan": {
            "field": field_spec,
            "preset": "thesis",
            **{
                k: ps[k]
                for k in (
                    "area_m2",
                    "lanes",
                    "captures",
                    "path_length_m",
                    "altitude_m",
                    "gsd_mm_px",
                    "footprint_m",
                )
            },
        },
        "flight": {
            "controller": o.controller,
            "estimator": "ekf",
            "sensor_noise": "px4-sitl",
            "requested_speed": o.speed,
            "achieved_speed": achieved,
            "flight_s": report.duration_s,
            "wall_s": fly_wall,
            "photos": len(report.captures),
            "photos_planned": ps["captures"],
            "items_reached": len(report.reached),
            "items": report.items,
            "max_distance_to_planned_capture_m": max(s["distance_to_planned_m"] for s in samples),
        },
        "detector": {
            "kind": detector_kind,
            "weights": str(weights) if weights else None,
            "counted_by": "survey serve" if o.count == "service" else "in-process",
            "gsd_mm_px": gsd,
        },
        "hand_counts": {
            "file": str(quadrats_csv),
            "captures": [q["index"] for q in quadrats],
            "kernels_per_head": f"{KERNELS_PER_HEAD:g} ± {KERNELS_PER_HEAD_SD:g}",
            "kernel_weight_g": f"{KERNEL_WEIGHT_G:g} ± {KERNEL_WEIGHT_G_SD:g}",
        },
        "estimate": est,
        "ground_truth": {
            "field_heads_per_m2": true_mean,
            "field_yield_t_ha": truth.yield_t_ha,
            "samples_true_heads_per_m2": sample_truth.heads_per_m2,
            "samples_true_yield_t_ha": sample_truth.estimate.yield_t_ha,
            "kernels_per_head": KERNELS_PER_HEAD,
            "kernel_weight_g": KERNEL_WEIGHT_G,
        },
        "truth_in_ci95": bool(ci and ci[0] <= truth.yield_t_ha <= ci[1]),
        "samples": [
            {
                k: s[k]
                for k in (
                    "index",
                    "lat",
                    "lon",
                    "x_m",
                    "y_m",
                    "relative_alt_m",
                    "yaw_deg",
                    "true_heads_per_m2",
                    "true_heads",
                    "true_heads_in_area",
                    "heads_detected",
                    "sample_area_m2",
                    "distance_to_planned_m",
                    "image",
                    "true_x_m",
                    "true_y_m",
                    "geotag_error_h_m",
                    "camera_file",
                )
            }
            for s in samples
        ],
        "capture": _capture_summary(samples, manifest),
        "notes": [
            f"photos: survey capture --camera sim rendered each from the vehicle's true pose at its trigger "
            f"(HIL_STATE_QUATERNION) over the georeferenced synthetic field at the plan's GSD ({gsd:.2f} mm/px "
            f"at nadir), JPEG + EXIF, geotagged and posted by the companion's queue",
            "geotags: the vehicle's GLOBAL_POSITION_INT/ATTITUDE interpolated at each CAMERA_TRIGGER time "
            "(the HERO9 reports no positions; docs/thesis.md slip 10); error = distance to the true position",
            "truth_in_ci95 tests the calibrated interval (raw interval: estimate.yield_t_ha_ci95); true heads in a "
            "photo's area include heads hidden under leaves, as a hand count of the quadrat would",
        ],
    }
    tlog = out / "vehicle.tlog"
    track = track_from_tlog(tlog)
    map_path = write_map(out / "map.png", plan, fld, density, track, samples, summary)
    summary["map"] = str(map_path)
    summary["wall_s"] = time.monotonic() - t_all
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    _print_result(summary, out)
    _print_capture(summary["capture"])
    return summary


# ------------------------------------------------------------------------------------------------
# The flight with the companion capture process (the real path)
# ------------------------------------------------------------------------------------------------
CAPTURE_READY_RE = re.compile(r"survey capture: ready")


def _fly_with_capture(o: DemoOptions, out: Path, plan, mission_id: str, service_url: str | None):
    """`sitl run` (no built-in camera) + `survey capture --camera sim` + `survey fly`; after the
    landing the capture process finishes its queue (render, geotag, post) and writes its manifest."""
    import shutil

    from survey.fly import FlyError, fly

    gcs_port, api_port = free_port(), free_port()
    tlog = out / "vehicle.tlog"
    if tlog.exists():
        tlog.unlink()
    args = [
        sys.executable,
        "-m",
        "sitl.cli",
        "run",
        "--gcs-port",
        str(gcs_port),
        "--api-port",
        str(api_port),
        "--gcs-bind-port",
        "0",
        "--api-bind-port",
        "0",
        "--speed",
        f"{o.speed:g}",
        "--controller",
        o.controller,
        "--estimator",
        "ekf",
        "--sensor-noise",
        "px4-sitl",
        "--seed",
        str(o.seed),
        "--tlog",
        str(tlog),
        "--camera",
        "none",
        "--quiet",
    ]
    say(
        f"[2/6] vehicle: sitl run --controller {o.controller} --estimator ekf --sensor-noise px4-sitl "
        f"--speed {o.speed:g} --camera none (GCS link -> udp 127.0.0.1:{gcs_port}, onboard -> {api_port})"
    )
    cap_out = out / "capture"
    if cap_out.exists():
        shutil.rmtree(cap_out)  # idempotent: no photos or queue of an earlier run
    cargs = [
        sys.executable,
        "-m",
        "survey.capture.cli",
        "--connect",
        f"udpin:127.0.0.1:{api_port}",
        "--camera",
        "sim",
        "--plan",
        str(out / "plan" / "plan.geojson"),
        "--mission-id",
        mission_id,
        "--out",
        str(cap_out),
        "--crop-height",
        f"{plan.options.crop_height_m:g}",
        "--seed",
        str(o.seed),
        "--drain-timeout",
        "3600",
    ]
    if service_url:
        cargs += ["--service", service_url]
    frame = o.sim_frame or (
        "1296x972" if o.quick else None
    )  # a centre crop at the same GSD keeps --quick quick
    if frame:
        cargs += ["--sim-frame", frame]
    say(
        f"      survey capture --connect udpin:127.0.0.1:{api_port} --camera sim --plan {out / 'plan' / 'plan.geojson'}"
        + (f" --service {service_url}" if service_url else "")
        + (f" --sim-frame {frame}" if frame else "")
    )
    vehicle = Child("sitl", args, out / "sitl.log", echo=lambda line: "error" in line.lower())
    capture = Child(
        "capture", cargs, out / "capture.log", echo=lambda line: "error" in line.lower() or "FAILED" in line
    )
    try:
        try:
            vehicle.wait_for(READY_RE, 60.0)
            capture.wait_for(CAPTURE_READY_RE, 60.0)
            say(
                f"[3/6] fly: survey fly {out / 'plan' / 'mission.plan'} --connect udpin:127.0.0.1:{gcs_port} "
                f"--captures-out {out / 'captures.json'}"
            )
            t_fly = time.monotonic()
            try:
                report = fly(
                    out / "plan" / "mission.plan",
                    f"udpin:127.0.0.1:{gcs_port}",
                    timeout_s=o.fly_timeout_s,
                    mission_id=mission_id,
                    camera=plan.camera.name,
                    crop_height_m=plan.options.crop_height_m,
                    captures_out=out / "captures.json",
                    progress_interval_s=3.0,
                    log=lambda s: say("      " + s),
                )
            except FlyError as exc:
                raise DemoError(f"the flight failed: {exc} (vehicle log: {out / 'sitl.log'})") from None
            fly_wall = time.monotonic() - t_fly
        finally:
            vehicle.stop()
        say(f"[4/6] photos: survey capture renders, geotags and posts the {len(report.captures)} photos ...")
        capture.proc.send_signal(signal.SIGINT)  # stop taking photos, finish the queue, write the manifest
        try:
            rc = capture.proc.wait(3700.0)
        except subprocess.TimeoutExpired:
            raise DemoError(
                f"survey capture did not finish its queue in 3700 s (log: {out / 'capture.log'})"
            ) from None
        if rc != 0:
            raise DemoError(
                f"survey capture exited {rc}: not every photo was taken and posted:\n"
                + "\n".join(capture.lines[-8:])
            )
    finally:
        capture.stop()
    manifest_path = cap_out / "captures.json"
    if not manifest_path.is_file():
        raise DemoError(
            f"survey capture wrote no manifest (log: {out / 'capture.log'}):\n"
            + "\n".join(capture.lines[-15:])
        )
    return report, fly_wall, json.loads(manifest_path.read_text())


def _samples_from_manifest(manifest: dict, plan, fld, density: DensityField) -> list[dict]:
    """One sample per geotagged photo of `survey capture`'s manifest, with its ground truth and the
    geotag's error against the vehicle's true position at the trigger (and the EXIF read back)."""
    from survey.capture.exif import ExifError, read_gps

    planned = plan.captures_xy
    out = []
    for row in manifest["captures"]:
        g, shot = row.get("geotag") or {}, row.get("shot") or {}
        extra = shot.get("extra") or {}
        if row["state"] not in ("tagged", "posted") or g.get("lat") is None or "true_heads" not in extra:
            continue
        tp = extra["true_pose"]
        (x, tx), (y, ty) = fld.to_local([g["lon"], tp["lon"]], [g["lat"], tp["lat"]])
        exif_err: float | str
        elat: float | None
        elon: float | None
        ealt: float | None
        try:
            elat, elon, ealt = read_gps(Path(row["tagged_path"]))
            (ex,), (ey,) = fld.to_local([elon], [elat])
            exif_err = math.hypot(ex - x, ey - y)
        except (ExifError, OSError, KeyError) as exc:
            elat = elon = ealt = None
            exif_err = f"unreadable: {exc}"
        fw, fh = extra["frame_px"]
        area = fw * fh * (g["gsd_mm_px"] / 1000.0) ** 2  # as the service computes it from the posted GSD
        out.append(
            {
                "index": row["seq"],
                "lat": g["lat"],
                "lon": g["lon"],
                "x_m": x,
                "y_m": y,
                "relative_alt_m": g["relative_alt_m"],
                "yaw_deg": g.get("yaw_deg", math.nan),
                "time_utc": g.get("utc"),
                "image": row["tagged_path"],
                "capture_id": row.get("service_id"),
                "camera_file": row.get("camera_file"),
                "true_x_m": tx,
                "true_y_m": ty,
                "true_heads_per_m2": density.at(tx, ty),
                "true_heads": extra["true_heads"],
                "true_heads_in_area": extra["true_heads_in_frame"],
                "sample_area_m2": area,
                "sample_gsd_mm_px": g["gsd_mm_px"],
                "distance_to_planned_m": min(math.hypot(tx - px, ty - py) for px, py in planned),
                "geotag_error_h_m": math.hypot(x - tx, y - ty),
                "geotag_source": g.get("source"),
                "exif_lat": elat,
                "exif_lon": elon,
                "exif_alt_m": ealt,
                "exif_vs_geotag_m": exif_err,
                "frame_px": [fw, fh],
            }
        )
    return out


def _capture_summary(samples: list[dict], manifest: dict) -> dict:
    errs = [s["geotag_error_h_m"] for s in samples]
    exif_ok = [isinstance(s["exif_vs_geotag_m"], float) and s["exif_vs_geotag_m"] < 0.01 for s in samples]
    summary = manifest.get("summary", {})
    return {
        "camera": manifest.get("camera"),
        "queue": summary.get("states"),
        # one trigger per photo: the autopilot never fires twice at one instant (PX4 camera_trigger)
        "triggers": summary.get("triggers"),
        "same_instant_triggers": summary.get("same_instant_triggers", 0),
        "photos_geotagged": len(samples),
        "photos_posted": sum(bool(s.get("capture_id")) for s in samples),
        "geotag_error_h_m_max": max(errs) if errs else None,
        "geotag_error_h_m_median": sorted(errs)[len(errs) // 2] if errs else None,
        "exif_gps_read_back_by": "Pillow",
        "exif_gps_matches_geotag": all(exif_ok) and bool(exif_ok),
        "photos": [
            {
                k: s[k]
                for k in (
                    "index",
                    "camera_file",
                    "geotag_error_h_m",
                    "exif_lat",
                    "exif_lon",
                    "exif_vs_geotag_m",
                    "frame_px",
                    "geotag_source",
                )
            }
            for s in samples
        ],
    }


def _print_capture(c: dict) -> None:
    q = c.get("queue") or {}
    err = c["geotag_error_h_m_max"]
    print(
        f"capture: {c['photos_posted']}/{c['photos_geotagged']} geotagged photos posted by survey capture "
        f"(queue: {', '.join(f'{k} {v}' for k, v in q.items() if v)}); geotag error vs true position "
        f"max {err:.3f} m, median {c['geotag_error_h_m_median']:.3f} m; EXIF GPS read back by Pillow "
        f"{'matches' if c['exif_gps_matches_geotag'] else 'DOES NOT match'} every geotag"
        if err is not None
        else "capture: no geotagged photos"
    )


def _json_default(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _field_size(plan) -> tuple[float, float]:
    minx, miny, maxx, maxy = plan.field.polygon_m.bounds
    return maxx - minx, maxy - miny


def _wait_http(url: str, child: Child, timeout_s: float) -> None:
    import httpx

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if child.proc.poll() is not None:
            raise DemoError(
                f"survey serve exited with {child.proc.returncode}:\n" + "\n".join(child.lines[-15:])
            )
        try:
            if httpx.get(url, timeout=1.0).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise DemoError(f"survey serve did not answer {url} within {timeout_s:g} s")


def write_map(
    path: Path, plan, fld, density: DensityField, track, samples: list[dict], summary: dict
) -> Path:
    """Field, true density (background), planned path, flown track, capture points by detected density."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    w_m, h_m = _field_size(plan)
    fig, ax = plt.subplots(figsize=(8, 7), dpi=110)
    xs = np.linspace(0, w_m, 120)
    ys = np.linspace(0, h_m, 120)
    grid = np.array([[density.at(x, y) for x in xs] for y in ys])
    vmin = min(grid.min(), *(s["heads_detected"] / s["sample_area_m2"] for s in samples))
    vmax = max(grid.max(), *(s["heads_detected"] / s["sample_area_m2"] for s in samples))
    im = ax.imshow(
        grid, origin="lower", extent=(0, w_m, 0, h_m), cmap="YlGn", vmin=vmin, vmax=vmax, alpha=0.55
    )
    ex, ey = plan.field.polygon_m.exterior.xy
    ax.plot(ex, ey, "k-", lw=1.2, label="field")
    px = [p[0] for p in plan.path_xyz]
    py = [p[1] for p in plan.path_xyz]
    ax.plot(px, py, "--", color="0.4", lw=1, label="planned path")
    if track:
        tx, ty = fld.to_local([t[2] for t in track], [t[1] for t in track])
        ax.plot(tx, ty, "-", color="tab:blue", lw=1.2, label="flown (vehicle tlog)")
    cx, cy = zip(*plan.captures_xy)
    ax.plot(cx, cy, "k+", ms=10, label="planned photos")
    dens = [s["heads_detected"] / s["sample_area_m2"] for s in samples]
    ax.scatter(
        [s["x_m"] for s in samples],
        [s["y_m"] for s in samples],
        c=dens,
        cmap="YlGn",
        vmin=vmin,
        vmax=vmax,
        s=140,
        edgecolors="k",
        zorder=5,
        label="photos (detected density)",
    )
    for s, d in zip(samples, dens):
        ax.annotate(f"{d:.0f}", (s["x_m"], s["y_m"]), textcoords="offset points", xytext=(8, 6), fontsize=8)
    fig.colorbar(im, ax=ax, label="heads per m² (background: synthetic truth)")
    est = summary["estimate"]
    ci = est.get("yield_t_ha_ci95")
    ci_txt = f" (95 % CI {ci[0]:.2f}-{ci[1]:.2f})" if ci else ""
    ax.set_title(
        f"yield {est['yield_t_ha']:.2f} t/ha{ci_txt}; truth "
        f"{summary['ground_truth']['field_yield_t_ha']:.2f} t/ha",
        fontsize=10,
    )
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_aspect("equal")
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.1), ncol=3, fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _print_result(s: dict, out: Path) -> None:
    from tabulate import tabulate

    hand = set(s.get("hand_counts", {}).get("captures", ()))
    rows: list[tuple[Any, ...]] = [
        (
            x["index"],
            f"{x['x_m']:.1f}",
            f"{x['y_m']:.1f}",
            f"{x['distance_to_planned_m']:.2f}",
            f"{x['true_heads_per_m2']:.0f}",
            x["true_heads_in_area"],
            x["heads_detected"],
            f"{x['heads_detected'] / x['sample_area_m2']:.0f}",
            "yes" if x["index"] in hand else "",
        )
        for x in s["samples"]
    ]
    print(
        tabulate(
            rows,
            headers=(
                "photo",
                "x (m)",
                "y (m)",
                "off plan (m)",
                "true heads/m²",
                "true heads",
                "detected",
                "detected heads/m²",
                "hand counted",
            ),
            disable_numparse=True,
        )
    )
    e, g, f = s["estimate"], s["ground_truth"], s["flight"]
    ci = e.get("yield_t_ha_ci95")
    c = e.get("calibrated")
    rows = [
        (
            "raw (detector counts)",
            f"{e['heads_per_m2']:.0f}",
            f"{e['yield_t_ha']:.2f}",
            f"{ci[0]:.2f} - {ci[1]:.2f} (sampling only)" if ci else "-",
        ),
    ]
    if c:
        k = e["calibration"]
        rows.append(
            (
                f"calibrated (x{k['ratio']:.3f} from {k['n_quadrats']} hand counts)",
                f"{c['heads_per_m2']:.0f}",
                f"{c['yield_t_ha']:.2f}",
                f"{c['yield_t_ha_ci95'][0]:.2f} - {c['yield_t_ha_ci95'][1]:.2f}",
            )
        )
    rows += [
        (
            "true heads of the samples",
            f"{g['samples_true_heads_per_m2']:.0f}",
            f"{g['samples_true_yield_t_ha']:.2f}",
            "",
        ),
        ("ground truth (whole field)", f"{g['field_heads_per_m2']:.0f}", f"{g['field_yield_t_ha']:.2f}", ""),
    ]
    print()
    print(
        tabulate(rows, headers=("yield", "heads/m²", "t/ha", "95 % interval (t/ha)"), disable_numparse=True)
    )
    if c:
        print(
            f"calibrated interval: sampling CV {100 * c['cv_sampling']:.1f} %, calibration CV "
            f"{100 * c['cv_calibration']:.1f} %, kernels/head CV {100 * c['cv_kernels_per_head']:.1f} %, "
            f"kernel weight CV {100 * c['cv_kernel_weight']:.1f} % (delta method, {c['dof']:.0f} dof)"
        )
    print(
        f"\nflight: {f['photos']}/{f['photos_planned']} photos, {f['flight_s']:.0f} s flown in {f['wall_s']:.0f} s "
        f"(x{f['achieved_speed']:.1f}), photos within {f['max_distance_to_planned_capture_m']:.2f} m of the plan; "
        f"truth {'inside' if s['truth_in_ci95'] else 'OUTSIDE'} the {'calibrated ' if c else ''}95 % interval"
    )
    print(f"wrote {out / 'summary.json'}, {out / 'map.png'}, {out / 'captures.json'}, {out / 'plan'}/")


# ------------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument(
        "--speed",
        type=float,
        default=20.0,
        help="simulation speed asked of `sitl run` (>= 10; the CPU may deliver less; default 20)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="smoke test: 24 x 24 m field, 4 photos, colour-blob detector (no training)",
    )
    p.add_argument("--controller", default="stsmc", help="sitl run --controller (default stsmc)")
    p.add_argument(
        "--count",
        choices=("service", "local"),
        default="service",
        help="count through `survey serve` (default) or in this process",
    )
    p.add_argument(
        "--detector",
        choices=("yolo", "blob"),
        default=None,
        help="yolo (the shipped detector; default) or blob (default with --quick)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--sim-frame",
        metavar="WxH",
        default=None,
        help="photos: a W x H centre crop of the simulated HERO9 frame, at the same GSD (default: "
        "the full 5184 x 3888; 1296x972 with --quick)",
    )
    p.set_defaults(func=_handle)


def _handle(args: argparse.Namespace) -> int:
    if not math.isfinite(args.speed) or args.speed < 10:
        print(f"survey demo: error: --speed must be >= 10 (got {args.speed!r})", file=sys.stderr)
        return 2
    o = DemoOptions(
        out=Path(args.out),
        speed=args.speed,
        quick=args.quick,
        controller=args.controller,
        count=args.count,
        detector=args.detector,
        seed=args.seed,
        sim_frame=args.sim_frame,
    )
    try:
        run_demo(o)
    except DemoError as exc:
        print(f"survey demo: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("survey demo: interrupted", file=sys.stderr)
        return 130
    return 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `survey demo` to the survey CLI."""
    return add_subcommand(
        subparsers,
        "demo",
        "the whole field workflow on a simulated vehicle (make demo)",
        __doc__,
        add_arguments,
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone(
        "python -m survey.field_demo", add_arguments, argv, description=__doc__.split("\n\n")[0]
    )


if __name__ == "__main__":
    raise SystemExit(main())
