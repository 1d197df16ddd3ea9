"""flightcore.evalset: the training and held-out sets and the shared search objective."""

from __future__ import annotations

import math
import statistics

import pytest

from flightcore import evalset
from flightcore.evalset import (
    HELD_OUT,
    TRAINING,
    EstimateNoise,
    GustWind,
    NoisyStateController,
    training_score,
)
from flightcore.types import Reference, VehicleState


def test_held_out_never_overlaps_training():
    train = {(c.trajectory, c.mass_kg, c.noise_seed, c.wind_seed) for c in TRAINING}
    assert not train & {(c.trajectory, c.mass_kg, c.noise_seed, c.wind_seed) for c in HELD_OUT}
    assert {c.trajectory for c in TRAINING} == {"spiral-cylinder"}
    assert "spiral-cylinder" not in {c.trajectory for c in HELD_OUT}
    seeds = {c.noise_seed for c in TRAINING} | {c.wind_seed for c in TRAINING}
    assert not seeds - {None} & ({c.noise_seed for c in HELD_OUT} | {c.wind_seed for c in HELD_OUT})
    assert {c.plant for c in HELD_OUT} == {"thesis", "full"}


def test_gust_wind_is_a_seeded_pure_function_of_time():
    a, b, c = GustWind(3, 10.0), GustWind(3, 10.0), GustWind(4, 10.0)
    ts = [0.0, 0.5, 3.33, 9.99, 50.0]
    assert [a(t) for t in ts] == [b(t) for t in ts]
    assert a(1.0) != c(1.0)
    fx = [a(0.01 * k).force_world_n for k in range(1000)]
    assert all(f[2] == 0.0 for f in fx)
    assert statistics.mean(math.hypot(f[0], f[1]) for f in fx) < 0.6  # N: a breeze, not a gale


class _Echo:
    name, outer_rate_hz = "echo", 200.0

    def __init__(self) -> None:
        self.seen: list[VehicleState] = []

    def reset(self, state=None) -> None:
        self.seen.clear()

    def update(self, ref, state, t_s):
        self.seen.append(state)
        return t_s


def test_noisy_state_is_seeded_has_the_configured_size_and_delegates():
    noise = EstimateNoise()
    runs = []
    for _ in range(2):
        inner = _Echo()
        w = NoisyStateController(inner, noise, seed=5)
        assert w.name == "echo" and w.outer_rate_hz == 200.0  # delegated
        s0 = VehicleState.at_rest((1.0, 2.0, 3.0))
        for k in range(5000):
            w.update(Reference((0.0, 0.0, 0.0)), s0, k * 1e-3)
        runs.append(inner.seen)
    assert [s.position_m for s in runs[0]] == [s.position_m for s in runs[1]]
    rate = [s.euler_rate_rad_s[0] for s in runs[0]]
    assert statistics.pstdev(rate) == pytest.approx(noise.rate_sigma_rad_s, rel=0.15)
    assert rate[0] == rate[3] != rate[4]  # held between the 250 Hz samples
    x = [s.position_m[0] - 1.0 for s in runs[0]]
    assert 0.0 < statistics.pstdev(x) < 3 * noise.position_sigma_m


def test_training_score_is_zero_on_the_reference_and_punishes_getting_worse(monkeypatch):
    itae = dict.fromkeys(("x", "y", "z", "phi", "theta", "psi"), 1.0)
    ref = {"itae": itae, "tv_per_s": dict.fromkeys(("u1", "u2", "u3", "u4"), 1.0), "fault_ticks": 0}
    refs = {c.name: ref for c in TRAINING}
    current = {"s": ref}
    monkeypatch.setattr(evalset, "fly_case", lambda c, o, case: None)
    monkeypatch.setattr(evalset, "case_summary", lambda res: current["s"])
    assert training_score("x", {}, refs)[0] == 0.0
    better = {**ref, "itae": {**itae, "x": 0.5}}
    worse = {**ref, "itae": {**itae, "x": 2.0}}
    current["s"] = better
    j_better = training_score("x", {}, refs)[0]
    current["s"] = worse
    j_worse = training_score("x", {}, refs)[0]
    assert j_better < 0.0 < -j_better < j_worse  # getting worse costs 3x what the gain earns
    current["s"] = {**ref, "tv_per_s": {**ref["tv_per_s"], "u2": 2.0}}
    assert training_score("x", {}, refs)[0] > 0.0
    current["s"] = {**ref, "fault_ticks": 3}
    assert training_score("x", {}, refs)[0] == math.inf
