"""Deterministic lockstep scheduler: one simulated clock, every task at an integer multiple of a tick.

The simulated clock counts integer ticks (1 ms by default, the plant's rate), never accumulated
floats, so a task at 250 Hz runs on exactly the same ticks in every run. Tasks that are due on the
same tick run in the order they were added: the app adds them in causal order (sensors sample the
plant at t, the estimator fuses them, MAVLink is served, the commander and controller compute the
command, the log records, and only then the plant integrates from t to t + dt).

Wall time enters only through a `Pacer`, at the edge: it sleeps so that the simulated clock runs at
`speed` times wall time, and it is consulted every few milliseconds of simulated time rather than
every tick. Pacing changes *when* ticks happen on the wall clock, never *what* they compute, so
the same seed gives the same log at any speed (datagrams from the outside world are the only
input that depends on wall time).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

# A task receives the simulated time in seconds (tick * tick_s, computed from the integer tick).
TaskFn = Callable[[float], None]


@dataclass(frozen=True, slots=True)
class Task:
    """A periodic job: runs on every tick where (tick - offset_ticks) % period_ticks == 0."""

    name: str
    period_ticks: int
    offset_ticks: int
    fn: TaskFn


class LockstepScheduler:
    """Integer-tick simulated clock with periodic tasks run in a fixed order."""

    def __init__(self, tick_s: float = 1e-3) -> None:
        if not (isinstance(tick_s, (int, float)) and math.isfinite(tick_s) and tick_s > 0.0):
            raise ValueError(f"tick_s must be a positive number of seconds, got {tick_s!r}")
        self.tick_s = float(tick_s)
        self.tick = 0
        self._tasks: list[Task] = []
        # Per tick, the callables due: precomputed over one hyper-period so the hot loop is a
        # list lookup instead of a modulo per task.
        self._schedule: list[tuple[TaskFn, ...]] | None = None

    # -- configuration ------------------------------------------------------------------------
    def period_ticks(self, rate_hz: float) -> int:
        """Ticks per period for `rate_hz`; the rate must divide the tick rate exactly."""
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate must be a positive number of Hz, got {rate_hz!r}")
        ratio = 1.0 / (rate_hz * self.tick_s)
        period = round(ratio)
        if period < 1 or abs(ratio - period) > 1e-9 * max(1.0, ratio):
            tick_hz = 1.0 / self.tick_s
            raise ValueError(f"rate {rate_hz:g} Hz is not the tick rate {tick_hz:g} Hz divided by an integer")
        return period

    def add(self, name: str, rate_hz: float, fn: TaskFn, offset_ticks: int = 0) -> Task:
        """Add a periodic task; tasks due on the same tick run in the order they were added."""
        if any(t.name == name for t in self._tasks):
            raise ValueError(f"task {name!r} already scheduled")
        period = self.period_ticks(rate_hz)
        if not 0 <= offset_ticks < period:
            raise ValueError(f"task {name!r}: offset_ticks must be in [0, {period}), got {offset_ticks}")
        task = Task(name, period, offset_ticks, fn)
        self._tasks.append(task)
        self._schedule = None
        return task

    @property
    def tasks(self) -> tuple[Task, ...]:
        return tuple(self._tasks)

    def describe(self) -> list[tuple[str, float, int]]:
        """(name, rate_hz, period_ticks) per task, in run order."""
        return [(t.name, 1.0 / (t.period_ticks * self.tick_s), t.period_ticks) for t in self._tasks]

    def _build(self) -> list[tuple[TaskFn, ...]]:
        hyper = 1
        for t in self._tasks:
            hyper = hyper * t.period_ticks // math.gcd(hyper, t.period_ticks)
        if hyper > 100_000:
            raise ValueError(f"task periods give a hyper-period of {hyper} ticks; use commensurate rates")
        return [
            tuple(t.fn for t in self._tasks if (k - t.offset_ticks) % t.period_ticks == 0)
            for k in range(hyper)
        ]

    # -- running --------------------------------------------------------------------------------
    @property
    def now_s(self) -> float:
        return self.tick * self.tick_s

    def step(self) -> None:
        """Run the tasks due at the current tick, then advance the clock by one tick."""
        schedule = self._schedule
        if schedule is None:
            schedule = self._schedule = self._build()
        t_s = self.tick * self.tick_s
        for fn in schedule[self.tick % len(schedule)]:
            fn(t_s)
        self.tick += 1

    def run(self, n_ticks: int) -> None:
        """Run `n_ticks` ticks without pacing (as fast as the CPU allows)."""
        schedule = self._schedule
        if schedule is None:
            schedule = self._schedule = self._build()
        n = len(schedule)
        tick_s = self.tick_s
        for _ in range(n_ticks):
            tick = self.tick
            t_s = tick * tick_s
            for fn in schedule[tick % n]:
                fn(t_s)
            self.tick = tick + 1

    def run_until(
        self,
        t_end_s: float,
        pacer: Pacer | None = None,
        should_stop: Callable[[], bool] = lambda: False,
        chunk_ticks: int = 4,
    ) -> None:
        """Run until the clock reaches `t_end_s` (inf = forever) or `should_stop()` is true.

        Ticks run in chunks of `chunk_ticks`; between chunks the pacer (if any) sleeps and the
        stop flag is read, so neither costs anything inside a chunk.
        """
        if chunk_ticks < 1:
            raise ValueError("chunk_ticks must be >= 1")
        end_tick = math.inf if math.isinf(t_end_s) else round(t_end_s / self.tick_s)
        if pacer is not None:
            pacer.start(self.now_s)
        while self.tick < end_tick and not should_stop():
            n = chunk_ticks if math.isinf(end_tick) else int(min(chunk_ticks, end_tick - self.tick))
            self.run(n)
            if pacer is not None:
                pacer.wait_until(self.now_s)


class Pacer:
    """Holds the simulated clock at `speed` x wall time by sleeping; speed 0 = never sleep.

    If the simulation falls behind (it cannot run that fast), the pacer does not try to catch up
    in a burst once it can: after `max_lag_s` of wall lag it re-anchors, so clients never see a
    flood of stale telemetry. `achieved_speed()` reports the real-time factor actually reached.
    """

    def __init__(
        self,
        speed: float,
        max_lag_s: float = 0.25,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed >= 0.0):
            raise ValueError(f"speed must be a finite number >= 0 (0 = as fast as possible), got {speed!r}")
        self.speed = float(speed)
        self.max_lag_s = max_lag_s
        self._clock = clock
        self._sleep = sleep
        self._wall0 = 0.0
        self._sim0 = 0.0
        self._wall_start = 0.0
        self._sim_start = 0.0
        self.lag_events = 0

    def start(self, sim_now_s: float) -> None:
        self._wall0 = self._wall_start = self._clock()
        self._sim0 = self._sim_start = sim_now_s

    def wait_until(self, sim_now_s: float) -> None:
        if self.speed == 0.0:
            return
        target = self._wall0 + (sim_now_s - self._sim0) / self.speed
        now = self._clock()
        ahead = target - now
        if ahead > 0.0:
            self._sleep(ahead)
        elif -ahead > self.max_lag_s:
            # Too slow for the requested speed: re-anchor instead of bursting later.
            self._wall0, self._sim0 = now, sim_now_s
            self.lag_events += 1

    def achieved_speed(self, sim_now_s: float) -> float:
        """Simulated seconds per wall second since start()."""
        wall = self._clock() - self._wall_start
        return (sim_now_s - self._sim_start) / wall if wall > 0.0 else math.inf
