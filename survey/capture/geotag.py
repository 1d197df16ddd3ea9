"""Geotags at the trigger time: pose history interpolation and the clock maps between the camera,
the companion and the autopilot.

Three clocks meet in a capture:

- the autopilot's boot clock (`time_boot_ms` of GLOBAL_POSITION_INT / ATTITUDE, `time_usec` of
  CAMERA_TRIGGER) — poses are kept on it;
- the companion's monotonic clock — when we pressed the shutter (IMAGE_START_CAPTURE, plan points);
  mapped to boot time with TIMESYNC (mavlink-devguide `services/timesync.md`: we send tc1 = 0 and
  ts1 = our time; the autopilot answers tc1 = its time; offset = tc1 - (ts1 + now) / 2, the round trip
  is the uncertainty; the sample with the shortest round trip in a sliding window wins);
- UTC — from the autopilot's SYSTEM_TIME (time_unix_usec with its time_boot_ms), else ours.

A pose is interpolated linearly in position and spherically (slerp) in attitude between the two
samples around the trigger time; a trigger outside the history (link lost) gets the nearest sample
and an accuracy that grows with the gap, and says so in its `source`.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from datetime import UTC, datetime

from flightcore.rotations import euler_from_unit_quaternion

# Horizontal speed bound used to widen the accuracy of a pose extrapolated over a gap (m/s); a
# survey multicopter flies at 2-5 m/s.
GAP_SPEED_BOUND_M_S = 5.0
MAX_INTERPOLATION_GAP_S = 0.5  # two samples further apart than this are a dropout, not a stream


@dataclass(frozen=True, slots=True)
class Pose:
    """A vehicle pose on the autopilot's boot clock. Degrees, metres; quaternion w, x, y, z (NED/FRD)."""

    time_boot_s: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    relative_alt_m: float
    q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    vn_m_s: float = 0.0
    ve_m_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Geotag:
    """Where a photo was taken, how we know and how well (1-sigma-ish bounds, metres)."""

    pose: Pose
    source: str  # e.g. "GLOBAL_POSITION_INT+ATTITUDE interpolated at CAMERA_TRIGGER time"
    accuracy_h_m: float
    accuracy_v_m: float
    gap_s: float  # distance in time to the nearest pose sample

    @property
    def roll_pitch_yaw_deg(self) -> tuple[float, float, float]:
        return euler_deg(self.pose.q_wxyz)


def euler_deg(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) degrees, ZYX, yaw in [0, 360) clockwise from North, from w, x, y, z."""
    roll, pitch, yaw = euler_from_unit_quaternion(*q)
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw) % 360.0


def slerp(a: tuple[float, ...], b: tuple[float, ...], u: float) -> tuple[float, float, float, float]:
    dot = sum(x * y for x, y in zip(a, b))
    if dot < 0.0:  # the short way round
        b, dot = tuple(-v for v in b), -dot
    if dot > 0.9995:
        out = [x + u * (y - x) for x, y in zip(a, b)]
    else:
        th = math.acos(dot)
        s = math.sin(th)
        wa, wb = math.sin((1 - u) * th) / s, math.sin(u * th) / s
        out = [wa * x + wb * y for x, y in zip(a, b)]
    n = math.sqrt(sum(v * v for v in out))
    return tuple(v / n for v in out)  # type: ignore[return-value]


class PoseHistory:
    """Pose samples on the boot clock (kept in time order, bounded), interpolated on demand.

    Position and attitude arrive in separate messages (GLOBAL_POSITION_INT, ATTITUDE[_QUATERNION]);
    each is kept in its own series and interpolated at the same time."""

    def __init__(
        self,
        max_samples: int = 30_000,
        base_accuracy_h_m: float = 0.5,
        base_accuracy_v_m: float = 1.0,
        name: str = "GLOBAL_POSITION_INT+ATTITUDE",
    ) -> None:
        self.max_samples = max_samples
        self.base_accuracy_h_m = base_accuracy_h_m
        self.base_accuracy_v_m = base_accuracy_v_m
        self.name = name
        self._pt: list[float] = []
        self._pos: list[tuple[float, float, float, float, float, float]] = []
        self._at: list[float] = []
        self._att: list[tuple[float, float, float, float]] = []

    def __len__(self) -> int:
        return len(self._pt)

    @property
    def last_time_s(self) -> float:
        return self._pt[-1] if self._pt else -math.inf

    def add_position(
        self, t_s: float, lat: float, lon: float, alt: float, rel: float, vn: float = 0.0, ve: float = 0.0
    ) -> None:
        if not all(math.isfinite(v) for v in (t_s, lat, lon, alt, rel)):
            return
        _insert(self._pt, self._pos, t_s, (lat, lon, alt, rel, vn, ve), self.max_samples)

    def add_attitude(self, t_s: float, q_wxyz: tuple[float, float, float, float]) -> None:
        if not math.isfinite(t_s) or not all(math.isfinite(v) for v in q_wxyz):
            return
        _insert(self._at, self._att, t_s, tuple(q_wxyz), self.max_samples)

    def at(self, t_s: float, trigger: str = "trigger") -> Geotag | None:
        """The pose at boot time `t_s`, or None with no position at all."""
        if not self._pt:
            return None
        (lat, lon, alt, rel, vn, ve), gap = _interp_pos(self._pt, self._pos, t_s)
        q = _interp_att(self._at, self._att, t_s) if self._att else (1.0, 0.0, 0.0, 0.0)
        pose = Pose(t_s, lat, lon, alt, rel, q, vn, ve)
        if gap <= MAX_INTERPOLATION_GAP_S:
            src = f"{self.name} interpolated at {trigger} time"
            acc_h, acc_v = self.base_accuracy_h_m, self.base_accuracy_v_m
        else:
            src = (
                f"{self.name} nearest sample, {gap:.1f} s from {trigger} time "
                f"(no autopilot position then: link lost?)"
            )
            acc_h = self.base_accuracy_h_m + GAP_SPEED_BOUND_M_S * gap
            acc_v = self.base_accuracy_v_m + 1.0 * gap
        return Geotag(pose, src, acc_h, acc_v, gap)


def _insert(ts: list[float], vals: list, t: float, v, cap: int) -> None:
    if ts and t <= ts[-1]:
        if t == ts[-1]:
            return  # the same message on two links
        i = bisect.bisect_left(ts, t)
        if i < len(ts) and ts[i] == t:
            return
        ts.insert(i, t)
        vals.insert(i, v)
    else:
        ts.append(t)
        vals.append(v)
    if len(ts) > cap:
        del ts[: len(ts) - cap]
        del vals[: len(vals) - cap]


def _interp_pos(ts: list[float], vals: list, t: float):
    i = bisect.bisect_left(ts, t)
    if i <= 0:
        return vals[0], ts[0] - t
    if i >= len(ts):
        return vals[-1], t - ts[-1]
    t0, t1 = ts[i - 1], ts[i]
    gap = min(t - t0, t1 - t) if t1 - t0 > MAX_INTERPOLATION_GAP_S else 0.0
    u = (t - t0) / (t1 - t0)
    a, b = vals[i - 1], vals[i]
    return tuple(x + u * (y - x) for x, y in zip(a, b)), gap


def _interp_att(ts: list[float], vals: list, t: float):
    i = bisect.bisect_left(ts, t)
    if i <= 0:
        return vals[0]
    if i >= len(ts):
        return vals[-1]
    t0, t1 = ts[i - 1], ts[i]
    return slerp(vals[i - 1], vals[i], (t - t0) / (t1 - t0))


class ClockMap:
    """Companion monotonic clock <-> autopilot boot clock (TIMESYNC) and boot -> UTC (SYSTEM_TIME).

    boot = boot_ref + rate * (mono - mono_ref): the reference is the recent exchange with the shortest
    round trip; `rate` is fitted between the best early and the best recent exchange of the window
    (1.0 for a real autopilot; a lockstep simulator at --speed 3 runs its clock 3x as fast)."""

    WINDOW = 40  # TIMESYNC exchanges kept (one a second)
    MIN_SPAN_S = 3.0  # companion seconds between the two exchanges a rate is fitted from

    def __init__(self) -> None:
        self._samples: list[tuple[float, float, float]] = []  # (mono mid s, boot s, round trip s)
        self._last_boot: tuple[float, float] | None = None
        self.boot_to_unix_s: float | None = None
        self.utc_source = "companion clock (no SYSTEM_TIME from the autopilot yet)"

    def add_timesync(self, sent_mono_s: float, received_mono_s: float, autopilot_boot_s: float) -> None:
        rtt = received_mono_s - sent_mono_s
        if rtt < 0 or not math.isfinite(autopilot_boot_s):
            return
        self._samples.append((0.5 * (sent_mono_s + received_mono_s), autopilot_boot_s, rtt))
        del self._samples[: max(0, len(self._samples) - self.WINDOW)]

    def add_boot_sample(self, mono_s: float, autopilot_boot_s: float) -> None:
        """A message stamped `autopilot_boot_s` received at `mono_s` (50 Hz GLOBAL_POSITION_INT): the
        freshest anchor for "the autopilot's time now" (off by the one-way link latency, ~1 ms on a
        companion's UDP link, ~10 ms on 57600 baud serial); TIMESYNC supplies the rate and the fallback."""
        if self._last_boot is None or autopilot_boot_s >= self._last_boot[1]:
            self._last_boot = (mono_s, autopilot_boot_s)
        if not self._samples or self._samples[-1][2] >= 0.05:
            self.add_timesync(mono_s - 0.05, mono_s, autopilot_boot_s + 0.025)

    def add_system_time(self, time_unix_usec: int, time_boot_ms: int) -> None:
        if time_unix_usec > 0:
            self.boot_to_unix_s = time_unix_usec / 1e6 - time_boot_ms / 1e3
            self.utc_source = "autopilot SYSTEM_TIME"

    @property
    def synced(self) -> bool:
        return bool(self._samples)

    @property
    def uncertainty_s(self) -> float:
        return 0.5 * min(r for _, _, r in self._samples) if self._samples else math.inf

    def _fit(self) -> tuple[float, float, float]:
        s = self._samples
        k = max(1, min(5, len(s) // 4))
        ref = min(s[-k:], key=lambda x: x[2])
        early = min(s[:k], key=lambda x: x[2])
        span = ref[0] - early[0]
        rate = (ref[1] - early[1]) / span if span >= self.MIN_SPAN_S else 1.0
        if not 0.01 < rate < 1000.0:
            rate = 1.0
        return ref[0], ref[1], rate

    @property
    def rate(self) -> float:
        return self._fit()[2] if self._samples else 1.0

    def boot_of_mono(self, mono_s: float) -> float:
        if not self._samples:
            return math.nan
        m0, b0, rate = self._fit()
        if self._last_boot is not None and abs(mono_s - self._last_boot[0]) < 0.5:
            m0, b0 = self._last_boot
        return b0 + rate * (mono_s - m0)

    def unix_of_boot(self, boot_s: float, fallback_unix_s: float) -> float:
        if self.boot_to_unix_s is None:
            return fallback_unix_s
        return boot_s + self.boot_to_unix_s


def iso_utc(unix_s: float) -> str:
    return datetime.fromtimestamp(unix_s, UTC).isoformat(timespec="milliseconds")
