"""Trajectories: thesis formulas, derivatives consistent, waypoint tables, from_path timing."""

import math

import pytest

from flightcore.ports import Trajectory
from flightcore.rotations import wrap_angle
from flightcore.trajectory import (
    TABLE_6_1,
    Hover,
    SpiralCylinder,
    SpiralInfinity,
    Step,
    Waypoint,
    WaypointTrajectory,
    square_survey,
)

ALL = [Hover(), Step(), SpiralInfinity(), SpiralCylinder(), square_survey()]


@pytest.mark.parametrize("traj", ALL, ids=lambda t: type(t).__name__)
def test_is_a_trajectory(traj):
    assert isinstance(traj, Trajectory)
    assert traj.duration_s > 0


def test_spirals_match_chapter_6():
    for t in (0.0, 0.7, 3.0, 12.0):
        r = SpiralInfinity().sample(t)
        assert r.position_m == pytest.approx((1 - math.cos(t), 0.5 * math.sin(2 * t), t))
        assert r.yaw_rad == 0.0
        r = SpiralCylinder().sample(t)
        assert r.position_m == pytest.approx((1 - math.cos(t), math.sin(t), t))
        assert r.yaw_rad == pytest.approx(math.sin(t))


def _fd_check(traj, t, h=1e-5):
    """velocity, acceleration, jerk (and yaw rates) are derivatives of the level below."""
    a, b = traj.sample(t - h), traj.sample(t + h)
    r = traj.sample(t)
    for lo, hi in (
        ("position_m", "velocity_m_s"),
        ("velocity_m_s", "acceleration_m_s2"),
        ("acceleration_m_s2", "jerk_m_s3"),
    ):
        fd = [(y - x) / (2 * h) for x, y in zip(getattr(a, lo), getattr(b, lo))]
        assert fd == pytest.approx(list(getattr(r, hi)), rel=1e-5, abs=1e-5), (t, lo)
    assert (b.yaw_rad - a.yaw_rad) / (2 * h) == pytest.approx(r.yaw_rate_rad_s, abs=1e-5)
    assert (b.yaw_rate_rad_s - a.yaw_rate_rad_s) / (2 * h) == pytest.approx(r.yaw_acc_rad_s2, abs=1e-5)


@pytest.mark.parametrize(
    "traj", [SpiralInfinity(), SpiralCylinder(), square_survey()], ids=lambda t: type(t).__name__
)
def test_derivatives_are_consistent(traj):
    for t in (0.4, 1.3, 5.0, 20.0, 37.2, 100.0, 198.9):
        if t < traj.duration_s and not any(abs(t - w[0]) < 1e-3 for w in TABLE_6_1):
            _fd_check(traj, t)


def test_square_survey_hits_table_6_1_at_rest():
    tr = square_survey()
    assert tr.duration_s == 200.0
    assert len(tr.segments) == 8
    for t, x, y, z in TABLE_6_1:
        r = tr.sample(t)
        assert r.position_m == pytest.approx((x, y, z), abs=1e-9)
        assert r.velocity_m_s == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    # docs/thesis.md slip 6: 2 m/s mean on the 100 m legs, so a 3 m/s peak mid-leg
    assert tr.sample(36.5).velocity_m_s[0] == pytest.approx(3.0)
    assert tr.sample(250.0).position_m == (100.0, 90.0, 0.0)
    assert tr.sample(-1.0).position_m == (0.0, 0.0, 0.0)


def test_waypoints_any_table_and_yaw_short_way():
    tr = WaypointTrajectory(
        [Waypoint(1.0, 0, 0, 2, 3.0), Waypoint(3.0, 4, -2, 2, -3.0), Waypoint(6.0, 4, -2, 8, -3.0)]
    )
    assert tr.sample(0.0).position_m == (0.0, 0.0, 2.0)  # holds the first point before t0
    mid = tr.sample(2.0)
    assert mid.position_m == pytest.approx((2.0, -1.0, 2.0))
    # 3.0 -> -3.0 rad goes the short way (+0.283 rad), continuous (not wrapped)
    assert tr.sample(3.0).yaw_rad == pytest.approx(3.0 + wrap_angle(-6.0))
    assert tr.sample(2.0).yaw_rate_rad_s > 0
    _fd_check(tr, 2.2)
    _fd_check(tr, 4.4)


def test_from_path_mean_and_peak_speed():
    pts = [(0, 0, 0), (0, 0, 5), (0, 18, 5), (100, 18, 5)]
    tr = WaypointTrajectory.from_path(pts, 2.0)
    assert [w.t_s for w in tr.waypoints] == pytest.approx([0.0, 2.5, 11.5, 61.5])  # Table 6.1
    peak = WaypointTrajectory.from_path(pts, 3.0, speed_kind="peak", t0_s=10.0)
    assert [w.t_s for w in peak.waypoints] == pytest.approx([10.0, 12.5, 21.5, 71.5])
    assert max(abs(peak.sample(10.0 + k * 0.05).velocity_m_s[0]) for k in range(1400)) == pytest.approx(
        3.0, rel=1e-3
    )
    slow_climb = WaypointTrajectory.from_path(pts, 2.0, vertical_speed_m_s=1.0)
    assert slow_climb.waypoints[1].t_s == pytest.approx(5.0)
    dup = WaypointTrajectory.from_path([(0, 0, 0), (0, 0, 0), (3, 4, 0)], 1.0)
    assert [w.t_s for w in dup.waypoints] == pytest.approx([0.0, 5.0])


@pytest.mark.parametrize(
    "make, msg",
    [
        (lambda: WaypointTrajectory([Waypoint(0, 0, 0, 0)]), "at least 2"),
        (lambda: WaypointTrajectory([Waypoint(1, 0, 0, 0), Waypoint(1, 1, 0, 0)]), "increase"),
        (lambda: Waypoint(0, float("nan"), 0, 0), "finite"),
        (lambda: WaypointTrajectory.from_path([(0, 0, 0), (1, 0, 0)], 0.0), "speed_m_s"),
        (lambda: WaypointTrajectory.from_path([(0, 0, 0), (0, 0, 0)], 1.0), "2 distinct"),
        (lambda: WaypointTrajectory.from_path([(0, 0)], 1.0), r"\(x, y, z\)"),
        (lambda: SpiralCylinder(duration=-1.0), "duration_s"),
        (lambda: Hover(position=(0.0, float("inf"), 1.0)), "finite"),
    ],
)
def test_bad_input_named(make, msg):
    with pytest.raises(ValueError, match=msg):
        make()


def test_step_and_hover():
    s = Step(start=(0, 0, 1), end=(1, 2, 3), t_step_s=2.0, yaw_end=0.5)
    assert s.sample(1.99).position_m == (0, 0, 1) and s.sample(2.0).position_m == (1, 2, 3)
    assert s.sample(2.0).yaw_rad == 0.5 and s.sample(0.0).yaw_rad == 0.0
    assert Hover((1.0, 2.0, 3.0), 0.3).sample(5.0).position_m == (1.0, 2.0, 3.0)
