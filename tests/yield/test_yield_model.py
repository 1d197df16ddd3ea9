"""Yield maths (Section 6.3.2), input validation, unit slips, field intervals and `survey yield`."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from survey import yield_model as ym


def test_thesis_case_study_manual_count():
    kw = ym.kernel_weight_from_sample(150, 5.1)  # 150 kernels weigh 5.1 g
    assert kw == pytest.approx(0.034)
    est = ym.estimate_yield(ym.head_density(60, 0.16), 28, kw)
    assert est.heads_per_m2 == pytest.approx(375.0)
    assert est.yield_kg_m2 == pytest.approx(0.357, abs=5e-4)  # thesis: 0.357 kg/m²
    assert est.yield_t_ha == pytest.approx(3.57, abs=5e-3)
    assert est.warnings == ()


def test_thesis_case_study_detected_count():
    est = ym.estimate_yield(ym.head_density(52, 0.16), 28, 0.034)
    assert est.yield_kg_m2 == pytest.approx(0.3094, abs=5e-5)  # thesis: 0.3094 kg/m²
    # A relative count error is the same relative yield error: 52/60 = 0.309/0.357.
    manual = ym.estimate_yield(ym.head_density(60, 0.16), 28, 0.034)
    assert est.yield_kg_m2 / manual.yield_kg_m2 == pytest.approx(52 / 60)


def test_thousand_kernel_weight_typed_as_kernel_weight_is_explained():
    with pytest.raises(ym.YieldInputError) as exc:
        ym.estimate_yield(375, 28, 34)  # TKW 34 g typed for 0.034 g
    msg = str(exc.value)
    assert "thousand-kernel" in msg and "0.034" in msg


def test_kernel_weight_in_kg_as_in_thesis_script_is_explained():
    with pytest.raises(ym.YieldInputError) as exc:
        ym.estimate_yield(375, 28, 0.000034)
    assert "kilograms" in str(exc.value) and "0.034" in str(exc.value)


def test_heads_per_photo_typed_as_density_is_explained():
    with pytest.raises(ym.YieldInputError, match="--area-m2"):
        ym.estimate_yield(5200, 28, 0.034)


@pytest.mark.parametrize(
    ("heads", "kpp", "kw", "warn_fragment"),
    [
        (150, 28, 0.034, "head density"),
        (375, 10, 0.034, "kernels per head"),
        (375, 28, 0.060, "kernel weight"),
        (900, 28, 0.034, "head density"),
    ],
)
def test_values_outside_typical_range_warn(heads, kpp, kw, warn_fragment):
    est = ym.estimate_yield(heads, kpp, kw)
    assert any(warn_fragment in w for w in est.warnings)
    assert est.yield_kg_m2 == pytest.approx(heads * kpp * kw / 1000)


@pytest.mark.parametrize(
    ("heads", "kpp", "kw"),
    [
        (10, 28, 0.034),
        (1600, 28, 0.034),
        (375, 4, 0.034),
        (375, 101, 0.034),
        (375, 28, 0.008),
        (375, 28, 0.08),
        (float("nan"), 28, 0.034),
        (375, 28, float("inf")),
    ],
)
def test_values_outside_hard_range_are_errors(heads, kpp, kw):
    with pytest.raises(ym.YieldInputError):
        ym.estimate_yield(heads, kpp, kw)


def test_bad_area_and_counts_rejected():
    for area in (0.0, -1.0, float("nan")):
        with pytest.raises(ym.YieldInputError):
            ym.head_density(10, area)
    with pytest.raises(ym.YieldInputError):
        ym.head_density(-1, 0.16)


@settings(max_examples=60, deadline=None)
@given(heads=st.floats(200, 800), kpp=st.floats(15, 65), kw=st.floats(0.025, 0.055), k=st.floats(0.5, 2.0))
def test_yield_is_linear_in_each_factor(heads, kpp, kw, k):
    base = ym.estimate_yield(heads, kpp, kw)
    assert base.yield_t_ha == pytest.approx(base.yield_kg_m2 * 10)
    if 200 <= heads * k <= 800:
        scaled = ym.estimate_yield(heads * k, kpp, kw)
        assert scaled.yield_kg_m2 == pytest.approx(k * base.yield_kg_m2, rel=1e-12)


def test_field_estimate_matches_independent_t_interval():
    densities = [375.0, 325.0, 362.5, 306.25, 400.0]
    fe = ym.field_estimate(densities, 28, 0.034)
    x = np.array(densities)
    se = x.std(ddof=1) / math.sqrt(len(x))
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=se)
    assert fe.heads_per_m2 == pytest.approx(x.mean())
    assert fe.heads_per_m2_se == pytest.approx(se)
    assert fe.heads_per_m2_ci95 == pytest.approx((lo, hi))
    assert fe.yield_t_ha_ci95 == pytest.approx((lo * 28 * 0.034 / 100, hi * 28 * 0.034 / 100))
    assert fe.yield_t_ha_ci95[0] < fe.estimate.yield_t_ha < fe.yield_t_ha_ci95[1]


def test_single_sample_has_no_interval_and_says_so():
    fe = ym.field_estimate([375.0], 28, 0.034)
    assert fe.heads_per_m2_se is None and fe.yield_t_ha_ci95 is None
    assert any("one sample" in w for w in fe.estimate.warnings)


def test_cli_json_thesis_numbers(capsys):
    rc = ym.main(
        [
            "--heads",
            "52",
            "--area-m2",
            "0.16",
            "--kernels-per-head",
            "28",
            "--sample-kernels",
            "150",
            "--sample-weight-g",
            "5.1",
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert {"heads_per_m2", "yield_kg_m2", "yield_t_ha", "warnings"} <= set(out)
    assert out["yield_kg_m2"] == pytest.approx(0.3094, abs=5e-5)
    assert out["heads_per_m2"] == pytest.approx(325)


def test_cli_several_photos_gives_interval(capsys):
    rc = ym.main(
        [
            "--heads",
            "60",
            "52",
            "58",
            "49",
            "--area-m2",
            "0.16",
            "--kernels-per-head",
            "28",
            "--tkw-g",
            "34",
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["n_samples"] == 4
    lo, hi = out["yield_t_ha_ci95"]
    assert lo < out["yield_t_ha"] < hi


def test_cli_unit_confusion_exits_nonzero_with_reason(capsys):
    rc = ym.main(
        [
            "--heads",
            "60",
            "--area-m2",
            "0.16",
            "--kernels-per-head",
            "28",
            "--kernel-weight-g",
            "34",
            "--json",
        ]
    )
    captured = capsys.readouterr()
    assert rc == 2
    assert "thousand-kernel" in json.loads(captured.out)["error"]
    assert "thousand-kernel" in captured.err


def test_cli_needs_exactly_one_kernel_weight(capsys):
    rc = ym.main(
        [
            "--heads",
            "60",
            "--area-m2",
            "0.16",
            "--kernels-per-head",
            "28",
            "--kernel-weight-g",
            "0.034",
            "--tkw-g",
            "34",
        ]
    )
    assert rc == 2 and "exactly one way" in capsys.readouterr().err


def test_cli_reads_toml_and_flags_win(tmp_path, capsys):
    cfg = tmp_path / "field.toml"
    cfg.write_text(
        "[yield]\nheads = [60]\narea_m2 = 0.16\nkernels_per_head = 28\n"
        "sample_kernels = 150\nsample_weight_g = 5.1\n"
    )
    assert ym.main(["--config", str(cfg), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["yield_kg_m2"] == pytest.approx(0.357, abs=5e-4)
    assert ym.main(["--config", str(cfg), "--heads", "52", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["yield_kg_m2"] == pytest.approx(0.3094, abs=5e-5)
    cfg.write_text("[yield]\nheds = [60]\n")
    assert ym.main(["--config", str(cfg)]) == 2
    assert "unknown keys" in capsys.readouterr().err
