"""Validation of counting, calibration and the yield interval on held-out synthetic fields.

    python -m tools.reports.yield_validation [--fields 20] [--json docs/yield_validation.json] \
        [--write-docs docs/yield.md] [--figures docs/figures]
    python -m tools.reports.yield_validation --from-json docs/yield_validation.json --write-docs docs/yield.md
    python -m tools.reports.yield_validation --fields 20 --first-field 20 --json more.json   # further fields
    python -m tools.reports.yield_validation --from-json docs/yield_validation.json --supplementary more.json ...

Each field is what a survey of one farm would give, drawn from seeds (``FIELD_SEED0 + k``) and a
generator setting (`randomized_spec` drawn once per field from the field's own seed, GSD fixed at
the HERO9's 1.7 mm/px at 4 m) that training never used (training: image seeds 0..1999; threshold
choice: 700,000 on; the demo: 30,000 on):

* a true mean density D (200–650 heads/m²) and a spatial spread (CV 8–25 %, log-normal);
* 9–30 photos, each a sample of ``photo_px`` whose true density is D × spread, heads Poisson;
* the field's true kernels per head K and kernel weight W drawn from the regional 28 ± 2 and
  0.034 ± 0.002 g;
* the first ``n_quadrats`` photos hand-counted (every head in the photo's ground area), and, as
  the thesis takes K and W from the field, 10 heads threshed from each quadrat (kernels counted)
  and 8 lots of 100 of their kernels weighed (`sampled_agronomy`, its own random stream).

Detection is the slow part and is saved per photo (``images`` in the JSON); the estimates are
recomputed from those counts (`with_analysis`), so ``--from-json`` re-analyses a run exactly.
Per field and for each agronomy protocol — K and W measured on the field's samples (value ± its
standard error) or the regional value ± sd with nothing measured — the raw density and its bias
against D, the calibrated yield against D × K × W, and whether the 95 % interval holds it. Per
image: detected against true heads (MAE). ``--write-docs`` replaces the text between
``<!-- validation:begin -->`` and ``<!-- validation:end -->``; ``--figures`` writes the two PNGs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tools.templates import render

if TYPE_CHECKING:
    from survey.counting.detector import Detector
    from survey.yield_model import Agronomy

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


def field_specs(n_fields: int, seed0: int = FIELD_SEED0, first: int = 0) -> list[FieldSpec]:
    out = []
    for k in range(first, first + n_fields):
        rng = np.random.default_rng(seed0 + k)
        out.append(
            FieldSpec(
                k,
                seed0 + k,
                float(rng.uniform(200, 650)),
                float(rng.uniform(0.08, 0.25)),
                int(rng.integers(9, 31)),
                float(rng.normal(KERNELS_PER_HEAD, KERNELS_PER_HEAD_SD)),
                float(rng.normal(KERNEL_WEIGHT_G, KERNEL_WEIGHT_G_SD)),
            )
        )
    return out


def field_photos(field: FieldSpec, photo_px: tuple[int, int]) -> Iterator[tuple[np.ndarray, int, int, float]]:
    """(image, true heads in its area, labelled heads, area m²) for each photo of a field."""
    from survey.synthetic.canopy import generate_canopy, randomized_spec

    rng = np.random.default_rng([field.seed, 1])
    base = randomized_spec(rng, photo_px[0], photo_px[1], gsd_mm_px=GSD_MM_PX)
    sigma = math.sqrt(math.log(1 + field.spatial_cv**2))
    for _ in range(field.n_photos):
        d = field.heads_per_m2 * float(rng.lognormal(-(sigma**2) / 2, sigma))
        # the same field on each photo, with the sun moving a little and the light changing
        spec = dataclasses.replace(
            base,
            heads_per_m2=min(d, 1400.0),
            sun_azimuth_deg=(base.sun_azimuth_deg + rng.uniform(-10, 10)) % 360,
        )
        c = generate_canopy(spec, seed=int(rng.integers(2**31)))
        yield c.image_rgb, len(c.heads), c.count, c.area_m2


# How the field team measures the agronomy, as the thesis does (its case study threshes heads and
# weighs 150 kernels): 10 heads threshed from each hand-counted quadrat and their kernels counted;
# those kernels weighed in replicate lots of 100, as thousand-kernel weight is measured. The
# spreads are assumptions of the generator, not fitted to anything: kernels per head vary between
# heads of one field by a CV of about 20 %, single kernels' weights by about 25 %.
HEADS_THRESHED_PER_QUADRAT = 10
KERNEL_LOTS, KERNELS_PER_LOT = 8, 100
KERNELS_PER_HEAD_CV_BETWEEN_HEADS = 0.20
KERNEL_WEIGHT_CV_BETWEEN_KERNELS = 0.25
PROTOCOLS = ("field", "regional")


def sampled_agronomy(field: FieldSpec, n_quadrats: int) -> Agronomy:
    """The agronomy a field team measures on this field's own ground samples (its own random stream,
    so the photos are the same whatever is measured)."""
    from survey.yield_model import Agronomy

    rng = np.random.default_rng([field.seed, 2])
    k = field.kernels_per_head
    heads = np.maximum(
        0.0,
        np.rint(
            rng.normal(k, KERNELS_PER_HEAD_CV_BETWEEN_HEADS * k, HEADS_THRESHED_PER_QUADRAT * n_quadrats)
        ),
    )
    # a lot is the sum of KERNELS_PER_LOT independent kernel weights (normal by the central limit theorem)
    w = field.kernel_weight_g
    lots = rng.normal(
        KERNELS_PER_LOT * w, KERNEL_WEIGHT_CV_BETWEEN_KERNELS * w * math.sqrt(KERNELS_PER_LOT), KERNEL_LOTS
    )
    return Agronomy.from_samples(heads.tolist(), lots.tolist(), KERNELS_PER_LOT)


def regional_agronomy() -> Agronomy:
    """The regional value ± sd each field's truth is drawn from, with no measurement on the field."""
    from survey.yield_model import Agronomy

    return Agronomy(KERNELS_PER_HEAD, KERNEL_WEIGHT_G, KERNELS_PER_HEAD_SD, KERNEL_WEIGHT_G_SD)


def estimate_field(
    field: FieldSpec,
    detected: Sequence[int],
    true: Sequence[int],
    area_m2: float,
    n_quadrats: int,
    protocol: str,
) -> dict[str, Any]:
    """One field's raw and calibrated estimate against its truth, with the agronomy of ``protocol``."""
    from survey.calibration import fit_ratio
    from survey.yield_model import calibrated_field_yield

    if protocol not in PROTOCOLS:
        raise ValueError(f"agronomy protocol {protocol!r}: one of {PROTOCOLS}")
    if len(detected) != field.n_photos or len(true) != field.n_photos:
        raise ValueError(f"field {field.index}: {len(detected)} photos saved, the field has {field.n_photos}")
    agro = sampled_agronomy(field, n_quadrats) if protocol == "field" else regional_agronomy()
    cal = fit_ratio(list(true[:n_quadrats]), list(detected[:n_quadrats]), [str(i) for i in range(n_quadrats)])
    est = calibrated_field_yield([d / area_m2 for d in detected], agro, cal)
    lo, hi = est.yield_t_ha_ci95
    return {
        "field": field.index,
        "seed": field.seed,
        "photos": field.n_photos,
        "true_heads_per_m2": round(field.heads_per_m2, 1),
        "spatial_cv": round(field.spatial_cv, 3),
        "raw_heads_per_m2": round(est.detected_heads_per_m2, 1),
        "raw_bias": round(est.detected_heads_per_m2 / field.heads_per_m2 - 1, 4),
        "ratio": round(cal.ratio, 4),
        "calibrated_density_error": round(est.heads_per_m2 / field.heads_per_m2 - 1, 4),
        "true_kernels_per_head": round(field.kernels_per_head, 2),
        "kernels_per_head": round(agro.kernels_per_head, 2),
        "true_kernel_weight_g": round(field.kernel_weight_g, 5),
        "kernel_weight_g": round(agro.kernel_weight_g, 5),
        "agronomy_error": round(
            agro.kernels_per_head * agro.kernel_weight_g / (field.kernels_per_head * field.kernel_weight_g)
            - 1,
            4,
        ),
        "true_yield_t_ha": round(field.yield_t_ha, 3),
        "raw_yield_t_ha": round(est.raw_yield_t_ha, 3),
        "yield_t_ha": round(est.yield_t_ha, 3),
        "yield_error": round(est.yield_t_ha / field.yield_t_ha - 1, 4),
        "ci95_lo": round(lo, 3),
        "ci95_hi": round(hi, 3),
        "dof": round(est.dof, 1),
        "truth_in_ci95": bool(lo <= field.yield_t_ha <= hi),
    }


def photo_area_m2(settings: dict[str, Any]) -> float:
    """The ground area of one photo of a run (the photos of a run all have the same size and GSD)."""
    w, h = settings["photo_px"]
    return float(w) * float(h) * (float(settings["gsd_mm_px"]) / 1000.0) ** 2


def analyse(images: Sequence[dict[str, Any]], n_quadrats: int, area_m2: float) -> dict[str, Any]:
    """Every field's estimate under both agronomy protocols, from the saved per-photo counts (so a
    saved run is re-analysed exactly, without detecting again)."""
    by_field: dict[int, list[dict[str, Any]]] = {}
    for im in images:
        by_field.setdefault(int(im["field"]), []).append(im)
    out: dict[str, list[dict[str, Any]]] = {p: [] for p in PROTOCOLS}
    for k in sorted(by_field):
        (f,) = field_specs(1, first=k)
        ims = by_field[k]
        det, true = [int(im["detected"]) for im in ims], [int(im["true_heads"]) for im in ims]
        for p in PROTOCOLS:
            out[p].append(estimate_field(f, det, true, area_m2, n_quadrats, p))
    return out


def validate(
    detector: Detector,
    n_fields: int,
    photo_px: tuple[int, int],
    n_quadrats: int,
    progress: bool = True,
    first_field: int = 0,
    checkpoint: Path | None = None,
    detector_label: str = "?",
) -> dict[str, Any]:
    """Detect on every photo of the fields; the per-photo counts and the run's settings.

    ``checkpoint``: after each field, the fields done so far are saved there (a run stopped early
    keeps its whole fields, which `load_run` reads like a finished one)."""
    images: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    specs = field_specs(n_fields, first=first_field)
    total = sum(f.n_photos for f in specs)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc="held-out fields", unit="photo", file=sys.stderr)
    for f in specs:
        for img, n_true, n_labelled, _area_m2 in field_photos(f, photo_px):
            images.append(
                {
                    "field": f.index,
                    "true_heads": n_true,
                    "labelled_heads": n_labelled,
                    "detected": len(detector.detect(img)),
                }
            )
            if bar is not None:
                bar.update(1)
        if checkpoint is not None:
            done = f.index - first_field + 1
            checkpoint.write_text(
                json.dumps(
                    _run(images, done, photo_px, n_quadrats, first_field, t0, detector_label), indent=1
                )
                + "\n"
            )
    if bar is not None:
        bar.close()
    return _run(images, n_fields, photo_px, n_quadrats, first_field, t0, detector_label)


def _run(
    images: list[dict[str, Any]],
    n_fields: int,
    photo_px: tuple[int, int],
    n_quadrats: int,
    first_field: int,
    t0: float,
    detector_label: str,
) -> dict[str, Any]:
    return {
        "images": images,
        "settings": {
            "n_fields": n_fields,
            "photo_px": list(photo_px),
            "gsd_mm_px": GSD_MM_PX,
            "n_quadrats": n_quadrats,
            "field_seeds": f"{FIELD_SEED0 + first_field}..{FIELD_SEED0 + first_field + n_fields - 1}",
            "kernels_per_head": f"{KERNELS_PER_HEAD:g} ± {KERNELS_PER_HEAD_SD:g}",
            "kernel_weight_g": f"{KERNEL_WEIGHT_G:g} ± {KERNEL_WEIGHT_G_SD:g}",
            "seconds": round(time.perf_counter() - t0, 1),
            "detector": detector_label,
        },
    }


def with_analysis(res: dict[str, Any]) -> dict[str, Any]:
    """``res`` (per-photo counts and settings) with the fields and summaries of both protocols."""
    st = res["settings"]
    est = analyse(res["images"], int(st["n_quadrats"]), photo_area_m2(st))
    return {
        **res,
        "fields": est["field"],
        "fields_regional": est["regional"],
        "summary": summarise(est["field"], res["images"]),
        "summary_regional": summarise(est["regional"], res["images"]),
    }


def summarise(fields: Sequence[dict[str, Any]], images: Sequence[dict[str, Any]]) -> dict[str, Any]:
    raw = np.array([f["raw_bias"] for f in fields])
    err = np.array([f["yield_error"] for f in fields])
    dens = np.array([f["calibrated_density_error"] for f in fields])
    agro = np.array([f["agronomy_error"] for f in fields])
    det = np.array([i["detected"] for i in images], float)
    true = np.array([i["true_heads"] for i in images], float)
    n = len(fields)

    def se(x: np.ndarray) -> float:
        return float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else float("nan")

    return {
        "fields": n,
        "images": len(images),
        "raw_density_bias_mean": round(float(raw.mean()), 4),
        "raw_density_bias_min": round(float(raw.min()), 4),
        "raw_density_bias_max": round(float(raw.max()), 4),
        "image_mae_heads": round(float(np.abs(det - true).mean()), 2),
        "image_mean_true_heads": round(float(true.mean()), 1),
        "image_mae_rel": round(float(np.abs(det - true).mean() / true.mean()), 4),
        "image_bias_heads": round(float((det - true).mean()), 2),
        "calibrated_density_error_mean": round(float(dens.mean()), 4),
        "calibrated_density_error_se": round(se(dens), 4),
        "agronomy_error_mean": round(float(agro.mean()), 4),
        "agronomy_error_se": round(se(agro), 4),
        "calibrated_yield_error_mean": round(float(err.mean()), 4),
        "calibrated_yield_error_se": round(se(err), 4),
        "calibrated_yield_error_pooled": round(
            float(sum(f["yield_t_ha"] for f in fields) / sum(f["true_yield_t_ha"] for f in fields) - 1), 4
        ),
        "calibrated_yield_error_mean_abs": round(float(np.abs(err).mean()), 4),
        "calibrated_yield_error_max_abs": round(float(np.abs(err).max()), 4),
        "raw_yield_error_mean": round(
            float(np.mean([f["raw_yield_t_ha"] / f["true_yield_t_ha"] - 1 for f in fields])), 4
        ),
        "truth_in_ci95": int(sum(f["truth_in_ci95"] for f in fields)),
        "n": n,
    }


def write_figures(res: dict[str, Any], out_dir: Path) -> list[Path]:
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
    ax.set_title(
        f"{s['images']} photos of {s['fields']} held-out fields: MAE {s['image_mae_heads']:.1f} heads "
        f"({100 * s['image_mae_rel']:.1f} %)",
        fontsize=10,
    )
    ax.legend(loc="upper left")
    ax.set_aspect("equal")
    p1 = save_figure(fig, out_dir / "yield_pred_vs_true.png")

    fields = res["fields"]
    fig, ax = plt.subplots(figsize=(9, 4.8))
    x = np.arange(len(fields))

    def rel(v: float, f: dict[str, Any]) -> float:
        return 100.0 * (v / float(f["true_yield_t_ha"]) - 1.0)

    lo = np.array([rel(f["ci95_lo"], f) for f in fields])
    hi = np.array([rel(f["ci95_hi"], f) for f in fields])
    mid = np.array([rel(f["yield_t_ha"], f) for f in fields])
    rawv = np.array([rel(f["raw_yield_t_ha"], f) for f in fields])
    inside = np.array([f["truth_in_ci95"] for f in fields])
    ax.errorbar(
        x[inside],
        mid[inside],
        yerr=[mid[inside] - lo[inside], hi[inside] - mid[inside]],
        fmt="o",
        color="tab:blue",
        capsize=3,
        label="calibrated, 95 % interval holds the truth",
    )
    if (~inside).any():
        ax.errorbar(
            x[~inside],
            mid[~inside],
            yerr=[mid[~inside] - lo[~inside], hi[~inside] - mid[~inside]],
            fmt="o",
            color="tab:red",
            capsize=3,
            label="interval misses the truth",
        )
    ax.plot(x, rawv, "x", color="0.4", label="raw (uncalibrated)")
    regional = [rel(f["yield_t_ha"], f) for f in res["fields_regional"]]
    ax.plot(
        x, regional, "d", color="tab:orange", ms=4, label="calibrated, regional K and W instead of measured"
    )
    ax.axhline(0, color="k", lw=1)
    ax.set_xticks(x)
    ax.set_xlabel("held-out field")
    ax.set_ylabel("yield error vs the field's truth (%)\n(K and W measured on the field's samples)")
    ax.set_title(
        f"truth inside the 95 % interval in {s['truth_in_ci95']}/{s['fields']} fields; mean calibrated "
        f"error {100 * s['calibrated_yield_error_mean']:+.1f} %",
        fontsize=10,
    )
    ax.legend(fontsize=8, loc="best")
    p2 = save_figure(fig, out_dir / "yield_interval_coverage.png")
    return [p1, p2]


def _pct(v: float) -> str:
    return f"{100 * v:+.1f} %"


def _summary_rows(s: dict[str, Any], r: dict[str, Any]) -> list[tuple[str, str, str]]:
    """Rows of (measure, field-measured agronomy, regional agronomy)."""

    def both(key: str) -> tuple[str, str]:
        return _pct(s[key]), _pct(r[key])

    def pm(key: str) -> tuple[str, str]:
        a, b = (f"{_pct(x[key + '_mean'])} ± {100 * x[key + '_se']:.1f}" for x in (s, r))
        return a, b

    def each(fmt: Callable[[dict[str, Any]], str]) -> tuple[str, str]:
        return fmt(s), fmt(r)

    def same(v: str) -> tuple[str, str]:
        return v, v

    return [
        ("fields / photos", *same(f"{s['fields']} / {s['images']}")),
        ("raw head-density bias, mean over fields", *same(_pct(s["raw_density_bias_mean"]))),
        (
            "raw head-density bias, range",
            *same(f"{_pct(s['raw_density_bias_min'])} … {_pct(s['raw_density_bias_max'])}"),
        ),
        (
            "per-image MAE (heads)",
            *same(
                f"{s['image_mae_heads']:.1f} of {s['image_mean_true_heads']:.0f} "
                f"({100 * s['image_mae_rel']:.1f} %)"
            ),
        ),
        ("per-image bias (heads)", *same(f"{s['image_bias_heads']:+.1f}")),
        (
            "calibrated head-density error, mean ± SE",
            *same(
                f"{_pct(s['calibrated_density_error_mean'])} ± {100 * s['calibrated_density_error_se']:.1f}"
            ),
        ),
        ("error of the agronomy (K·W given / true), mean ± SE", *pm("agronomy_error")),
        ("raw yield error, mean", *both("raw_yield_error_mean")),
        ("**calibrated yield error, mean ± SE**", *pm("calibrated_yield_error")),
        ("calibrated yield error, pooled (Σ estimate / Σ truth)", *both("calibrated_yield_error_pooled")),
        (
            "calibrated yield error, mean absolute / largest",
            *each(
                lambda x: (
                    f"{100 * x['calibrated_yield_error_mean_abs']:.1f} % / "
                    f"{100 * x['calibrated_yield_error_max_abs']:.1f} %"
                )
            ),
        ),
        ("**truth inside the 95 % interval**", *each(lambda x: f"{x['truth_in_ci95']} / {x['fields']}")),
    ]


def regional_agronomy_expected_error(n_fields: int = 10_000, seed0: int = 5_000_000) -> float:
    """Mean over many fields (drawn as the held-out ones are; no photos needed) of the error of the
    regional K·W against the field's: not 0, because the mean of 1/(K W) exceeds 1/(E[K] E[W])
    (Jensen; about CV²(K) + CV²(W) = +0.9 %)."""
    a = np.array(
        [
            KERNELS_PER_HEAD * KERNEL_WEIGHT_G / (f.kernels_per_head * f.kernel_weight_g)
            for f in field_specs(n_fields, seed0=seed0)
        ]
    )
    return float(a.mean()) - 1.0


def regional_note(res: dict[str, Any]) -> str:
    """Why the regional column's mean error is what it is, from the fields' drawn K and W."""
    reg = res["fields_regional"]
    k = np.array([f["true_kernels_per_head"] for f in reg])
    w = np.array([f["true_kernel_weight_g"] for f in reg])
    n = len(reg)
    z_k = (k.mean() - KERNELS_PER_HEAD) / (KERNELS_PER_HEAD_SD / math.sqrt(n))
    z_w = (w.mean() - KERNEL_WEIGHT_G) / (KERNEL_WEIGHT_G_SD / math.sqrt(n))
    r = res["summary_regional"]
    # the template is one paragraph and ends with a newline; the caller spaces the paragraphs
    return render(
        "yield_regional_note.md",
        expected_error=_pct(regional_agronomy_expected_error()),
        n_fields=n,
        agronomy_error=_pct(r["agronomy_error_mean"]),
        k_mean=k.mean(),
        z_k=z_k,
        kernels_per_head=KERNELS_PER_HEAD,
        w_mean=w.mean(),
        z_w=z_w,
        kernel_weight_g=KERNEL_WEIGHT_G,
        spread_pct=100
        * math.hypot(KERNELS_PER_HEAD_SD / KERNELS_PER_HEAD, KERNEL_WEIGHT_G_SD / KERNEL_WEIGHT_G),
        se_pct=100 * r["calibrated_yield_error_se"],
    ).rstrip("\n")


def to_markdown(
    res: dict[str, Any], figures_rel: str = "figures", supplementary: dict[str, Any] | None = None
) -> str:
    from tabulate import tabulate

    s, st = res["summary"], res["settings"]
    heads = (
        "measure",
        "K, W measured on the field's samples",
        f"regional K {st['kernels_per_head']}, W {st['kernel_weight_g']} g",
    )
    supplementary_md = ""
    if supplementary is not None:
        a, b = supplementary["summary"], supplementary["summary_regional"]
        supplementary_md = (
            render(
                "yield_validation_supplementary.md",
                fields=a["fields"],
                field_seeds=supplementary["settings"]["field_seeds"],
                images=a["images"],
                summary_table=tabulate(_summary_rows(a, b), headers=heads, tablefmt="github"),
            )
            + "\n"
        )
    cols = (
        "field",
        "photos",
        "true_heads_per_m2",
        "raw_heads_per_m2",
        "raw_bias",
        "ratio",
        "kernels_per_head",
        "true_kernels_per_head",
        "kernel_weight_g",
        "true_kernel_weight_g",
        "true_yield_t_ha",
        "yield_t_ha",
        "ci95_lo",
        "ci95_hi",
        "truth_in_ci95",
    )
    reg = {f["field"]: f for f in res["fields_regional"]}
    rows = [
        [f[c] for c in cols] + [reg[f["field"]]["yield_t_ha"], reg[f["field"]]["truth_in_ci95"]]
        for f in res["fields"]
    ]
    return render(
        "yield_validation.md",
        detector=st.get("detector", "?"),
        n_fields=st["n_fields"],
        field_seeds=st["field_seeds"],
        photo_w=st["photo_px"][0],
        photo_h=st["photo_px"][1],
        gsd_mm_px=st["gsd_mm_px"],
        n_quadrats=st["n_quadrats"],
        kernels_per_head=st["kernels_per_head"],
        kernel_weight_g=st["kernel_weight_g"],
        heads_threshed=HEADS_THRESHED_PER_QUADRAT * st["n_quadrats"],
        heads_per_quadrat=HEADS_THRESHED_PER_QUADRAT,
        kernel_lots=KERNEL_LOTS,
        kernels_per_lot=KERNELS_PER_LOT,
        seconds=st["seconds"],
        summary_table=tabulate(_summary_rows(s, res["summary_regional"]), headers=heads, tablefmt="github"),
        supplementary=supplementary_md,
        regional_note=regional_note(res),
        field_table=tabulate(
            rows, headers=cols + ("regional_yield_t_ha", "regional_in_ci95"), tablefmt="github"
        ),
        figures_rel=figures_rel,
    )


def write_docs(path: Path, md: str) -> None:
    from tools.reports.count_evaluate import replace_between

    replace_between(
        path, BEGIN, END, f"<!-- written by `python -m tools.reports.yield_validation` -->\n\n{md}\n"
    )


def load_run(path: Path) -> dict[str, Any]:
    """A saved run, re-analysed from its per-photo counts (the analysis is never read back)."""
    try:
        raw = json.loads(path.read_text())
        res = {"images": raw["images"], "settings": raw["settings"]}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SystemExit(
            f"python -m tools.reports.yield_validation: {path}: not a saved run ({exc})"
        ) from None
    return with_analysis(res)


def merge_runs(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One run from several of disjoint fields with the same photo size, GSD and quadrats."""
    keys = ("photo_px", "gsd_mm_px", "n_quadrats", "kernels_per_head", "kernel_weight_g", "detector")
    first = runs[0]["settings"]
    seen: set[int] = set()
    for r in runs:
        if any(r["settings"].get(k) != first.get(k) for k in keys):
            raise SystemExit(
                f"python -m tools.reports.yield_validation: runs differ in {keys}: cannot be pooled"
            )
        fields = {int(i["field"]) for i in r["images"]}
        if fields & seen:
            raise SystemExit(
                f"python -m tools.reports.yield_validation: fields {sorted(fields & seen)} are in two runs"
            )
        seen |= fields
    settings = {
        **first,
        "n_fields": len(seen),
        "field_seeds": ", ".join(r["settings"]["field_seeds"] for r in runs[1:]),
        "seconds": sum(float(r["settings"]["seconds"]) for r in runs),
    }
    return with_analysis({"images": [i for r in runs for i in r["images"]], "settings": settings})


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m tools.reports.yield_validation", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--weights", help="default: the shipped detector (survey/models/)")
    p.add_argument("--backend", default="auto", choices=("auto", "torch", "onnx"))
    p.add_argument("--fields", type=int, default=20)
    p.add_argument(
        "--first-field", type=int, default=0, help="index of the first field (seed 900,000 + index)"
    )
    p.add_argument("--photo-px", type=int, nargs=2, default=(800, 600), metavar=("W", "H"))
    p.add_argument("--quadrats", type=int, default=3, help="hand-counted photos per field")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--write-docs", metavar="FILE.md")
    p.add_argument(
        "--figures", metavar="DIR", help="write the PNG figures here (default: beside --write-docs)"
    )
    p.add_argument(
        "--from-json", metavar="FILE", help="re-analyse a saved run's per-photo counts (no detection)"
    )
    p.add_argument(
        "--supplementary",
        metavar="FILE",
        nargs="+",
        default=(),
        help="saved runs of further fields (--first-field 20 ...) summarised together with this one",
    )
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    if a.from_json:
        res = load_run(Path(a.from_json))
    else:
        from survey.counting.factory import build_detector

        det = build_detector("yolo", a.weights, backend=a.backend)
        base: Any = getattr(det, "detector", det)  # the YOLO detector, inside its tiling if any
        label = (
            f"{Path(a.weights).name if a.weights else 'shipped'} via {type(base).__name__}, "
            f"conf {getattr(base, 'conf', '?')}"
        )
        res = validate(
            det,
            a.fields,
            tuple(a.photo_px),
            a.quadrats,
            progress=not a.no_progress,
            first_field=a.first_field,
            checkpoint=Path(a.json) if a.json else None,
            detector_label=label,
        )
        res = with_analysis(res)
    supplementary = (
        merge_runs([res] + [load_run(Path(f)) for f in a.supplementary]) if a.supplementary else None
    )
    fig_dir = (
        Path(a.figures) if a.figures else (Path(a.write_docs).parent / "figures" if a.write_docs else None)
    )
    if fig_dir is not None:
        write_figures(res, fig_dir)
    md = to_markdown(res, supplementary=supplementary)
    print(md)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    if a.write_docs:
        write_docs(Path(a.write_docs), md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
