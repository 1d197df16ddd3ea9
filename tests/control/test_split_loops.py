"""The cascade's two halves alone (offboard: position loop on the companion, attitude loop on
the autopilot), the body-rate setpoint, and PX4's thrust normalisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightcore.control.attitude_target import (
    AttitudeSetpoint,
    hover_thrust_normalised,
    max_collective_thrust_n,
    normalised_from_thrust,
    thrust_from_normalised,
)
from flightcore.control.registry import make_controller
from flightcore.loop import simulate
from flightcore.metrics import itae, tracking_error
from flightcore.params import VehicleParams
from flightcore.ports import load_plant_class
from flightcore.trajectory import SpiralCylinder
from flightcore.types import VehicleState

P = VehicleParams()


class SplitLoops:
    """`update` as the two halves in sequence, handing the setpoint over like a MAVLink link."""

    def __init__(self, controller) -> None:
        self._c = controller
        self.setpoints: list[AttitudeSetpoint] = []

    def __getattr__(self, name):
        return getattr(self._c, name)

    def update(self, ref, state, t_s):
        sp = self._c.position_loop(ref, state, t_s)
        if not self.setpoints or sp is not self.setpoints[-1]:
            self.setpoints.append(sp)
        return self._c.attitude_loop(sp, state, t_s)


def _itae_xyz(log) -> np.ndarray:
    e = tracking_error(log.state6, log.ref6)
    return np.array([itae(log.t, e[:, i]) for i in range(3)])


@pytest.mark.parametrize("name", ["stsmc", "pid"])
def test_split_halves_fly_the_spiral_like_the_whole_cascade(name):
    plant_cls = load_plant_class("thesis")
    traj = SpiralCylinder(8.0)
    whole = simulate(plant_cls(P), make_controller(name, P), traj)
    split_ctrl = SplitLoops(make_controller(name, P))
    split = simulate(plant_cls(P), split_ctrl, traj)
    a, b = _itae_xyz(whole), _itae_xyz(split)
    # Same laws; the split only re-filters phi_d/theta_d once more per outer tick.
    assert np.all(np.abs(b - a) <= 0.10 * a + 1e-3), (a, b)
    # one setpoint per outer tick, at the outer rate
    assert len(split_ctrl.setpoints) == pytest.approx(8.0 * split_ctrl.outer_rate_hz, abs=2)


def test_body_rate_setpoint_is_tracked():
    plant = load_plant_class("thesis")(P)
    w = P.hover_omega_rad_s
    state = VehicleState.at_rest((0.0, 0.0, 10.0), 0.3, 0.0, (w, w, w, w))
    plant.reset(state)
    c = make_controller("stsmc", P)
    c.reset(state)
    hover = AttitudeSetpoint(P.weight_n)
    rates = []
    for k in range(3000):
        t = k / 1000.0
        # 0.5 s of pitch rate 0.4 rad/s (body q), then yaw rate 0.8 rad/s (body r)
        br = (0.0, 0.4, 0.0) if t < 0.5 else (0.0, 0.0, 0.8)
        sp = AttitudeSetpoint(P.weight_n / math.cos(state.euler_rad[1]), body_rate_rad_s=br)
        out = c.attitude_loop(sp, state, t)
        assert out.fault is None
        state = plant.step(out.rotor_cmd_rad_s, 0.001)
        rates.append(state.body_rate_rad_s)
        if k == 550:
            pitch_after = state.euler_rad[1]
    r = np.array(rates)
    assert np.mean(r[350:500, 1]) == pytest.approx(0.4, abs=0.08)
    assert pitch_after == pytest.approx(0.2, abs=0.05)  # 0.4 rad/s for 0.5 s
    assert np.mean(r[2000:, 2]) == pytest.approx(0.8, abs=0.08)
    assert abs(np.mean(r[2000:, 1])) < 0.05
    # back to an attitude setpoint: level again
    for k in range(3000, 5000):
        out = c.attitude_loop(hover, state, k / 1000.0)
        state = plant.step(out.rotor_cmd_rad_s, 0.001)
    assert abs(state.euler_rad[0]) < 0.02 and abs(state.euler_rad[1]) < 0.02


def test_non_finite_setpoint_holds_the_last_output():
    c = make_controller("stsmc", P)
    s = VehicleState.at_rest((0.0, 0.0, 5.0))
    good = c.attitude_loop(AttitudeSetpoint(P.weight_n), s, 0.0)
    bad = c.attitude_loop(AttitudeSetpoint(math.nan), s, 0.01)
    assert bad.fault and bad.rotor_cmd_rad_s == good.rotor_cmd_rad_s


def test_thrust_normalisation_round_trip():
    t_hover = hover_thrust_normalised(P)
    assert t_hover == pytest.approx(0.65 * 9.81 / (4 * 3.13e-5 * 385.0**2))
    assert thrust_from_normalised(t_hover, P) == pytest.approx(P.weight_n)
    assert thrust_from_normalised(1.0, P) == pytest.approx(max_collective_thrust_n(P))
    # companion side: the hover-thrust estimate maps to the autopilot's hover throttle
    assert normalised_from_thrust(P.weight_n, P.weight_n, 0.42) == pytest.approx(0.42)
    assert normalised_from_thrust(2.0 * P.weight_n, P.weight_n, 0.42) == pytest.approx(0.84)
    assert normalised_from_thrust(10 * P.weight_n, P.weight_n, 0.42) == 1.0
    assert normalised_from_thrust(-1.0, P.weight_n, 0.42) == 0.0
    assert normalised_from_thrust(math.nan, P.weight_n, 0.42) == 0.0
