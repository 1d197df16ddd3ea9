"""Validation of the fuzzy membership configuration (flightcore/fuzzy/ranges.toml)."""

from __future__ import annotations

import copy
import tomllib

import pytest

from flightcore.fuzzy.config import AXES, DEFAULT_RANGES_PATH, FuzzyConfigError, config_from_dict, load_config


def _raw() -> dict:
    with DEFAULT_RANGES_PATH.open("rb") as fh:
        return tomllib.load(fh)


def test_shipped_ranges_load_and_define_twelve_systems():
    cfg = load_config()
    systems = cfg.systems()
    assert [s.name for s in systems] == [f"{a}-{k}" for a in AXES for k in ("pid", "st")]
    for a in AXES:
        ax = cfg.axes[a]
        assert ax.pid.input.labels == ("ZR", "PS", "PM", "PB")  # Table 4.1
        assert ax.st.input.labels == ("VS", "S", "M", "L", "VL")  # Table 4.2
        assert ax.pid.output_names == ("kp", "ki", "kd")
        assert ax.st.output_names == ("k1", "k2")
        kd = ax.pid.outputs[2]
        assert kd.lo > 0.0  # docs/thesis.md slip 4


def test_triangles_form_a_strong_partition_with_shoulders():
    v = load_config().axes["x"].pid.input
    tris = v.triangles()
    p = v.peaks
    assert tris[0] == (p[0], p[0], p[1])
    assert tris[-1] == (p[-2], p[-1], p[-1])
    for (a, b, c), i in zip(tris[1:-1], range(1, len(p) - 1)):
        assert (a, b, c) == (p[i - 1], p[i], p[i + 1])


@pytest.mark.parametrize("axis", ["z", "psi"])
def test_kd_zero_set_at_zero_is_rejected_naming_axis_and_rule(axis):
    raw = _raw()
    raw[axis]["kd"][0] = 0.0
    with pytest.raises(FuzzyConfigError, match=rf"\[{axis}\]\.kd.*slip 4"):
        config_from_dict(raw)


@pytest.mark.parametrize(
    "mutate, pattern",
    [
        (lambda r: r["x"].__setitem__("kp", [1.0, 2.0, 2.0, 3.0]), r"\[x\]\.kp: .*strictly increase"),
        (lambda r: r["y"].__setitem__("ki", [1.0, 2.0, 3.0]), r"\[y\]\.ki: expected 4 set peaks"),
        (lambda r: r["phi"].__setitem__("k1", [1, 2, 3, 4, float("nan")]), r"\[phi\]\.k1: .*finite"),
        (
            lambda r: r["theta"].__setitem__("abs_error", [-0.1, 0.1, 0.2, 0.3]),
            r"\[theta\]\.abs_error: .*>= 0",
        ),
        (lambda r: r["theta"].__delitem__("k2"), r"\[theta\]\.k2: missing"),
        (lambda r: r["x"].__setitem__("kq", [1, 2, 3, 4]), r"\[x\]: unknown keys"),
        (lambda r: r.__delitem__("psi"), r"\[psi\]: missing table"),
        (lambda r: r.__setitem__("universe_points", 3), r"universe_points"),
        (lambda r: r["z"].__setitem__("k2", "big"), r"\[z\]\.k2: expected a list"),
    ],
)
def test_bad_config_gets_a_clear_error(mutate, pattern):
    raw = copy.deepcopy(_raw())
    mutate(raw)
    with pytest.raises(FuzzyConfigError, match=pattern):
        config_from_dict(raw)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(FuzzyConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[x\nkp = 1")
    with pytest.raises(FuzzyConfigError, match="not valid TOML"):
        load_config(bad)


def test_digest_changes_with_any_peak():
    raw = _raw()
    d0 = config_from_dict(raw).digest()
    raw["psi"]["k2"][4] += 0.5
    assert config_from_dict(raw).digest() != d0
