"""The fast evaluator against scikit-fuzzy's ControlSystemSimulation and against closed forms."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcore.fuzzy.config import load_config
from flightcore.fuzzy.fast import FastScheduler, clipped_centroid, exact_outputs, fast_schedulers
from flightcore.fuzzy.systems import SkfuzzyScheduler

CFG = load_config()
FAST = fast_schedulers(CFG)
SPECS = CFG.systems()
TOL = 1e-4  # of each output's range (issue 3)


def _probe_points(spec, n: int, seed: int) -> list[float]:
    """Random off-grid points over the whole universe, plus peaks, their neighbours, beyond."""
    lo, hi = spec.input.lo, spec.input.hi
    rng = random.Random(seed)
    pts = [rng.uniform(lo, hi) for _ in range(n)]
    for p in spec.input.peaks:
        pts += [p, p * (1 + 1e-7) + 1e-12, max(lo, p * (1 - 1e-7))]
    pts += [(a + b) / 2 for a, b in zip(spec.input.peaks, spec.input.peaks[1:])]
    pts += [hi * 1.5 + 1.0, hi + 1e-9, lo - 1.0]  # beyond the universe: saturate
    return pts


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_fast_matches_skfuzzy_over_whole_input_range(spec):
    sk = SkfuzzyScheduler(spec, CFG.universe_points)
    fast = FAST[spec.name]
    span = np.array([o.hi - o.lo for o in spec.outputs])
    worst = np.zeros(len(spec.outputs))
    for x in _probe_points(spec, 120, seed=SPECS.index(spec)):
        ours = np.array(fast.evaluate(x))
        ref = np.array(sk.evaluate(x))
        worst = np.maximum(worst, np.abs(ours - ref) / span)
    assert worst.max() <= TOL, f"{spec.name}: worst deviation {worst} of the output range"


def test_skfuzzy_itself_agrees_with_the_exact_centroid_on_a_coarse_universe():
    """A coarse (101-point) skfuzzy universe still agrees: the exact maths is what skfuzzy does."""
    spec = CFG.axes["phi"].st
    sk = SkfuzzyScheduler(spec, 101)
    span = np.array([o.hi - o.lo for o in spec.outputs])
    for x in _probe_points(spec, 40, seed=3):
        dev = np.abs(np.array(exact_outputs(spec, x)) - np.array(sk.evaluate(x))) / span
        assert dev.max() <= TOL


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_single_rule_outputs_are_triangle_centroids(spec):
    """At an input peak only one rule fires fully: output = centroid of that whole triangle."""
    for i, p in enumerate(spec.input.peaks):
        got = FAST[spec.name].evaluate(p)
        for out, y in zip(spec.outputs, got):
            a, b, c = out.triangles()[i]
            assert y == pytest.approx((a + b + c) / 3.0, rel=1e-9, abs=1e-12)


def test_exact_centroid_against_dense_numerical_integration():
    out = CFG.axes["x"].pid.outputs[0]
    ys = np.linspace(out.lo, out.hi, 400_001)
    for alphas in ([0.3, 0.7, 0.0, 0.0], [0.0, 0.55, 0.45, 0.0], [0.0, 0.0, 0.1, 0.9]):
        mu = np.zeros_like(ys)
        for (a, b, c), al in zip(out.triangles(), alphas):
            up = np.where(b > a, (ys - a) / max(b - a, 1e-300), 1.0)
            dn = np.where(c > b, (c - ys) / max(c - b, 1e-300), 1.0)
            tri = np.clip(np.minimum(up, dn), 0.0, 1.0)
            mu = np.maximum(mu, np.minimum(tri, al))
        ref = np.trapezoid(mu * ys, ys) / np.trapezoid(mu, ys)
        assert clipped_centroid(out, alphas) == pytest.approx(ref, rel=1e-8)


def test_nan_raises_naming_axis_and_saturation_beyond_universe():
    f = FAST["theta-pid"]
    with pytest.raises(ValueError, match="theta"):
        f.evaluate(float("nan"))
    with pytest.raises(ValueError, match="theta"):
        f.evaluate3(float("nan"))
    with pytest.raises(ValueError, match="psi"):
        FAST["psi-st"].evaluate2(float("nan"))
    hi = f.spec.input.hi
    assert f.evaluate(hi * 10) == f.evaluate(hi) == f.evaluate(math.inf)
    assert f.evaluate(-5.0) == f.evaluate(0.0)


@settings(max_examples=300, deadline=None)
@given(idx=st.integers(0, len(SPECS) - 1), x=st.floats(allow_nan=False, width=64))
def test_outputs_bounded_and_kd_positive_for_any_input(idx, x):
    spec = SPECS[idx]
    fast = FAST[spec.name]
    out = fast.evaluate(x)
    unrolled = fast.evaluate3(x) if len(out) == 3 else fast.evaluate2(x)
    assert unrolled == pytest.approx(out, rel=1e-15, abs=1e-15)
    for v, y in zip(spec.outputs, out):
        assert math.isfinite(y) and v.lo <= y <= v.hi
    if spec.name.endswith("-pid"):
        assert out[2] >= spec.outputs[2].lo > 0.0  # Kd never reaches 0 (docs/thesis.md slip 4)


def test_table_resolution_is_not_the_accuracy_limit():
    """A coarser table still agrees with the exact evaluation far inside the tolerance."""
    spec = CFG.axes["y"].pid
    coarse = FastScheduler(spec, segment_intervals=64)
    span = np.array([o.hi - o.lo for o in spec.outputs])
    rng = random.Random(7)
    for _ in range(500):
        x = rng.uniform(spec.input.lo, spec.input.hi)
        dev = np.abs(np.array(coarse.evaluate(x)) - np.array(exact_outputs(spec, x))) / span
        assert dev.max() < 2e-4
        dev = np.abs(np.array(FAST[spec.name].evaluate(x)) - np.array(exact_outputs(spec, x))) / span
        assert dev.max() < 2e-5
