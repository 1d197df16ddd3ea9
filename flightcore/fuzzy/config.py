"""Membership ranges of the fuzzy gain schedulers (thesis Section 4.4.2), loaded from TOML.

The thesis gives the rule bases (Tables 4.1 and 4.2) but its membership-function figures
(Appendix G) are missing, so the ranges are ours: they live in `ranges.toml` beside this module,
one table per axis (x, y, z, phi, theta, psi).

Every fuzzy variable is a *strong triangular partition* described by the peaks of its sets, in
increasing order: set i is the triangle (p[i-1], p[i], p[i+1]); the first and last sets are
shoulders (a == b, b == c) on the ends of the universe [p[0], p[-1]]. So a variable with peaks
[0, 0.02, 0.08, 0.3] has ZR = (0, 0, 0.02), PS = (0, 0.02, 0.08), PM = (0.02, 0.08, 0.3),
PB = (0.08, 0.3, 0.3).

An optional `[scheduling]` table sets the noise-aware input filter (`SchedulingFilter`): the
schedulers see |LP(e)| and |LP(S)|, first-order low-passes of the SIGNED error and surface,
taken before the magnitude. Zero-mean estimation noise then averages out instead of being
rectified into a positive |e|, |S| that lifts the gains above their ZR/VS sets (the magnitude of
white noise has a mean of 0.8 sigma, which a filter after the magnitude keeps).

Slip 4 of docs/thesis.md (every control law divides by Kd): the lowest Kd set must lie above zero, so
its first peak must be > 0. A clipped-consequent centroid never leaves the output universe, so
then Kd >= kd[0] > 0 for every input.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flightcore.tomlfile import read_toml

AXES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi")
PID_LABELS: tuple[str, ...] = ("ZR", "PS", "PM", "PB")  # Table 4.1
ST_LABELS: tuple[str, ...] = ("VS", "S", "M", "L", "VL")  # Table 4.2
PID_OUTPUTS: tuple[str, ...] = ("kp", "ki", "kd")
ST_OUTPUTS: tuple[str, ...] = ("k1", "k2")
DEFAULT_RANGES_PATH = Path(__file__).with_name("ranges.toml")
# Samples per universe of the scikit-fuzzy systems (the set peaks are always added to the grid).
DEFAULT_UNIVERSE_POINTS = 1001


class FuzzyConfigError(ValueError):
    """The fuzzy membership configuration is missing a field or has an invalid value."""


@dataclass(frozen=True, slots=True)
class Variable:
    """One fuzzy variable: a strong triangular partition given by its set peaks."""

    name: str
    labels: tuple[str, ...]
    peaks: tuple[float, ...]

    @property
    def lo(self) -> float:
        return self.peaks[0]

    @property
    def hi(self) -> float:
        return self.peaks[-1]

    def triangles(self) -> tuple[tuple[float, float, float], ...]:
        """(a, b, c) of every set, shoulders at both ends (skfuzzy `trimf` parameters)."""
        p = self.peaks
        n = len(p)
        return tuple((p[max(i - 1, 0)], p[i], p[min(i + 1, n - 1)]) for i in range(n))


@dataclass(frozen=True, slots=True)
class MamdaniSpec:
    """A one-input Mamdani system with the identity rule base of Tables 4.1/4.2 (set i -> set i)."""

    name: str  # e.g. "x-pid", "psi-st"
    axis: str
    input: Variable
    outputs: tuple[Variable, ...]

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.outputs)


@dataclass(frozen=True, slots=True)
class AxisRanges:
    """The two schedulers of one axis: |e| -> (Kp, Ki, Kd) and |S| -> (k1, k2)."""

    axis: str
    pid: MamdaniSpec
    st: MamdaniSpec


@dataclass(frozen=True, slots=True)
class SchedulingFilter:
    """Time constants (s) of the low-pass on the signed scheduling inputs e and S, per loop
    (outer: x, y, z; inner: phi, theta, psi). 0 = no filter (the raw |e|, |S| of this tick)."""

    outer_tau_s: float = 0.0
    inner_tau_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("outer_tau_s", "inner_tau_s"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not (math.isfinite(v) and 0.0 <= v <= 1.0)
            ):
                raise FuzzyConfigError(
                    f"[scheduling].{name}: must be a number of seconds in [0, 1], got {v!r}"
                )


@dataclass(frozen=True, slots=True)
class FuzzyConfig:
    axes: Mapping[str, AxisRanges]
    universe_points: int = DEFAULT_UNIVERSE_POINTS
    source: str = "<dict>"
    scheduling: SchedulingFilter = SchedulingFilter()

    def systems(self) -> tuple[MamdaniSpec, ...]:
        """All 12 systems, PID then ST per axis, in AXES order."""
        return tuple(s for a in AXES for s in (self.axes[a].pid, self.axes[a].st))

    def digest(self) -> str:
        """Stable hash of everything that determines the fuzzy surfaces (for caches and logs)."""
        blob: dict[str, object] = {
            s.name: [s.input.peaks] + [o.peaks for o in s.outputs] for s in self.systems()
        }
        blob["universe_points"] = self.universe_points
        if self.scheduling != SchedulingFilter():
            blob["scheduling"] = [self.scheduling.outer_tau_s, self.scheduling.inner_tau_s]
        return hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]


def _peaks(where: str, raw: Any, n: int) -> tuple[float, ...]:
    if not isinstance(raw, (list, tuple)):
        raise FuzzyConfigError(f"{where}: expected a list of {n} set peaks, got {raw!r}")
    if len(raw) != n:
        raise FuzzyConfigError(f"{where}: expected {n} set peaks, got {len(raw)} ({raw!r})")
    out = []
    for v in raw:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise FuzzyConfigError(f"{where}: set peaks must be finite numbers, got {v!r}")
        out.append(float(v))
    for a, b in zip(out, out[1:]):
        if not b > a:
            raise FuzzyConfigError(f"{where}: set peaks must strictly increase, got {out!r}")
    return tuple(out)


def _axis(axis: str, table: Any) -> AxisRanges:
    if not isinstance(table, Mapping):
        raise FuzzyConfigError(f"[{axis}]: missing table for axis {axis!r}")
    known = {"abs_error", "abs_surface", *PID_OUTPUTS, *ST_OUTPUTS}
    unknown = sorted(set(table) - known)
    if unknown:
        raise FuzzyConfigError(f"[{axis}]: unknown keys {unknown}; expected {sorted(known)}")
    for key in sorted(known):
        if key not in table:
            raise FuzzyConfigError(f"[{axis}].{key}: missing")

    def var(key: str, labels: tuple[str, ...]) -> Variable:
        return Variable(key, labels, _peaks(f"[{axis}].{key}", table[key], len(labels)))

    e, s = var("abs_error", PID_LABELS), var("abs_surface", ST_LABELS)
    for v in (e, s):
        if v.lo < 0.0:
            raise FuzzyConfigError(
                f"[{axis}].{v.name}: the input is an absolute value, its first peak must be "
                f">= 0, got {v.lo!r}"
            )
    pid_out = tuple(var(k, PID_LABELS) for k in PID_OUTPUTS)
    st_out = tuple(var(k, ST_LABELS) for k in ST_OUTPUTS)
    for v in pid_out + st_out:
        if v.name == "kd":
            if v.lo <= 0.0:  # docs/thesis.md slip 4: every control law divides by Kd
                raise FuzzyConfigError(
                    f"[{axis}].kd: the lowest Kd set (ZR) must stay above zero because every "
                    f"control law divides by Kd (docs/thesis.md slip 4); first peak is {v.lo!r}"
                )
        elif v.lo < 0.0:
            raise FuzzyConfigError(f"[{axis}].{v.name}: gains must be non-negative, first peak is {v.lo!r}")
    return AxisRanges(
        axis, MamdaniSpec(f"{axis}-pid", axis, e, pid_out), MamdaniSpec(f"{axis}-st", axis, s, st_out)
    )


def config_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> FuzzyConfig:
    """Validate a parsed ranges table; every problem names the axis and the key."""
    if not isinstance(data, Mapping):
        raise FuzzyConfigError(f"{source}: expected a table, got {type(data).__name__}")
    unknown = sorted(set(data) - set(AXES) - {"universe_points", "scheduling"})
    if unknown:
        raise FuzzyConfigError(f"{source}: unknown tables {unknown}; expected axes {list(AXES)}")
    points = data.get("universe_points", DEFAULT_UNIVERSE_POINTS)
    if isinstance(points, bool) or not isinstance(points, int) or points < 11:
        raise FuzzyConfigError(f"{source}: universe_points must be an integer >= 11, got {points!r}")
    try:
        axes = {a: _axis(a, data.get(a)) for a in AXES}
        scheduling = _scheduling(data.get("scheduling", {}))
    except FuzzyConfigError as exc:
        raise FuzzyConfigError(f"{source}: {exc}") from None
    return FuzzyConfig(axes, points, source, scheduling)


def _scheduling(table: Any) -> SchedulingFilter:
    if not isinstance(table, Mapping):
        raise FuzzyConfigError(f"[scheduling]: expected a table, got {table!r}")
    known = {"outer_tau_s", "inner_tau_s"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise FuzzyConfigError(f"[scheduling]: unknown keys {unknown}; expected {sorted(known)}")
    return SchedulingFilter(**table)


def load_config(path: str | Path | None = None) -> FuzzyConfig:
    """Load and validate `ranges.toml` (default: the one shipped with flightcore.fuzzy)."""
    p = Path(path) if path is not None else DEFAULT_RANGES_PATH
    return config_from_dict(read_toml(p, FuzzyConfigError, "fuzzy ranges file"), str(p))
