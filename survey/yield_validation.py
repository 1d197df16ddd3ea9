"""Validation of counting, calibration and the yield interval on held-out synthetic fields.

    python -m survey.yield_validation [--fields 20] [--json docs/yield_validation.json] \
        [--write-docs docs/yield.md] [--figures docs/figures]
    python -m survey.yield_validation --from-json docs/yield_validation.json --write-docs docs/yield.md

Each field is what a survey of one farm would give, drawn from seeds (``FIELD_SEED0 + k``) and a
generator setting (`randomized_spec` drawn once per field from the field's own seed, GSD fixed at
the HERO9's 1.7 mm/px at 4 m) that training never used (training: image seeds 0..1999; threshold
choice: 700,000 on; the demo: 30,000 on):

* a true mean density D (200–650 heads/m²) and a spatial spread (CV 8–25 %, log-normal);
* 9–30 photos, each a sample of ``photo_px`` whose true density is D × spread, heads Poisson;
* true kernels per head and kernel weight drawn from the value ± sd the estimate is given
  (28 ± 2, 0.034 ± 0.002 g), so the truth really is uncertain the way the interval says;
* the first ``n_quadrats`` photos hand-counted (every head in the photo's ground area).

Per field: the raw (uncalibrated) density and its bias against D, the calibrated yield against
the field's true yield D × K × W, and whether the 95 % interval holds it. Per image: detected
against true heads (MAE). ``--write-docs`` replaces the text between ``<!-- validation:begin -->``
and ``<!-- validation:end -->`` with these tables; ``--figures`` writes the two PNGs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

FIELD_SEED0 = 900_000
GSD_MM_PX = 1.7
KERNELS_PER_HEAD, KERNELS_PER_HEAD_SD = 28.0, 2.0
KERNEL_WEIGHT_G, KERNEL_WEIGHT_G_SD = 0.034, 0.002
BEGIN, END = "<!-- validation:begin -->", "<!-- validation:end -->"


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """One held-out field (truth and how it was photographed)."""

    index: int
    seed: int
    heads_per_m2: float
    spatial_cv: float
    n_photos: int
    kernels_per_head: float
    kernel_weight_g: float

    @property
    def yield_t_ha(self) -> float:
        return self.heads_per_m2 * self.kernels_per_head * self.kernel_weight_g / 100.0


def field_specs(n_fields: int, seed0: int = FIELD_SEED0) -> list[FieldSpec]:
    out = []
    for k in range(n_fields):
        rng = np.random.default_rng(seed0 + k)
        out.append(FieldSpec(k, seed0 + k, float(rng.uniform(200, 650)), float(rng.uniform(0.08, 0.25)),
                             int(rng.integers(9, 31)), float(rng.normal(KERNELS_PER_HEAD, KERNELS_PER_HEAD_SD)),
                             float(rng.normal(KERNEL_WEIGHT_G, KERNEL_WEIGHT_G_SD))))
    return out


def field_photos(field: FieldSpec, photo_px: tuple[int, int]):
    """(image, true heads in its area, labelled heads, area m²) for each photo of a field."""
    from survey.synthetic.canopy import generate_canopy, randomized_spec

    rng = np.random.default_rng([field.seed, 1])
    base = randomized_spec(rng, photo_px[0], photo_px[1], gsd_mm_px=GSD_MM_PX)
    sigma = math.sqrt(math.log(1 + field.spatial_cv ** 2))
    for i in range(field.n_photos):
        d = field.heads_per_m2 * float(rng.lognormal(-sigma ** 2 / 2, sigma))
        # the same field on each photo, with the sun moving a little and the light changing
        spec = dataclasses.replace(base, heads_per_m2=min(d, 1400.0),
                                   sun_azimuth_deg=(base.sun_azimuth_deg + rng.uniform(-10, 10)) % 360)
        c = generate_canopy(spec, seed=int(rng.integers(2 ** 31)))
        yield c.image_rgb, len(c.heads), c.count, c.area_m2


def validate(detector, n_fields: int, photo_px: tuple[int, int], n_quadrats: int, progress: bool = True) -> dict:
    from survey.calibration import fit_ratio
    from survey.yield_model import Agronomy, calibrated_field_yield

    agro = Agronomy(KERNELS_PER_HEAD, KERNEL_WEIGHT_G, KERNELS_PER_HEAD_SD, KERNEL_WEIGHT_G_SD)
    fields, images = [], []
    t0 = time.perf_counter()
    specs = field_specs(n_fields)
    total = sum(f.n_photos for f in specs)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc="held-out fields", unit="photo", file=sys.stderr)
    for f in specs:
        det, true, area = [], [], 0.0
        for img, n_true, n_labelled, a in field_photos(f, photo_px):
            n_det = len(detector.detect(img))
            det.append(n_det)
            true.append(n_true)
            area = a
            images.append({"field": f.index, "true_heads": n_true, "labelled_heads": n_labelled,
                           "detected": n_det})
            if bar is not None:
                bar.update(1)
        dens = [d / area for d in det]
        cal = fit_ratio(true[:n_quadrats], det[:n_quadrats], [str(i) for i in range(n_quadrats)])
        est = calibrated_field_yield(dens, agro, cal)
        lo, hi = est.yield_t_ha_ci95
        fields.append({
            "field": f.index, "seed": f.seed, "photos": f.n_photos, "true_heads_per_m2": round(f.heads_per_m2, 1),
            "spatial_cv": round(f.spatial_cv, 3), "raw_heads_per_m2": round(est.detected_heads_per_m2, 1),
            "raw_bias": round(est.detected_heads_per_m2 / f.heads_per_m2 - 1, 4),
            "ratio": round(cal.ratio, 4), "true_yield_t_ha": round(f.yield_t_ha, 3),
            "raw_yield_t_ha": round(est.raw_yield_t_ha, 3), "yield_t_ha": round(est.yield_t_ha, 3),
            "yield_error": round(est.yield_t_ha / f.yield_t_ha - 1, 4),
            "ci95_lo": round(lo, 3), "ci95_hi": round(hi, 3), "dof": round(est.dof, 1),
            "truth_in_ci95": bool(lo <= f.yield_t_ha <= hi),
        })
    if bar is not None:
        bar.close()
    return {"fields": fields, "images": images, "summary": summarise(fields, images),
            "settings": {"n_fields": n_fields, "photo_px": list(photo_px), "gsd_mm_px": GSD_MM_PX,
                         "n_quadrats": n_quadrats, "field_seeds": f"{FIELD_SEED0}..{FIELD_SEED0 + n_fields - 1}",
                         "kernels_per_head": f"{KERNELS_PER_HEAD:g} ± {KERNELS_PER_HEAD_SD:g}",
                         "kernel_weight_g": f"{KERNEL_WEIGHT_G:g} ± {KERNEL_WEIGHT_G_SD:g}",
                         "seconds": round(time.perf_counter() - t0, 1)}}


def summarise(fields: Sequence[dict], images: Sequence[dict]) -> dict:
    raw = np.array([f["raw_bias"] for f in fields])
    err = np.array([f["yield_error"] for f in fields])
    det = np.array([i["detected"] for i in images], float)
    true = np.array([i["true_heads"] for i in images], float)
    return {"fields": len(fields), "images": len(images),
            "raw_density_bias_mean": round(float(raw.mean()), 4),
            "raw_density_bias_min": round(float(raw.min()), 4), "raw_density_bias_max": round(float(raw.max()), 4),
            "image_mae_heads": round(float(np.abs(det - true).mean()), 2),
            "image_mean_true_heads": round(float(true.mean()), 1),
            "image_mae_rel": round(float(np.abs(det - true).mean() / true.mean()), 4),
            "image_bias_heads": round(float((det - true).mean()), 2),
            "calibrated_density_error_mean": round(float(np.mean([f["ratio"] * f["raw_heads_per_m2"]
                                                                  / f["true_heads_per_m2"] - 1 for f in fields])), 4),
            "calibrated_yield_error_mean": round(float(err.mean()), 4),
            "calibrated_yield_error_mean_abs": round(float(np.abs(err).mean()), 4),
            "raw_yield_error_mean": round(float(np.mean([f["raw_yield_t_ha"] / f["true_yield_t_ha"] - 1
                                                         for f in fields])), 4),
            "truth_in_ci95": int(sum(f["truth_in_ci95"] for f in fields))}


def write_figures(res: dict, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flightcore.plots import save_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    imgs = res["images"]
    fig, ax = plt.subplots(figsize=(6.5, 6))
    true = np.array([i["true_heads"] for i in imgs])
    det = np.array([i["detected"] for i in imgs])
    ax.scatter(true, det, c=[i["field"] for i in imgs], cmap="tab20", s=14, alpha=0.8)
    m = max(true.max(), det.max()) * 1.05
    ax.plot([0, m], [0, m], "k--", lw=1, label="detected = true")
    ax.set_xlabel("true heads in the photo's area")
    ax.set_ylabel("heads detected (raw, before calibration)")
    s = res["summary"]
    ax.set_title(f"{s['images']} photos of {s['fields']} held-out fields: MAE {s['image_mae_heads']:.1f} heads "
                 f"({100 * s['image_mae_rel']:.1f} %)", fontsize=10)
    ax.legend(loc="upper left")
    ax.set_aspect("equal")
    p1 = save_figure(fig, out_dir / "yield_pred_vs_true.png")

    fields = res["fields"]
    fig, ax = plt.subplots(figsize=(9, 4.8))
    x = np.arange(len(fields))
    rel = lambda v, f: 100 * (v / f["true_yield_t_ha"] - 1)  # noqa: E731
    lo = np.array([rel(f["ci95_lo"], f) for f in fields])
    hi = np.array([rel(f["ci95_hi"], f) for f in fields])
    mid = np.array([rel(f["yield_t_ha"], f) for f in fields])
    rawv = np.array([rel(f["raw_yield_t_ha"], f) for f in fields])
    inside = np.array([f["truth_in_ci95"] for f in fields])
    ax.errorbar(x[inside], mid[inside], yerr=[mid[inside] - lo[inside], hi[inside] - mid[inside]], fmt="o",
                color="tab:blue", capsize=3, label="calibrated, 95 % interval holds the truth")
    if (~inside).any():
        ax.errorbar(x[~inside], mid[~inside], yerr=[mid[~inside] - lo[~inside], hi[~inside] - mid[~inside]],
                    fmt="o", color="tab:red", capsize=3, label="interval misses the truth")
    ax.plot(x, rawv, "x", color="0.4", label="raw (uncalibrated)")
    ax.axhline(0, color="k", lw=1)
    ax.set_xticks(x)
    ax.set_xlabel("held-out field")
    ax.set_ylabel("yield error vs the field's truth (%)")
    ax.set_title(f"truth inside the 95 % interval in {s['truth_in_ci95']}/{s['fields']} fields; mean calibrated "
                 f"error {100 * s['calibrated_yield_error_mean']:+.1f} %", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    p2 = save_figure(fig, out_dir / "yield_interval_coverage.png")
    return [p1, p2]


def to_markdown(res: dict, figures_rel: str = "figures") -> str:
    from tabulate import tabulate

    s, st = res["summary"], res["settings"]
    summary_rows = [
        ("fields / photos", f"{s['fields']} / {s['images']}"),
        ("raw head-density bias, mean over fields", f"{100 * s['raw_density_bias_mean']:+.1f} %"),
        ("raw head-density bias, range", f"{100 * s['raw_density_bias_min']:+.1f} … {100 * s['raw_density_bias_max']:+.1f} %"),
        ("per-image MAE (heads)", f"{s['image_mae_heads']:.1f} of {s['image_mean_true_heads']:.0f} "
                                  f"({100 * s['image_mae_rel']:.1f} %)"),
        ("per-image bias (heads)", f"{s['image_bias_heads']:+.1f}"),
        ("raw yield error, mean", f"{100 * s['raw_yield_error_mean']:+.1f} %"),
        ("calibrated head-density error, mean", f"{100 * s['calibrated_density_error_mean']:+.1f} %"),
        ("calibrated yield error, mean (truth uses each field's drawn K, W)",
         f"{100 * s['calibrated_yield_error_mean']:+.1f} %"),
        ("calibrated yield error, mean absolute", f"{100 * s['calibrated_yield_error_mean_abs']:.1f} %"),
        ("truth inside the 95 % interval", f"{s['truth_in_ci95']} / {s['fields']}"),
    ]
    md = (f"Detector: `{st.get('detector', '?')}`. {st['n_fields']} fields (seeds {st['field_seeds']}), photos of "
          f"{st['photo_px'][0]} × {st['photo_px'][1]} px at {st['gsd_mm_px']} mm/px, {st['n_quadrats']} hand-counted "
          f"photos per field, kernels per head {st['kernels_per_head']}, kernel weight {st['kernel_weight_g']} g; "
          f"{st['seconds']:.0f} s.\n\n" + tabulate(summary_rows, headers=("measure", "value"), tablefmt="github")
          + "\n\n")
    cols = ("field", "photos", "true_heads_per_m2", "raw_heads_per_m2", "raw_bias", "ratio", "true_yield_t_ha",
            "raw_yield_t_ha", "yield_t_ha", "ci95_lo", "ci95_hi", "truth_in_ci95")
    md += tabulate([[f[c] for c in cols] for f in res["fields"]], headers=cols, tablefmt="github") + "\n\n"
    md += (f"![predicted vs true heads per photo]({figures_rel}/yield_pred_vs_true.png)\n\n"
           f"![interval coverage per field]({figures_rel}/yield_interval_coverage.png)\n")
    return md


def write_docs(path: Path, md: str) -> None:
    from survey.counting.evaluate import replace_between

    replace_between(path, BEGIN, END, f"<!-- written by `python -m survey.yield_validation` -->\n\n{md}\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m survey.yield_validation", description=__doc__.split("\n\n")[0])
    p.add_argument("--weights", help="default: the shipped detector (survey/models/)")
    p.add_argument("--backend", default="auto", choices=("auto", "torch", "onnx"))
    p.add_argument("--fields", type=int, default=20)
    p.add_argument("--photo-px", type=int, nargs=2, default=(800, 600), metavar=("W", "H"))
    p.add_argument("--quadrats", type=int, default=3, help="hand-counted photos per field")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--write-docs", metavar="FILE.md")
    p.add_argument("--figures", metavar="DIR", help="write the PNG figures here (default: beside --write-docs)")
    p.add_argument("--from-json", metavar="FILE", help="re-render saved results")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    if a.from_json:
        res = json.loads(Path(a.from_json).read_text())
        res["summary"] = summarise(res["fields"], res["images"])
    else:
        from survey.counting.factory import build_detector

        det = build_detector("yolo", a.weights, backend=a.backend)
        res = validate(det, a.fields, tuple(a.photo_px), a.quadrats, progress=not a.no_progress)
        base: Any = getattr(det, "detector", det)  # the YOLO detector, inside its tiling if any
        res["settings"]["detector"] = (f"{Path(a.weights).name if a.weights else 'shipped'} via "
                                       f"{type(base).__name__}, conf {base.conf}")
    fig_dir = Path(a.figures) if a.figures else (Path(a.write_docs).parent / "figures" if a.write_docs else None)
    if fig_dir is not None:
        write_figures(res, fig_dir)
    md = to_markdown(res)
    print(md)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    if a.write_docs:
        write_docs(Path(a.write_docs), md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
