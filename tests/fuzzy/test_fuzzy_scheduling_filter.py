"""Noise-aware scheduling inputs of fuzzy-stsmc (flightcore/fuzzy/controller.py): the schedulers
see |LP(e)| and |LP(S)|, low-passes of the signed signals, so zero-mean noise is averaged out
instead of being rectified into higher gains; the law itself is the fixed-gain STSMC's."""

from __future__ import annotations

import random
from dataclasses import replace

import pytest

from flightcore.fuzzy.config import FuzzyConfigError, SchedulingFilter, config_from_dict, load_config
from flightcore.fuzzy.controller import FuzzyStsmcController, lowpass_gain, make_fuzzy_stsmc
from flightcore.params import VehicleParams


class _Recorder:
    """A GainSchedule that records its inputs and returns the axis's base gains."""

    def __init__(self) -> None:
        self.seen: list[tuple[str, float, float]] = []

    def gains(self, axis, abs_error, abs_surface, base):
        self.seen.append((axis, abs_error, abs_surface))
        return base


def _inputs(tau_s: float, noise: list[float]) -> list[float]:
    rec = _Recorder()
    c = FuzzyStsmcController(VehicleParams(), rec, SchedulingFilter(tau_s, tau_s))
    for e in noise:
        c._axis_gains(3, e, 0.0)  # phi: inner loop
    return [s for _, _, s in rec.seen]


def test_filtering_before_the_magnitude_removes_the_rectified_noise():
    rng = random.Random(0)
    noise = [rng.gauss(0.0, 0.01) for _ in range(2000)]
    raw, filtered = _inputs(0.0, noise), _inputs(0.02, noise)

    def mean(xs: list) -> float:  # after the first 500 samples (the filter's settling)
        return sum(xs[500:]) / len(xs[500:])

    # |S| of white noise averages ~0.8 sigma (times Kp); |LP(S)| is several times smaller
    assert mean(filtered) < 0.3 * mean(raw)


def test_no_filter_is_the_plain_schedule_and_the_gain_is_a_first_order_lowpass():
    assert lowpass_gain(0.0, 500.0) == 1.0
    assert lowpass_gain(0.02, 500.0) == pytest.approx(0.002 / 0.022)
    step = _inputs(0.0, [0.1] * 3)
    assert step[0] == pytest.approx(step[1]) == pytest.approx(step[2])


def test_scheduling_table_is_validated_and_part_of_the_digest():
    cfg = load_config()
    raw = {"universe_points": cfg.universe_points}
    for a, ax in cfg.axes.items():
        raw[a] = {
            "abs_error": list(ax.pid.input.peaks),
            "abs_surface": list(ax.st.input.peaks),
            **{o.name: list(o.peaks) for o in ax.pid.outputs + ax.st.outputs},
        }
    other = config_from_dict({**raw, "scheduling": {"outer_tau_s": 0.1, "inner_tau_s": 0.0}})
    assert other.digest() != config_from_dict(raw).digest()
    with pytest.raises(FuzzyConfigError, match=r"\[scheduling\]\.inner_tau_s"):
        config_from_dict({**raw, "scheduling": {"outer_tau_s": 0.1, "inner_tau_s": -1.0}})
    with pytest.raises(FuzzyConfigError, match="unknown keys"):
        config_from_dict({**raw, "scheduling": {"tau": 0.1}})


def test_factory_uses_the_config_filter_and_resets_it():
    cfg = replace(load_config(), scheduling=SchedulingFilter(0.05, 0.02))
    c = make_fuzzy_stsmc(VehicleParams(), fuzzy_ranges=cfg)
    assert isinstance(c, FuzzyStsmcController) and c.scheduling == cfg.scheduling
    c._axis_gains(0, 0.3, 0.0)
    c.reset()
    assert c._e_lp == [None] * 6
