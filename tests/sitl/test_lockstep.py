"""The lockstep scheduler: integer-tick clock, exact rates, causal order, pacing only at the edge."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.lockstep import LockstepScheduler, Pacer


def test_rates_run_on_exact_ticks_in_registration_order():
    sched = LockstepScheduler(1e-3)
    calls: list[tuple[str, float]] = []
    sched.add("sensors", 250.0, lambda t: calls.append(("sensors", t)))
    sched.add("control", 1000.0, lambda t: calls.append(("control", t)))
    sched.add("mavlink", 250.0, lambda t: calls.append(("mavlink", t)), offset_ticks=2)
    sched.run(8)
    assert [c for c in calls if c[0] == "sensors"] == [("sensors", 0.0), ("sensors", 0.004)]
    assert [c[1] for c in calls if c[0] == "mavlink"] == [0.002, 0.006]
    assert len([c for c in calls if c[0] == "control"]) == 8
    # Same tick: registration order (sensors before control).
    assert calls[0] == ("sensors", 0.0) and calls[1] == ("control", 0.0)
    assert sched.tick == 8 and sched.now_s == pytest.approx(0.008)


def test_clock_has_no_float_drift_over_a_long_run():
    sched = LockstepScheduler(1e-3)
    seen: list[float] = []
    sched.add("1hz", 1.0, seen.append)
    sched.run(200_001)
    # 200 s of 1 ms ticks: the 1 Hz task fires at exactly k seconds (k * 1000 * 1e-3).
    assert len(seen) == 201
    assert seen[-1] == 200.0


@pytest.mark.parametrize("rate", [0.0, -5.0, math.nan, math.inf, 300.0, 3000.0])
def test_rates_that_do_not_divide_the_tick_are_refused(rate):
    sched = LockstepScheduler(1e-3)
    with pytest.raises(ValueError, match="rate"):
        sched.add("bad", rate, lambda t: None)


def test_duplicate_names_and_bad_offsets_are_refused():
    sched = LockstepScheduler(1e-3)
    sched.add("a", 100.0, lambda t: None)
    with pytest.raises(ValueError, match="already"):
        sched.add("a", 100.0, lambda t: None)
    with pytest.raises(ValueError, match="offset"):
        sched.add("b", 100.0, lambda t: None, offset_ticks=10)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.sampled_from([1000.0, 500.0, 250.0, 200.0, 100.0, 50.0, 10.0, 1.0]), min_size=1, max_size=5),
    st.integers(1, 3000),
)
def test_each_task_runs_floor_ceil_of_rate_times_duration(rates, n_ticks):
    sched = LockstepScheduler(1e-3)
    counts = [0] * len(rates)
    for i, r in enumerate(rates):

        def bump(t, i=i):
            counts[i] += 1

        sched.add(f"t{i}", r, bump)
    sched.run(n_ticks)
    for r, c in zip(rates, counts):
        period = round(1000.0 / r)
        assert c == -(-n_ticks // period)  # ticks 0, period, 2 period, ... < n_ticks


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0
        self.slept: list[float] = []

    def clock(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.slept.append(dt)
        self.t += dt


def test_pacer_holds_the_requested_speed_with_sleeps():
    fake = FakeClock()
    pacer = Pacer(10.0, clock=fake.clock, sleep=fake.sleep)
    sched = LockstepScheduler(1e-3)
    sched.add("noop", 1000.0, lambda t: None)
    sched.run_until(2.0, pacer=pacer, chunk_ticks=4)
    # 2 s simulated at 10x = 0.2 s of wall time, all of it slept (the fake CPU is infinitely fast).
    assert sum(fake.slept) == pytest.approx(0.2, rel=1e-9)
    assert pacer.achieved_speed(sched.now_s) == pytest.approx(10.0, rel=1e-9)


def test_pacer_reanchors_instead_of_bursting_when_too_slow():
    fake = FakeClock()
    pacer = Pacer(1.0, max_lag_s=0.25, clock=fake.clock, sleep=fake.sleep)
    pacer.start(0.0)
    fake.t += 1.0  # the CPU stalled for a second
    pacer.wait_until(0.004)
    assert pacer.lag_events == 1 and not fake.slept
    pacer.wait_until(0.008)  # now anchored at the stall: 4 ms ahead, so it sleeps 4 ms
    assert fake.slept == [pytest.approx(0.004)]


def test_speed_zero_never_sleeps_and_bad_speeds_are_refused():
    fake = FakeClock()
    pacer = Pacer(0.0, clock=fake.clock, sleep=fake.sleep)
    pacer.start(0.0)
    pacer.wait_until(100.0)
    assert not fake.slept
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="speed"):
            Pacer(bad)


def test_run_until_stops_on_flag_between_chunks():
    sched = LockstepScheduler(1e-3)
    n = [0]

    def count(t):
        n[0] += 1

    sched.add("count", 1000.0, count)
    sched.run_until(math.inf, should_stop=lambda: n[0] >= 10, chunk_ticks=4)
    assert n[0] == 12  # stops at the first chunk boundary after the flag rises
