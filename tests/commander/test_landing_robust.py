"""Touchdown must end the flight: the land detector lands on PX4's evidence even when the height
estimate sank below the ground, the commander then drops the landing reference (motors idle,
auto-disarm), and idling motors never count as a takeoff. Arming waits for the estimator."""

from __future__ import annotations

import pytest

from flightcore.commander import Commander
from flightcore.commander.landing import (
    LANDED_LANDING,
    LANDED_ON_GROUND,
    Intent,
    LandDetector,
    LandDetectorConfig,
)
from flightcore.params import VehicleParams
from flightcore.types import VehicleState

HOME = (10.4232523, 37.8881862, 2450.0)
CFG = LandDetectorConfig()


def _landing_detector() -> LandDetector:
    d = LandDetector()
    d.update(0.0, True, 0.0, 0.0, 0.0, Intent.TAKEOFF)
    d.update(0.1, True, 3.0, 1.0, 0.0, Intent.TAKEOFF)  # left the ground
    d.update(0.2, True, 3.0, 0.0, 0.0, Intent.LAND)
    assert d.state == LANDED_LANDING
    return d


def test_low_thrust_and_still_lands_with_an_estimate_sunk_below_the_ground():
    # The integrators' report: true height 0, EKF height -0.6 m (below ground_height_m is true,
    # but here also far above: +0.8 m, which only the thrust evidence can land).
    d = _landing_detector()
    t = 1.0
    while t < 1.0 + CFG.trigger_time_s + 0.05:
        d.update(t, True, 0.8, 0.05, 0.1, Intent.LAND, thrust_ratio=0.1)
        t += 0.02
    assert d.state == LANDED_ON_GROUND
    # Near hover thrust at 0.8 m it would not land.
    d = _landing_detector()
    for k in range(100):
        d.update(1.0 + 0.02 * k, True, 0.8, 0.05, 0.1, Intent.LAND, thrust_ratio=0.95)
    assert d.state == LANDED_LANDING


def test_reference_at_its_floor_lands_a_bouncing_vehicle():
    """Bad controller, noisy estimate (never still): the descent reference sat at its floor for
    floor_timeout_s with the estimate near the ground -> on the ground."""
    d = _landing_detector()
    t, k = 1.0, 0
    while t < 1.0 + CFG.floor_timeout_s - 0.1:
        d.update(
            t,
            True,
            -0.6 if k % 2 else 0.4,
            2.0 * (-1) ** k,
            0.8,
            Intent.LAND,
            thrust_ratio=1.2,
            ref_at_floor=True,
        )
        t, k = t + 0.02, k + 1
    assert d.state == LANDED_LANDING
    d.update(
        1.0 + CFG.floor_timeout_s + 0.01,
        True,
        0.2,
        2.0,
        0.8,
        Intent.LAND,
        thrust_ratio=1.2,
        ref_at_floor=True,
    )
    assert d.state == LANDED_ON_GROUND


def test_idling_motors_never_count_as_a_takeoff():
    d = LandDetector()
    for k in range(50):  # the estimate drifts up while idling on the ground
        d.update(0.02 * k, True, 0.02 * k, 1.0, 0.0, Intent.IDLE)
    assert d.state == LANDED_ON_GROUND


def test_arm_is_refused_before_the_first_update():
    c = Commander(VehicleParams(), *HOME)
    r = c.arm()
    assert r.result != 0 and "estimate not valid" in r.reason
    c.update(0.1, VehicleState.at_rest(t_s=0.1), estimator_healthy=False)
    assert c.arm().result != 0
    c.update(0.2, VehicleState.at_rest(t_s=0.2), estimator_healthy=True)
    assert c.arm().result == 0


def _fly(c: Commander, t0: float, t1: float, z_of_t, rotor_rad_s: float, dt: float = 0.02, armed=None):
    refs, t = [], t0
    while t < t1:
        z = z_of_t(t)
        refs.append(c.update(t, VehicleState.at_rest((0.0, 0.0, z), t_s=t), (rotor_rad_s,) * 4))
        if armed is not None:
            armed.append(c.armed)
        t += dt
    return refs


@pytest.mark.parametrize("how", ["land", "mission"])
def test_touchdown_drops_the_landing_reference_in_every_mode(how):
    """Before the fix a mission's NAV_LAND kept its reference at -0.5 m after touchdown, so the
    controller pushed the rotors up again (152 rad/s) until the auto-disarm."""
    from sitl.missions import local_points, mission_items

    p = VehicleParams()
    c = Commander(p, *HOME)
    c.update(0.0, VehicleState.at_rest(t_s=0.0))
    if how == "land":
        assert c.arm().result == 0
        c.takeoff()
        _fly(c, 0.0, 2.0, lambda t: min(t, 2.5), p.hover_omega_rad_s)
        _fly(c, 2.0, 4.0, lambda t: 2.5, p.hover_omega_rad_s)
        assert c.land().result == 0
    else:
        c.set_mission(mission_items(local_points(c.frame, [(0.0, 0.0, 2.5)]), takeoff_alt_m=2.5, land=True))
        assert c.start_mission().result == 0
        _fly(c, 0.0, 2.0, lambda t: min(t, 2.5), p.hover_omega_rad_s)
        _fly(c, 2.0, 4.0, lambda t: 2.5, p.hover_omega_rad_s)
    # descend at 0.7 m/s to the ground, then sit there with the estimate 0.05 m below it
    armed: list[bool] = []
    refs = _fly(
        c,
        4.0,
        10.0,
        lambda t: max(2.5 - 0.7 * (t - 4.5), -0.05) if t > 4.5 else 2.5,
        p.hover_omega_rad_s * 0.5,
        armed=armed,
    )
    assert c.landed_state == LANDED_ON_GROUND
    first = next(i for i, r in enumerate(refs) if r is None)
    assert armed[first], "the reference must go at touchdown, not only at the auto-disarm"
    assert all(r is None for r in refs[first:]), "a reference came back after touchdown"
    _fly(c, 12.0, 12.0 + c.parameters["COM_DISARM_LAND"] + 0.1, lambda t: -0.05, p.omega_min_rad_s)
    assert not c.armed
