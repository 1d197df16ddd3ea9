"""Kernels per head and kernel weight measured on the field's own samples (`Agronomy.from_samples`),
their degrees of freedom in the interval, and the held-out validation's two agronomy protocols.

The reference values are computed independently here (`statistics`, a Monte Carlo of the field
team's sampling), not with the estimator's algebra.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from survey.calibration import fit_ratio
from survey.yield_model import Agronomy, YieldInputError, calibrated_field_yield
from tools.reports import yield_validation as yv


def test_from_samples_is_the_sample_mean_and_its_standard_error() -> None:
    heads = [31, 25, 28, 22, 30, 27, 33, 24]
    lots = [3.41, 3.35, 3.52, 3.38]  # grams per 100 kernels
    a = Agronomy.from_samples(heads, lots, 100)
    assert a.kernels_per_head == pytest.approx(statistics.mean(heads))
    assert a.kernels_per_head_sd == pytest.approx(statistics.stdev(heads) / math.sqrt(len(heads)))
    assert a.kernel_weight_g == pytest.approx(statistics.mean(lots) / 100)
    assert a.kernel_weight_g_sd == pytest.approx(statistics.stdev(lots) / 100 / math.sqrt(len(lots)))
    assert (a.kernels_per_head_dof, a.kernel_weight_g_dof) == (7.0, 3.0)


@pytest.mark.parametrize(
    "heads,lots,per_lot,match",
    [
        ([28], [3.4, 3.5], 100, "at least 2"),
        ([28, 30], [3.4], 100, "at least 2"),
        ([28, 30], [3.4, 3.5], 0, "kernels_per_lot"),
        ([28, 30], [3.4, 3.5], 2.5, "kernels_per_lot"),
        ([28, -1], [3.4, 3.5], 100, ">= 0"),
        ([28, 30], [3.4, 0.0], 100, "> 0"),
        ([0, 0], [3.4, 3.5], 100, "no kernels"),
    ],
)
def test_from_samples_refuses_bad_samples(
    heads: list[float], lots: list[float], per_lot: int, match: str
) -> None:
    with pytest.raises(YieldInputError, match=match):
        Agronomy.from_samples(heads, lots, per_lot)


def test_agronomy_dof_must_be_at_least_one() -> None:
    with pytest.raises(YieldInputError, match="kernels_per_head_dof"):
        Agronomy(28, 0.034, 1.0, 0.001, kernels_per_head_dof=0.5)
    with pytest.raises(YieldInputError, match="kernel_weight_g_dof"):
        Agronomy(28, 0.034, 1.0, 0.001, kernel_weight_g_dof=float("nan"))


def test_measured_agronomy_enters_welch_satterthwaite() -> None:
    dens = [400.0, 430.0, 370.0, 410.0, 395.0]
    known = calibrated_field_yield(dens, Agronomy(28, 0.034, 1.4, 0.0006))
    measured = calibrated_field_yield(dens, Agronomy(28, 0.034, 1.4, 0.0006, 9.0, 3.0))
    assert measured.yield_t_ha == known.yield_t_ha and measured.yield_t_ha_se == known.yield_t_ha_se
    m = statistics.mean(dens)
    cv_d2 = statistics.variance(dens) / len(dens) / m**2
    cv_k2, cv_w2 = (1.4 / 28) ** 2, (0.0006 / 0.034) ** 2
    total = cv_d2 + cv_k2 + cv_w2
    assert known.dof == pytest.approx(total**2 / (cv_d2**2 / 4))
    assert measured.dof == pytest.approx(total**2 / (cv_d2**2 / 4 + cv_k2**2 / 9 + cv_w2**2 / 3))
    assert measured.yield_t_ha_ci95[1] > known.yield_t_ha_ci95[1]  # fewer dof, wider interval


def _team_measures(
    rng: np.random.Generator, k: float, w: float, n_heads: int = 30, lots: int = 8
) -> Agronomy:
    """A field team threshes n_heads heads and weighs lots of 100 kernels, each kernel drawn on its own."""
    heads = np.maximum(0, np.rint(rng.normal(k, 0.2 * k, n_heads)))
    lot_g = [float(rng.gamma(16.0, w / 16.0, 100).sum()) for _ in range(lots)]  # kernel CV 25 %
    return Agronomy.from_samples(heads.tolist(), lot_g, 100)


def test_interval_with_measured_agronomy_matches_monte_carlo() -> None:
    rng = np.random.default_rng(2026)
    area, d_field, cv = 1.4, 450.0, 0.15
    sigma = math.sqrt(math.log(1 + cv**2))
    rel, cover = [], []
    for _ in range(1500):
        k, w = rng.normal(28, 2), rng.normal(0.034, 0.002)
        true_n = rng.poisson(d_field * rng.lognormal(-(sigma**2) / 2, sigma, 15) * area)
        detected = rng.binomial(true_n, 0.85) + rng.poisson(0.03 * true_n)
        est = calibrated_field_yield(
            (detected / area).tolist(),
            _team_measures(rng, k, w),
            fit_ratio(true_n[:3].tolist(), detected[:3].tolist()),
        )
        truth = d_field * k * w / 100
        rel.append(est.yield_t_ha / truth - 1)
        lo, hi = est.yield_t_ha_ci95
        cover.append(lo <= truth <= hi)
    # measured per field, the agronomy adds no bias of its own (Jensen's term is ~0.1 % here)
    assert abs(np.mean(rel)) < 3 * np.std(rel) / math.sqrt(len(rel)) + 0.002
    assert 0.93 <= np.mean(cover) <= 0.985


def test_validation_sampling_of_the_agronomy_is_unbiased_with_honest_se() -> None:
    errs, cvs = [], []
    for f in yv.field_specs(600, seed0=123_000):
        a = yv.sampled_agronomy(f, 3)
        errs.append(a.kernels_per_head * a.kernel_weight_g / (f.kernels_per_head * f.kernel_weight_g) - 1)
        cvs.append(
            math.hypot(a.kernels_per_head_sd / a.kernels_per_head, a.kernel_weight_g_sd / a.kernel_weight_g)
        )
    errs_a = np.asarray(errs)
    assert abs(errs_a.mean()) < 3 * errs_a.std() / math.sqrt(len(errs_a)) + 0.001
    assert np.sqrt(np.mean(np.square(cvs))) == pytest.approx(errs_a.std(), rel=0.12)
    # the regional value the truth is drawn from is ~9 % off a single field's K·W, the samples ~4 %
    assert math.hypot(2 / 28, 0.002 / 0.034) > 2 * errs_a.std()


def _fake_run(fields: range, detect: Callable[[int], int] = lambda n: n) -> dict[str, Any]:
    images = []
    for f in yv.field_specs(len(fields), first=fields.start):
        rng = np.random.default_rng(f.seed)
        for _ in range(f.n_photos):
            n = int(rng.poisson(f.heads_per_m2 * 1.387))
            images.append({"field": f.index, "true_heads": n, "labelled_heads": n, "detected": detect(n)})
    st = {
        "n_fields": len(fields),
        "photo_px": [800, 600],
        "gsd_mm_px": yv.GSD_MM_PX,
        "n_quadrats": 3,
        "field_seeds": f"{fields.start}..",
        "kernels_per_head": "28 ± 2",
        "kernel_weight_g": "0.034 ± 0.002",
        "seconds": 1.0,
        "detector": "fake",
    }
    return {"images": images, "settings": st}


def test_analysis_of_a_perfect_detector_leaves_only_the_agronomy() -> None:
    res = yv.with_analysis(_fake_run(range(6)))
    area = yv.photo_area_m2(res["settings"])
    for fm, fr in zip(res["fields"], res["fields_regional"]):
        assert fm["ratio"] == 1.0 and fr["ratio"] == 1.0
        # the two protocols differ only in K and W
        assert fm["calibrated_density_error"] == fr["calibrated_density_error"]
        assert (1 + fm["yield_error"]) == pytest.approx(
            (1 + fm["calibrated_density_error"]) * (1 + fm["agronomy_error"]), abs=2e-4
        )
        assert fr["kernels_per_head"] == 28.0
    assert area == pytest.approx(800 * 600 * 1.7e-3**2)
    md = yv.to_markdown(res)
    assert "K, W measured on the field's samples" in md and "truth inside the 95 % interval" in md


def test_saved_runs_reload_and_pool(tmp_path: Path) -> None:
    a, b = _fake_run(range(3), lambda n: int(0.8 * n)), _fake_run(range(3, 5), lambda n: int(0.8 * n))
    pa = tmp_path / "a.json"
    pa.write_text(json.dumps(a))
    again = yv.load_run(pa)
    assert again["fields"] == yv.with_analysis(a)["fields"]
    pooled = yv.merge_runs([yv.with_analysis(a), yv.with_analysis(b)])
    assert pooled["summary"]["fields"] == 5 and pooled["settings"]["n_fields"] == 5
    with pytest.raises(SystemExit, match="in two runs"):
        yv.merge_runs([a, a])
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(SystemExit, match="not a saved run"):
        yv.load_run(bad)
    # a saved run whose photos do not match the field it names is refused, not silently mis-analysed
    short = dict(a, images=a["images"][1:])
    with pytest.raises(ValueError, match="photos saved"):
        yv.with_analysis(short)
