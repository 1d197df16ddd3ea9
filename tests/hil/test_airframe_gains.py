"""The controller gains carry over between airframes by the laws' own scaling, and the iris hovers
on the command its thrust curve implies (issue 10's must-show).

Every sliding-mode law here has the form u = (m or I) / Kd * (...) (eqs 4.19, 4.111 and their
siblings): the gains and the sliding variable are in acceleration units (m/s^2, rad/s^2 with
Kd = 1), and the output is that acceleration times the airframe's own mass or inertia. So the same
gains file and fuzzy ranges demand the same accelerations of the thesis quadcopter and of the
iris, in forces and torques scaled by mass and inertia."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from flightcore.airframe import load_airframe
from flightcore.control.registry import make_controller
from flightcore.types import Reference, VehicleState


def _first_output(controller: str, airframe: str):
    params = load_airframe(airframe).vehicle_params()
    # one gravity for both, so that U1 / m = |(ax, ay, az + g)| is the same number
    params = replace(params, gravity_m_s2=9.81)
    ctrl = make_controller(controller, params, hover_thrust=False)
    w = params.hover_omega_rad_s
    state = VehicleState(
        0.0,
        (0.2, -0.1, 5.05),
        (0.05, 0.02, -0.03),
        (0.05, -0.03, 0.1),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (w, w, w, w),
    )
    out = ctrl.update(Reference((0.0, 0.0, 5.0), yaw_rad=0.0), state, 0.0)
    assert out.fault is None
    return params, out


@pytest.mark.parametrize("controller", ["smc", "stsmc", "fuzzy-stsmc"])
def test_laws_demand_the_same_accelerations_of_every_airframe(controller):
    pt, ot = _first_output(controller, "thesis")
    pi, oi = _first_output(controller, "gazebo-classic-iris")
    assert pi.mass_kg / pt.mass_kg == pytest.approx(1.545 / 0.650)
    for k, (mt, mi) in enumerate(
        (
            (pt.mass_kg, pi.mass_kg),
            (pt.ixx_kg_m2, pi.ixx_kg_m2),
            (pt.iyy_kg_m2, pi.iyy_kg_m2),
            (pt.izz_kg_m2, pi.izz_kg_m2),
        )
    ):
        at, ai = ot.u[k] / mt, oi.u[k] / mi  # N/kg, or N m / kg m^2 = rad/s^2
        assert abs(at) > 1e-3, k  # a demand that means something on every axis
        assert ai == pytest.approx(at, rel=1e-9), k
    assert oi.gains == pytest.approx(ot.gains, rel=1e-12)  # the fuzzy schedule, too
    # the torques really differ by the inertias (nothing is shared by accident)
    assert oi.u[1] / ot.u[1] == pytest.approx(0.029125 / 7.5e-3, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize(
    "controller, estimator",
    [("fuzzy-stsmc", "ekf"), ("fuzzy-stsmc", "truth"), ("stsmc", "ekf"), ("pid", "ekf")],
)
def test_iris_hovers_on_the_command_its_thrust_curve_implies(controller, estimator):
    from tools.reports.hil_study import iris_hover_study

    # Gazebo-classic's motor model, w = 1000 u + 100 rad/s and thrust 5.84e-6 w^2 per rotor,
    # solved for the iris's m g / 4 here, not through flightcore.airframe
    implied = (math.sqrt(1.545 * 9.80665 / 4.0 / 5.84e-6) - 100.0) / 1000.0
    (row,) = iris_hover_study(duration_s=10.0, cases=((controller, estimator),))["rows"]
    assert row["implied_by_curve"] == pytest.approx(implied, rel=1e-12)
    assert abs(row["hover_u_collective"] / implied - 1.0) <= 0.02, row
    assert row["position_rms_m"] < 0.3, row  # it hovers where it was told, not just at that thrust
