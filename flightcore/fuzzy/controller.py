"""The `fuzzy-stsmc` controller: the STSMC cascade with its gains from the fuzzy schedulers.

The control law is exactly `flightcore.control.cascade.CascadeController(law="stsmc")`
(eqs 4.111-4.144); the only difference from `stsmc` is the gain hook: every time an axis's law
runs (outer tick for x, y, z; inner tick for phi, theta, psi) `FuzzyGainSchedule` gives Kp, Ki,
Kd from |e| and k1, k2 from |S| (Section 4.4.2). The gains in force are logged with every tick
(`ControlOutput.gains`, columns kp_x ... k2_psi) and plotted like Fig. 6.7.

Noise-aware scheduling inputs (`FuzzyStsmcController._axis_gains`, ranges.toml [scheduling]):
the schedulers are fed |LP(e)| and |LP(S)|, where LP is a first-order low-pass of the SIGNED
error and of the signed surface preview S = Kp e + Ki int(e) + Kd e' (so the derivative term,
the noisiest part of S on an estimated state, is filtered with it). Filtering before the
magnitude matters: zero-mean estimation noise averages out in LP(S), while |S| rectifies it into
a positive bias (0.8 sigma for white noise) that would lift the gains off their ZR/VS sets and
let the noise schedule the controller. Only the schedulers' inputs are filtered; the law itself
sees the same e, e', S as the fixed-gain STSMC, so the two differ only in their gains.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

from flightcore.control.cascade import CascadeController
from flightcore.control.gains import AXES, StsmcAxisGains
from flightcore.fuzzy.config import FuzzyConfig, SchedulingFilter
from flightcore.fuzzy.schedule import FuzzyGainSchedule, make_gains
from flightcore.params import VehicleParams

NAME = "fuzzy-stsmc"
_OUTER = 3  # AXES[:3] run in the outer loop, AXES[3:] in the inner loop


def lowpass_gain(tau_s: float, rate_hz: float) -> float:
    """Per-tick gain a of y += a (x - y): a first-order low-pass, time constant tau_s, sampled
    at rate_hz (a = 1: no filter)."""
    dt = 1.0 / rate_hz
    return 1.0 if tau_s <= 0.0 else dt / (tau_s + dt)


class FuzzyStsmcController(CascadeController):
    """STSMC cascade whose gains come from the fuzzy schedule, fed noise-aware inputs."""

    def __init__(
        self, params: VehicleParams, schedule: FuzzyGainSchedule, scheduling: SchedulingFilter, **options: Any
    ) -> None:
        self.scheduling = scheduling
        super().__init__(params, "stsmc", gain_schedule=schedule, **options)

    def _reset_laws(self) -> None:
        super()._reset_laws()
        f = self.scheduling
        a_out = lowpass_gain(f.outer_tau_s, self.outer_rate_hz)
        a_in = lowpass_gain(f.inner_tau_s, self.inner_rate_hz)
        self._alpha = [a_out if i < _OUTER else a_in for i in range(len(AXES))]
        self._e_lp: list[float | None] = [None] * len(AXES)  # starts at the first sample
        self._s_lp = [0.0] * len(AXES)
        # The schedulers of each axis, looked up once instead of in `FuzzyGainSchedule.gains`
        # every tick; any other schedule (a subclass, a test's recorder) is asked through gains.
        sched = self.gain_schedule
        self._evaluators = [sched.evaluators(a) for a in AXES] if type(sched) is FuzzyGainSchedule else None

    def _axis_gains(self, i: int, e: float, e_dot: float) -> StsmcAxisGains:
        """Gains for axis i this tick from |LP(e)| and |LP(S)| (module docstring)."""
        axis = AXES[i]
        s = self._axes[i].surface_preview(self._g[i], e, e_dot)
        a = self._alpha[i]
        e_lp = self._e_lp[i]
        if e_lp is None:
            e_lp, s_lp = e, s
        else:
            e_lp += a * (e - e_lp)
            s_lp = self._s_lp[i] + a * (s - self._s_lp[i])
        self._e_lp[i], self._s_lp[i] = e_lp, s_lp
        if self._evaluators is not None:  # = gain_schedule.gains(axis, |e_lp|, |s_lp|, ...)
            pid, st = self._evaluators[i]
            kp, ki, kd = pid(abs(e_lp))
            k1, k2 = st(abs(s_lp))
            g = make_gains(kp, ki, kd, k1, k2)
        else:
            # fuzzy-stsmc: always an STSMC with its fuzzy schedule (make_fuzzy_stsmc builds it so)
            g = cast(FuzzyGainSchedule, self.gain_schedule).gains(
                axis, abs(e_lp), abs(s_lp), cast(StsmcAxisGains, self.base_gains[axis])
            )
        if not g.kd > 0.0:  # docs/thesis.md slip 4: every law divides by Kd
            raise ValueError(f"gain schedule gave kd = {g.kd!r} for axis {axis} (must be > 0)")
        self._g[i] = g
        return g


def make_fuzzy_stsmc(
    params: VehicleParams, *, fuzzy_ranges: str | Path | FuzzyConfig | None = None, **options: Any
) -> CascadeController:
    """STSMC cascade + fuzzy gain schedule. `fuzzy_ranges`: a ranges TOML path or a config
    (default: flightcore/fuzzy/ranges.toml); other options go to `CascadeController`."""
    options.pop("law", None)
    if options.get("gain_schedule") is not None:
        raise ValueError(f"{NAME}: the gain schedule is the fuzzy one; do not pass gain_schedule")
    options.pop("gain_schedule", None)
    if isinstance(fuzzy_ranges, FuzzyConfig):
        schedule = FuzzyGainSchedule(fuzzy_ranges)
    else:
        schedule = FuzzyGainSchedule(ranges_path=fuzzy_ranges)
    options.setdefault("name", NAME)
    return FuzzyStsmcController(params, schedule, schedule.config.scheduling, **options)
