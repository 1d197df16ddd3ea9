"""`FuzzyGainSchedule`: the thesis's fuzzy tuner (Section 4.4.2) behind the STSMC's gain hook.

Every time an axis's STSMC law runs (outer loop for x, y, z; inner loop for phi, theta, psi) the
controller calls `gains(axis, |e|, |S|, base)`; we return
    (Kp, Ki, Kd) = PID scheduler of the axis at |e|   (Table 4.1)
    (k1, k2)     = ST scheduler of the axis at |S|    (Table 4.2)
through the tabulated exact evaluators of `fast.py` (well under a microsecond each). The fixed
`base` gains are not used: the fuzzy outputs are the gains, as in the thesis. Kd > 0 always
(docs/thesis.md slip 4): the config loader rejects a Kd set at or below zero, and a centroid never
leaves its output universe. A NaN input raises ValueError naming the axis (the controller then
holds its last output and flags the fault).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from flightcore.control.gains import StsmcAxisGains
from flightcore.fuzzy.config import AXES, FuzzyConfig, load_config
from flightcore.fuzzy.fast import fast_schedulers

_new = object.__new__
_set = object.__setattr__


def make_gains(kp: float, ki: float, kd: float, k1: float, k2: float) -> StsmcAxisGains:
    """StsmcAxisGains without re-running its field checks (~4 us, 6 times a tick): every value
    here comes from a validated fuzzy surface, finite, >= 0, with kd > 0."""
    g = _new(StsmcAxisGains)
    _set(g, "kp", kp)
    _set(g, "ki", ki)
    _set(g, "kd", kd)
    _set(g, "k1", k1)
    _set(g, "k2", k2)
    return g


class FuzzyGainSchedule:
    """Implements `flightcore.control.base.GainSchedule` with the 12 fuzzy schedulers."""

    def __init__(self, config: FuzzyConfig | None = None, ranges_path: str | Path | None = None) -> None:
        self.config = config if config is not None else load_config(ranges_path)
        fast = fast_schedulers(self.config)
        self._pid: dict[str, Callable[[float], tuple[float, float, float]]] = {
            a: fast[f"{a}-pid"].evaluate3 for a in AXES
        }
        self._st: dict[str, Callable[[float], tuple[float, float]]] = {
            a: fast[f"{a}-st"].evaluate2 for a in AXES
        }

    def gains(self, axis: str, abs_error: float, abs_surface: float, base: StsmcAxisGains) -> StsmcAxisGains:
        try:
            pid, st = self._pid[axis], self._st[axis]
        except KeyError:
            raise ValueError(f"fuzzy gain schedule: unknown axis {axis!r}; expected one of {AXES}") from None
        kp, ki, kd = pid(abs_error)
        k1, k2 = st(abs_surface)
        return make_gains(kp, ki, kd, k1, k2)

    def evaluators(
        self, axis: str
    ) -> tuple[Callable[[float], tuple[float, float, float]], Callable[[float], tuple[float, float]]]:
        """(|e| -> (Kp, Ki, Kd), |S| -> (k1, k2)) of one axis: what `gains` calls, for a
        controller that looks them up once instead of every tick."""
        try:
            return self._pid[axis], self._st[axis]
        except KeyError:
            raise ValueError(f"fuzzy gain schedule: unknown axis {axis!r}; expected one of {AXES}") from None

    def describe(self) -> str:
        return f"fuzzy ranges {self.config.source} (digest {self.config.digest()})"
