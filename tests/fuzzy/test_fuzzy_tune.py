"""The tuning parametrisation writes valid ranges, and the shipped ranges come from it."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from flightcore.fuzzy import tune
from flightcore.fuzzy.config import DEFAULT_RANGES_PATH, config_from_dict, load_config

PARAMS_PATH = Path(tune.__file__).with_name("tuned_params.json")


def test_to_toml_round_trips_into_a_valid_config():
    params = json.loads(PARAMS_PATH.read_text())
    text = tune.to_toml(params, header="# test")
    cfg = config_from_dict(tomllib.loads(text))
    assert (cfg.scheduling.outer_tau_s, cfg.scheduling.inner_tau_s) == (
        tune.SCHEDULING["outer_tau_s"],
        tune.SCHEDULING["inner_tau_s"],
    )
    for g, axes in tune.GROUPS.items():
        v = params[g]
        for a in axes:
            ax = cfg.axes[a]
            assert ax.pid.input.hi == pytest.approx(v["e_max"], rel=1e-5)
            assert ax.st.input.hi == pytest.approx(v["s_max"], rel=1e-5)
            kp, ki, kd = ax.pid.outputs
            k1, k2 = ax.st.outputs
            # geometric sets: ZR/VS at the group's gain, each set the same factor higher
            assert kp.peaks == pytest.approx([v["kp"] * v["rp"] ** (i / 3) for i in range(4)], rel=1e-5)
            assert ki.hi == pytest.approx(v["ki"] * v["rp"], rel=1e-5)
            assert k1.peaks == pytest.approx([v["k1"] * v["rs"] ** (i / 4) for i in range(5)], rel=1e-5)
            assert k2.lo == pytest.approx(v["k2"], rel=1e-5)
            assert kd.lo == tune.KD_RANGE[0] > 0.0


def test_shipped_ranges_are_the_tuned_parameters():
    """ranges.toml is what `tune --start tuned_params.json --budget 0 --out ...` writes."""
    params = json.loads(PARAMS_PATH.read_text())
    shipped = load_config()
    regenerated = config_from_dict(tomllib.loads(tune.to_toml(params)))
    assert shipped.digest() == regenerated.digest()
    assert DEFAULT_RANGES_PATH.read_text().startswith("#")


def test_missing_start_key_is_reported(tmp_path, capsys):
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"pos": {"kp": 1.0}}))
    assert tune.main(["--start", str(p)]) == 2
    assert "lacks" in capsys.readouterr().err


def test_search_starts_where_the_fixed_gain_stsmc_search_starts():
    """Fair start: the fuzzy ZR/VS sets are the gains.toml STSMC gains, the point the fixed-gain
    STSMC's search (flightcore.control.tune.start_point) starts from; and both score the one
    shared objective (flightcore.evalset.training_score)."""
    from flightcore.control import tune as ctune

    start, fixed = tune.start_params(), ctune.start_point("stsmc")
    for g in tune.GROUPS:
        for k in ("kp", "ki", "k1", "k2"):
            assert start[g][k] == fixed[f"{g}.{k}"]
    assert "training_score" in tune.search.__code__.co_names
    assert "coordinate_search" in tune.search.__code__.co_names


def test_coordinate_search_is_shared_and_finds_a_known_minimum():
    """One search routine for the fuzzy ranges and the baselines: on a separable bowl with its
    minimum at (2, 0.5) it walks there from (1, 1), within the step it ends on."""
    from flightcore.control import tune as ctune

    calls = []

    def bowl(p):
        calls.append(dict(p))
        return (p["a"] - 2.0) ** 2 + (p["b"] - 0.5) ** 2, None

    best, j, _, used = ctune.coordinate_search({"a": 1.0, "b": 1.0}, bowl, budget=200, say=lambda m: None)
    assert best["a"] == pytest.approx(2.0, rel=0.03) and best["b"] == pytest.approx(0.5, rel=0.03)
    assert used == len(calls) <= 200 and j == min(v for v, _ in map(bowl, [best]))
    # budget is honoured, and a candidate `valid` rejects is never scored
    calls.clear()
    ctune.coordinate_search(
        {"a": 1.0, "b": 1.0}, bowl, budget=5, valid=lambda p: p["b"] >= 1.0, say=lambda m: None
    )
    assert len(calls) == 5 and all(c["b"] >= 1.0 for c in calls)


def test_baseline_parameter_vectors_round_trip_into_controller_options():
    from flightcore.control import tune as ctune

    for c in ("smc", "stsmc", "pid"):
        start = ctune.start_point(c)
        opts = ctune.controller_options(c, start)
        if c == "pid":
            g = opts["pid_gains"]
            assert g.mc_pitchrate_i == g.mc_rollrate_i == start["mc_rollrate_i"]
        else:
            g = opts["axis_gains"]
            assert g["y"].kp == g["x"].kp == start["pos.kp"] and g["z"].kd == 1.0
        assert set(ctune.SEARCHED[c]) == set(start)


def test_baseline_search_start_point_from_searched_or_a_file(tmp_path, capsys):
    """A later round continues from the previous one (`--start searched|FILE`); a file with the
    wrong names or a non-positive gain is refused with a message naming it."""
    from flightcore.control import tune as ctune

    assert ctune.start_arg("stsmc", "gains") is None
    assert ctune.start_arg("stsmc", "searched") == ctune.SEARCHED["stsmc"]
    good = tmp_path / "round.json"
    good.write_text(json.dumps({"best": {k: 2.0 * v for k, v in ctune.SEARCHED["stsmc"].items()}}))
    got = ctune.start_arg("stsmc", str(good))
    assert got is not None and got["pos.kp"] == 2.0 * ctune.SEARCHED["stsmc"]["pos.kp"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**ctune.SEARCHED["stsmc"], "z.k1": -1.0}))
    with pytest.raises(ValueError, match=r"z\.k1"):
        ctune.start_arg("stsmc", str(bad))
    with pytest.raises(ValueError, match="names"):
        ctune.start_arg("smc", str(good))
    assert ctune.main(["stsmc", "--start", str(tmp_path / "missing.json")]) == 2
    assert "not a readable JSON file" in capsys.readouterr().err
