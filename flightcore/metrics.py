"""Tracking and control-quality metrics from logged arrays (numpy; run once per flight).

Axes: x, y, z (m) and phi, theta, psi (rad); angle errors are wrapped to (-pi, pi] first.
Integrals use the trapezoidal rule over the logged time stamps, and time in ITAE is measured from
the first sample (t - t[0]), so a log starting at t = 0 gives the textbook ITAE (Table 6.2).

* ITAE = int (t - t0) |e| dt, IAE = int |e| dt, RMSE = sqrt(mean(e^2)) over the samples (the loop
  logs at a fixed rate), max error = max |e|.
* Control effort per input U_i: ``square_integral`` = int U_i^2 dt — this is what we call
  "effort" (the quadratic control cost) — and ``abs_integral`` = int |U_i| dt. U1 includes the
  thrust that carries the weight, so its effort is dominated by m g.
* Chattering per input: ``tv_per_s`` = total variation sum |U[k+1] - U[k]| divided by the
  logged duration (units of U per second); ``hf_power_share`` = the share of the signal's power
  above `cutoff_hz` (10 Hz): the signal is put on a uniform grid (linear interpolation if the
  stamps are uneven), linearly detrended (so a ramp or offset is not counted), and its FFT
  power |X(f)|^2 summed over f > cutoff divided by the sum over f > 0. 0 for a signal that is
  exactly linear (no power left).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flightcore.rotations import wrap_angle_array

AXES = ("x", "y", "z", "phi", "theta", "psi")
INPUTS = ("u1", "u2", "u3", "u4")
HF_CUTOFF_HZ = 10.0

FloatArray = NDArray[np.float64]


def _as_time(t_s: ArrayLike) -> FloatArray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"time stamps: need a 1-D array of at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("time stamps: contain NaN or inf")
    if not np.all(np.diff(t) > 0.0):
        raise ValueError("time stamps: must be strictly increasing")
    return t


def _as_signal(name: str, x: ArrayLike, n: int) -> FloatArray:
    a = np.asarray(x, dtype=float)
    if a.shape[0] != n:
        raise ValueError(f"{name}: {a.shape[0]} samples but {n} time stamps")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def tracking_error(actual: ArrayLike, reference: ArrayLike) -> FloatArray:
    """reference - actual, N x 6 (x, y, z, phi, theta, psi); angle columns wrapped."""
    act = np.asarray(actual, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if act.ndim != 2 or act.shape[1] != 6 or ref.shape != act.shape:
        raise ValueError(f"actual and reference must both be N x 6, got {act.shape} and {ref.shape}")
    e: FloatArray = ref - act
    e[:, 3:] = wrap_angle_array(e[:, 3:])
    return e


def _out(x: Any) -> FloatArray | float:
    """A float for one signal, an array (one value per column) for several."""
    a = np.asarray(x, dtype=float)
    return float(a) if a.ndim == 0 else a


def _trapz(y: FloatArray, t: FloatArray) -> FloatArray | float:
    dt = np.diff(t)
    return _out(np.tensordot(dt, 0.5 * (y[1:] + y[:-1]), axes=(0, 0)))


def itae(t_s: ArrayLike, error: ArrayLike) -> FloatArray | float:
    """int (t - t0) |e| dt (per column for a 2-D error)."""
    t = _as_time(t_s)
    e = _as_signal("error", error, t.size)
    w = (t - t[0]).reshape((-1,) + (1,) * (e.ndim - 1))
    return _trapz(w * np.abs(e), t)


def iae(t_s: ArrayLike, error: ArrayLike) -> FloatArray | float:
    """int |e| dt (per column)."""
    t = _as_time(t_s)
    return _trapz(np.abs(_as_signal("error", error, t.size)), t)


def rmse(error: ArrayLike) -> FloatArray | float:
    """sqrt(mean(e^2)) over samples (per column)."""
    e = np.asarray(error, dtype=float)
    return _out(np.sqrt(np.mean(e * e, axis=0)))


def max_abs_error(error: ArrayLike) -> FloatArray | float:
    """max |e| (per column)."""
    return _out(np.max(np.abs(np.asarray(error, dtype=float)), axis=0))


def integral_abs(t_s: ArrayLike, u: ArrayLike) -> FloatArray | float:
    """int |U| dt (per column)."""
    t = _as_time(t_s)
    return _trapz(np.abs(_as_signal("u", u, t.size)), t)


def integral_square(t_s: ArrayLike, u: ArrayLike) -> FloatArray | float:
    """int U^2 dt (per column): the control effort."""
    t = _as_time(t_s)
    uu = _as_signal("u", u, t.size)
    return _trapz(uu * uu, t)


def total_variation_per_s(t_s: ArrayLike, u: ArrayLike) -> FloatArray | float:
    """sum |U[k+1] - U[k]| / (t[-1] - t[0]) (per column)."""
    t = _as_time(t_s)
    uu = _as_signal("u", u, t.size)
    return _out(np.sum(np.abs(np.diff(uu, axis=0)), axis=0) / (t[-1] - t[0]))


def hf_power_share(t_s: ArrayLike, u: ArrayLike, cutoff_hz: float = HF_CUTOFF_HZ) -> float:
    """Share of the detrended signal's FFT power above cutoff_hz (module docstring)."""
    t = _as_time(t_s)
    x = _as_signal("u", u, t.size)
    if x.ndim != 1:
        raise ValueError(f"hf_power_share takes one signal, got shape {x.shape}")
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=0.0):
        grid = np.linspace(t[0], t[-1], t.size)
        x = np.interp(grid, t, x)
    fs = (t.size - 1) / (t[-1] - t[0])
    if fs / 2.0 <= cutoff_hz:
        raise ValueError(
            f"hf_power_share: sampled at {fs:.3g} Hz, cannot see power above "
            f"{cutoff_hz:g} Hz (needs > {2 * cutoff_hz:g} Hz)"
        )
    k = np.arange(x.size, dtype=float)
    slope, intercept = np.polyfit(k, x, 1)
    resid = x - (slope * k + intercept)
    power = np.abs(np.fft.rfft(resid)) ** 2
    freq = np.fft.rfftfreq(x.size, d=1.0 / fs)
    total = float(np.sum(power[freq > 0.0]))
    # relative floor: a perfectly linear signal leaves only rounding noise
    if total <= 1e-24 * max(1.0, float(np.sum(x * x))):
        return 0.0
    return float(np.sum(power[freq > cutoff_hz]) / total)


@dataclass(frozen=True, slots=True)
class Metrics:
    """One flight's metrics; maps are keyed by AXES (errors) or INPUTS (u1..u4)."""

    itae: Mapping[str, float]
    iae: Mapping[str, float]
    rmse: Mapping[str, float]
    max_error: Mapping[str, float]
    chattering: Mapping[str, Mapping[str, float]]  # input -> {tv_per_s, hf_power_share}
    effort: Mapping[str, Mapping[str, float]]  # input -> {square_integral, abs_integral}
    duration_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "itae": dict(self.itae),
            "iae": dict(self.iae),
            "rmse": dict(self.rmse),
            "max_error": dict(self.max_error),
            "chattering": {k: dict(v) for k, v in self.chattering.items()},
            "effort": {k: dict(v) for k, v in self.effort.items()},
            "duration_s": self.duration_s,
        }


def compute_metrics(
    t_s: ArrayLike, actual: ArrayLike, reference: ArrayLike, u: ArrayLike, hf_cutoff_hz: float = HF_CUTOFF_HZ
) -> Metrics:
    """Metrics from a log: t (N), actual and reference (N x 6: x, y, z, phi, theta, psi),
    u (N x 4: U1 N, U2..U4 N m)."""
    t = _as_time(t_s)
    act = _as_signal("actual", actual, t.size)
    ref = _as_signal("reference", reference, t.size)
    uu = _as_signal("u", u, t.size)
    if uu.ndim != 2 or uu.shape[1] != 4:
        raise ValueError(f"u must be N x 4 (U1..U4), got {uu.shape}")
    e = tracking_error(act, ref)

    def per_axis(v: FloatArray | float) -> dict[str, float]:
        return {a: float(x) for a, x in zip(AXES, np.atleast_1d(v))}

    # 2-D signals: every metric is per column (np.atleast_1d only says so to the type checker)
    tv = np.atleast_1d(total_variation_per_s(t, uu))
    sq = np.atleast_1d(integral_square(t, uu))
    ab = np.atleast_1d(integral_abs(t, uu))
    chattering = {
        name: {"tv_per_s": float(tv[i]), "hf_power_share": hf_power_share(t, uu[:, i], hf_cutoff_hz)}
        for i, name in enumerate(INPUTS)
    }
    effort = {
        name: {"square_integral": float(sq[i]), "abs_integral": float(ab[i])} for i, name in enumerate(INPUTS)
    }
    return Metrics(
        itae=per_axis(itae(t, e)),
        iae=per_axis(iae(t, e)),
        rmse=per_axis(rmse(e)),
        max_error=per_axis(max_abs_error(e)),
        chattering=chattering,
        effort=effort,
        duration_s=float(t[-1] - t[0]),
    )
