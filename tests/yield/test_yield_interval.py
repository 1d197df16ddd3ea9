"""The field-yield interval (delta method, Welch–Satterthwaite) against a Monte Carlo of the survey.

The simulation is independent of the estimator's algebra: photos sample a field whose density
varies in space (log-normal), heads are Poisson, the detector misses and adds heads at random
(binomial + Poisson), a person counts 3 of the photos exactly, and the true kernels per head and
kernel weight of the field are drawn from the value ± sd the user gives.
"""

import math

import numpy as np
import pytest

from survey.calibration import fit_ratio
from survey.yield_model import Agronomy, YieldInputError, calibrated_field_yield

AGRO = Agronomy(28.0, 0.034, kernels_per_head_sd=2.0, kernel_weight_g_sd=0.002)


def _simulate(
    rng,
    n_photos=15,
    n_quadrats=3,
    d_field=450.0,
    spatial_cv=0.15,
    area_m2=1.5,
    recall=0.85,
    fp_rate=0.03,
    agro=AGRO,
):
    sigma = math.sqrt(math.log(1 + spatial_cv**2))
    d_i = d_field * rng.lognormal(-(sigma**2) / 2, sigma, n_photos)  # mean d_field
    true_n = rng.poisson(d_i * area_m2)
    detected = rng.binomial(true_n, recall) + rng.poisson(fp_rate * true_n)
    cal = fit_ratio(true_n[:n_quadrats], detected[:n_quadrats])
    est = calibrated_field_yield(detected / area_m2, agro, cal)
    k = rng.normal(agro.kernels_per_head, agro.kernels_per_head_sd)
    w = rng.normal(agro.kernel_weight_g, agro.kernel_weight_g_sd)
    truth_t_ha = d_field * k * w / 1000.0 * 10.0
    return est, truth_t_ha


@pytest.mark.parametrize("n_photos,n_quadrats", [(9, 3), (25, 2)])
def test_interval_matches_monte_carlo(n_photos, n_quadrats):
    rng = np.random.default_rng(12)
    errs, ses, cover, diffs, truths = [], [], [], [], []
    for _ in range(2000):
        est, truth = _simulate(rng, n_photos, n_quadrats)
        errs.append((est.yield_t_ha - truth) / truth)
        diffs.append(est.yield_t_ha - truth)
        truths.append(truth)
        ses.append(est.yield_t_ha_se / est.yield_t_ha)
        lo, hi = est.yield_t_ha_ci95
        cover.append(lo <= truth <= hi)
    errs = np.asarray(errs)
    # calibrated estimate unbiased (mean error over mean truth: the mean of error/truth would carry
    # Jensen's E[1/(K W)] > 1/E[K W], about +0.9 % here)
    assert abs(np.mean(diffs) / np.mean(truths)) < 0.01
    # delta-method SE against the Monte Carlo spread of the estimate's error
    assert np.mean(ses) == pytest.approx(errs.std(), rel=0.12)
    assert 0.93 <= np.mean(cover) <= 0.985


def test_components_add_in_quadrature():
    rng = np.random.default_rng(3)
    est, _ = _simulate(rng)
    total = math.sqrt(
        est.cv_sampling**2 + est.cv_calibration**2 + est.cv_kernels_per_head**2 + est.cv_kernel_weight**2
    )
    assert est.yield_t_ha_se / est.yield_t_ha == pytest.approx(total)
    assert est.cv_kernels_per_head == pytest.approx(2.0 / 28.0)
    assert est.yield_t_ha == pytest.approx(est.raw_yield_t_ha * est.calibration_ratio)


def test_uncalibrated_has_only_sampling_and_agronomy_and_says_so():
    est = calibrated_field_yield([400, 420, 380, 410], Agronomy(28, 0.034))
    assert est.cv_calibration == 0 and est.calibration_ratio is None
    assert est.yield_t_ha == pytest.approx(402.5 * 28 * 0.034 / 100)
    assert any("not calibrated" in w for w in est.warnings)


def test_bad_agronomy_and_too_few_photos():
    with pytest.raises(YieldInputError, match="sd"):
        Agronomy(28, 0.034, kernels_per_head_sd=-1)
    with pytest.raises(YieldInputError, match="at least 2"):
        calibrated_field_yield([400], Agronomy(28, 0.034))
