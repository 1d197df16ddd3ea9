"""Full plant specifics: rotor lag, quaternion, drag, Euler rates via eq. 3.3."""

import math

import pytest

from flightcore.params import VehicleParams
from flightcore.rotations import euler_from_unit_quaternion, quaternion_from_euler
from flightcore.types import VehicleState, Wrench
from sitl.plant.disturbance import PulseDisturbance
from sitl.plant.rigid_body import RigidBodyPlant

P = VehicleParams()


def test_quaternion_euler_round_trip_and_eq_3_1():
    phi, th, psi = 0.3, -0.2, 2.5
    q = quaternion_from_euler(phi, th, psi)
    assert math.fsum(c * c for c in q) == pytest.approx(1.0)
    assert euler_from_unit_quaternion(*q) == pytest.approx((phi, th, psi))
    qw, qx, qy, qz = q
    # third column of R(q) equals eq. 3.1's third column
    col = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
    s, c = math.sin, math.cos
    eq31 = (
        s(phi) * s(psi) + c(phi) * s(th) * c(psi),
        c(phi) * s(th) * s(psi) - s(phi) * c(psi),
        c(phi) * c(th),
    )
    assert col == pytest.approx(eq31)


def test_motor_first_order_lag():
    plant = RigidBodyPlant(P)
    plant.reset(VehicleState.at_rest((0.0, 0.0, 50.0), rotor_speed_rad_s=(200.0,) * 4))
    tau = P.motor_time_constant_s
    s = plant.state
    for _ in range(round(tau / 0.001)):
        s = plant.step((300.0,) * 4, 0.001)
    assert s.rotor_speed_rad_s[0] == pytest.approx(300.0 - 100.0 * math.exp(-1.0), rel=1e-6)


def test_euler_rates_follow_eq_3_3():
    plant = RigidBodyPlant(P)
    euler, body = (0.3, -0.2, 1.0), (0.4, -0.3, 0.2)
    plant.reset(
        VehicleState(0.0, (0.0, 0.0, 10.0), (0.0, 0.0, 0.0), euler, (0.0, 0.0, 0.0), body, (225.0,) * 4)
    )
    s = plant.state
    phi, th = euler[0], euler[1]
    p, q, r = body
    t = (
        p + math.sin(phi) * math.tan(th) * q + math.cos(phi) * math.tan(th) * r,
        math.cos(phi) * q - math.sin(phi) * r,
        (math.sin(phi) * q + math.cos(phi) * r) / math.cos(th),
    )
    assert s.euler_rate_rad_s == pytest.approx(t)
    # and they are the time derivative of the reported angles
    s2 = plant.step((225.0,) * 4, 1e-4)
    fd = [(b - a) / 1e-4 for a, b in zip(s.euler_rad, s2.euler_rad)]
    assert fd == pytest.approx(list(s.euler_rate_rad_s), rel=1e-2)


def test_quaternion_stays_unit_through_tumbling():
    plant = RigidBodyPlant(P)
    plant.reset(
        VehicleState(
            0.0,
            (0.0, 0.0, 1e4),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (5.0, -3.0, 2.0),
            (300.0, 100.0, 250.0, 150.0),
        )
    )
    for _ in range(2000):
        plant.step((300.0, 100.0, 250.0, 150.0), 0.001)
    qn = math.fsum(c * c for c in plant._s[6:10])
    assert qn == pytest.approx(1.0, abs=1e-12)
    assert all(math.isfinite(v) for v in plant.state.euler_rate_rad_s)


def test_linear_drag_terminal_speed():
    params = VehicleParams(linear_drag_n_s_m=0.5)
    w = math.sqrt(params.weight_n / (4 * params.k_thrust_n_s2))
    push = PulseDisturbance([(0.0, 100.0, Wrench(force_world_n=(1.0, 0.0, 0.0)))])
    plant = RigidBodyPlant(params, disturbance=push)
    plant.reset(VehicleState.at_rest((0.0, 0.0, 5.0), rotor_speed_rad_s=(w,) * 4))
    s = plant.state
    for _ in range(100):
        s = plant.step((w,) * 4, 0.1)  # 10 s = 7.7 time constants m/c
    assert s.velocity_m_s[0] == pytest.approx(1.0 / 0.5, rel=1e-3)


def test_rotational_drag_damps_rates():
    params = VehicleParams(rotational_drag_nm_s_rad=1e-3)
    w = math.sqrt(params.weight_n / (4 * params.k_thrust_n_s2))
    plant = RigidBodyPlant(params)
    plant.reset(
        VehicleState(
            0.0, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (w,) * 4
        )
    )
    for _ in range(1000):
        s = plant.step((w,) * 4, 0.001)
    # r' = -c r / Izz  ->  r(1 s) = exp(-c/Izz)
    assert s.body_rate_rad_s[2] == pytest.approx(math.exp(-1e-3 / P.izz_kg_m2), rel=1e-6)
