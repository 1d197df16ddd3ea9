"""External force/torque schedules (`flightcore.ports.Disturbance`: time s -> Wrench).

A `PulseDisturbance` is a list of rectangular pulses (t_start_s, t_end_s, Wrench), active on
t_start <= t < t_end; overlapping pulses add. Schedules compose with `+` (or `SumDisturbance`).
Forces are world-frame (ENU, N), torques body-frame (FLU, N m), as `Wrench` says.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from flightcore.ports import Disturbance
from flightcore.types import NO_WRENCH, Wrench


def _add(a: Wrench, b: Wrench) -> Wrench:
    fa, ta, fb, tb = a.force_world_n, a.torque_body_nm, b.force_world_n, b.torque_body_nm
    return Wrench(
        (fa[0] + fb[0], fa[1] + fb[1], fa[2] + fb[2]), (ta[0] + tb[0], ta[1] + tb[1], ta[2] + tb[2])
    )


class _Composable:
    def __add__(self, other: Disturbance) -> SumDisturbance:
        return SumDisturbance([self, other])  # type: ignore[list-item]


class PulseDisturbance(_Composable):
    """Sum of rectangular wrench pulses, each active on [t_start_s, t_end_s)."""

    __slots__ = ("pulses",)

    def __init__(self, pulses: Iterable[tuple[float, float, Wrench]]) -> None:
        checked: list[tuple[float, float, Wrench]] = []
        for i, pulse in enumerate(pulses):
            try:
                t0, t1, w = pulse
            except (TypeError, ValueError):
                raise ValueError(f"pulse {i}: expected (t_start_s, t_end_s, Wrench), got {pulse!r}") from None
            if not isinstance(w, Wrench):
                raise ValueError(f"pulse {i}: third item must be a Wrench, got {w!r}")
            t0, t1 = float(t0), float(t1)
            if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
                raise ValueError(f"pulse {i}: need finite t_start_s < t_end_s, got {t0!r}, {t1!r}")
            values = (*w.force_world_n, *w.torque_body_nm)
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"pulse {i}: wrench must be finite, got {w!r}")
            checked.append((t0, t1, w))
        self.pulses: tuple[tuple[float, float, Wrench], ...] = tuple(checked)

    def __call__(self, t_s: float) -> Wrench:
        total = NO_WRENCH
        for t0, t1, w in self.pulses:
            if t0 <= t_s < t1:
                total = w if total is NO_WRENCH else _add(total, w)
        return total

    def __repr__(self) -> str:
        return f"PulseDisturbance({list(self.pulses)!r})"


class SumDisturbance(_Composable):
    """Sum of several disturbance schedules."""

    __slots__ = ("parts",)

    def __init__(self, parts: Sequence[Disturbance]) -> None:
        flat: list[Disturbance] = []
        for p in parts:
            if not callable(p):
                raise ValueError(f"disturbance must be callable t_s -> Wrench, got {p!r}")
            flat.extend(p.parts if isinstance(p, SumDisturbance) else (p,))
        self.parts: tuple[Disturbance, ...] = tuple(flat)

    def __call__(self, t_s: float) -> Wrench:
        total = NO_WRENCH
        for p in self.parts:
            w = p(t_s)
            if w is not NO_WRENCH:
                total = w if total is NO_WRENCH else _add(total, w)
        return total


def thesis_disturbance() -> PulseDisturbance:
    """Section 6.2.3 / Fig. 6.8 (docs/thesis.md): 0.7 N along -Z 15-22 s, -0.099 N m pitch 65-70 s,
    -0.1 N m roll 90-98 s."""
    return PulseDisturbance(
        [
            (15.0, 22.0, Wrench(force_world_n=(0.0, 0.0, -0.7))),
            (65.0, 70.0, Wrench(torque_body_nm=(0.0, -0.099, 0.0))),
            (90.0, 98.0, Wrench(torque_body_nm=(-0.1, 0.0, 0.0))),
        ]
    )
