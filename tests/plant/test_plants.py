"""Both plants: hover, free fall, agreement, RK4 order, true mass, ground, gyroscopic sign."""

import math

import pytest

from flightcore.mixer import Mixer
from flightcore.params import VehicleParams
from flightcore.ports import Plant, load_plant_class
from flightcore.types import VehicleState, Wrench
from sitl.plant import RigidBodyPlant, ThesisPlant
from sitl.plant.disturbance import PulseDisturbance

P = VehicleParams()
MIX = Mixer(P)
HOVER = MIX.inverse(P.weight_n, 0.0, 0.0, 0.0)
G = P.gravity_m_s2
PLANTS = (ThesisPlant, RigidBodyPlant)


def fly(plant, cmd, seconds, dt=0.001):
    state = plant.state
    for _ in range(round(seconds / dt)):
        state = plant.step(cmd, dt)
    return state


def hovering(cls, params=P, z=5.0, **kw):
    plant = cls(params, **kw)
    plant.reset(VehicleState.at_rest((0.0, 0.0, z), rotor_speed_rad_s=HOVER))
    return plant


@pytest.mark.parametrize("name, cls", [("thesis", ThesisPlant), ("full", RigidBodyPlant)])
def test_entry_points_and_port(name, cls):
    assert load_plant_class(name) is cls
    assert isinstance(cls(P), Plant)


@pytest.mark.parametrize("cls", PLANTS)
def test_hover_holds(cls):
    s = fly(hovering(cls), HOVER, 2.0)
    assert s.t_s == pytest.approx(2.0)
    assert all(
        abs(v) < 1e-9
        for v in (*s.position_m[:2], s.position_m[2] - 5.0, *s.velocity_m_s, *s.euler_rad, *s.body_rate_rad_s)
    )


@pytest.mark.parametrize("cls", PLANTS)
def test_free_fall_matches_g(cls):
    params = VehicleParams(omega_min_rad_s=0.0)  # rotors may stop: zero thrust
    plant = cls(params)
    plant.reset(VehicleState.at_rest((0.0, 0.0, 100.0)))
    s = fly(plant, (0.0, 0.0, 0.0, 0.0), 2.0)
    assert s.position_m[2] == pytest.approx(100.0 - 0.5 * G * 4.0, abs=1e-9)
    assert s.velocity_m_s[2] == pytest.approx(-2.0 * G, abs=1e-9)


@pytest.mark.parametrize("cls", PLANTS)
def test_true_mass_changes_acceleration(cls):
    # rotors set for 0.65 kg, vehicle weighs 1.0 kg (Section 6.2.4's parameter variation)
    s = fly(hovering(cls, P.with_mass(1.0)), HOVER, 0.5)
    a = P.weight_n / 1.0 - G
    assert s.position_m[2] == pytest.approx(5.0 + 0.5 * a * 0.25, abs=1e-9)


def test_plants_agree_for_small_manoeuvres():
    cmd = MIX.inverse(P.weight_n, 5e-5, -2.5e-5, 2.5e-5)
    a = fly(hovering(ThesisPlant), cmd, 1.0)
    b = hovering(RigidBodyPlant)
    b.reset(VehicleState.at_rest((0.0, 0.0, 5.0), rotor_speed_rad_s=cmd))  # no lag transient
    b = fly(b, cmd, 1.0)
    # The models differ at second order in the angles: the thesis model takes Euler rates as
    # body rates (small-angle step after eq. 3.45); e.g. theta' = cos(phi) q - sin(phi) r
    # (eq. 3.3) differs from q by phi*r, ~0.3 % here. So they agree to 1 %.
    for x, y in zip(a.euler_rad, b.euler_rad):
        assert abs(x) > 5e-4  # each angle really moved
        assert x == pytest.approx(y, rel=1e-2)
    for x, y in zip(a.position_m, b.position_m):
        assert x == pytest.approx(y, rel=1e-2, abs=1e-6)


@pytest.mark.parametrize("cls", PLANTS)
def test_rk4_fourth_order(cls):
    start = VehicleState(
        0.0,
        (0.0, 0.0, 5.0),
        (1.0, 0.5, 0.0),
        (0.1, -0.05, 0.3),
        (0.5, 0.2, -0.3),
        (0.5, 0.2, -0.3),
        (225.7,) * 4,
    )
    cmd = (235.0, 215.0, 225.0, 230.0)

    def run(h):
        plant = cls(P, max_step_s=h)
        plant.reset(start)
        s = fly(plant, cmd, 0.5, dt=h)
        return (*s.position_m, *s.velocity_m_s, *s.euler_rad)

    ref = run(1e-4)
    errs = [max(abs(a - b) for a, b in zip(run(h), ref)) for h in (0.02, 0.01, 0.005)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.6 < o < 4.6 for o in orders), (errs, orders)


def test_substeps_respect_max_step():
    # one 10 ms call with max_step 1 ms equals ten 1 ms calls (same substeps)
    cmd = MIX.inverse(P.weight_n, 1e-3, 0.0, 0.0)
    a = hovering(ThesisPlant).step(cmd, 0.01)
    b = fly(hovering(ThesisPlant), cmd, 0.01)
    assert a.euler_rad == pytest.approx(b.euler_rad, rel=1e-12, abs=1e-18)


@pytest.mark.parametrize("cls", PLANTS)
def test_ground_contact(cls):
    plant = cls(P)
    plant.reset(VehicleState.at_rest((0.0, 0.0, 0.0), psi_rad=0.4))
    s = fly(plant, (0.0,) * 4, 0.5)  # idle (omega_min): rests, never below z = 0
    assert s.position_m == (0.0, 0.0, 0.0) and s.velocity_m_s == (0.0, 0.0, 0.0)
    assert plant.on_ground
    # just below the weight, with a roll torque: still resting and level, heading kept
    w = MIX.inverse(0.99 * P.weight_n, 0.05, 0.0, 0.0)
    s = fly(plant, w, 0.5)
    assert s.position_m[2] == 0.0 and s.euler_rad[:2] == (0.0, 0.0)
    assert s.euler_rad[2] == pytest.approx(0.4, abs=1e-12)
    # above the weight: lifts off with (U1 - mg)/m
    w = MIX.inverse(8.0, 0.0, 0.0, 0.0)
    t0 = s.t_s
    s = fly(plant, w, 0.5)
    if cls is RigidBodyPlant:  # rotor lag: just check it climbs
        assert s.position_m[2] > 0.05
    else:
        assert s.position_m[2] == pytest.approx(0.5 * (8.0 / P.mass_kg - G) * (s.t_s - t0) ** 2, rel=1e-3)
    # power off: it falls back and rests on the ground
    s = fly(plant, (0.0,) * 4, 2.0)
    assert s.position_m[2] == 0.0 and s.velocity_m_s == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("cls", PLANTS)
def test_external_force_and_torque(cls):
    dist = PulseDisturbance(
        [
            (0.0, 0.5, Wrench(force_world_n=(0.0, 0.0, -0.7))),
            (0.0, 0.2, Wrench(torque_body_nm=(0.0, -0.099, 0.0))),
        ]
    )
    s = fly(hovering(cls, disturbance=dist), HOVER, 0.2)
    assert s.position_m[2] == pytest.approx(5.0 - 0.5 * 0.7 / P.mass_kg * 0.04, rel=1e-4)
    assert s.euler_rad[1] == pytest.approx(-0.5 * 0.099 / P.iyy_kg_m2 * 0.04, rel=1e-3)
    force_only = PulseDisturbance([dist.pulses[0]])
    s = fly(hovering(cls, disturbance=force_only), HOVER, 0.7)  # force ends at 0.5 s
    assert s.velocity_m_s[2] == pytest.approx(-0.7 / P.mass_kg * 0.5, rel=1e-9)
    assert s.position_m[2] == pytest.approx(5.0 - 0.7 / P.mass_kg * (0.125 + 0.5 * 0.2), rel=1e-9)


def test_gyroscopic_term_sign_thesis():
    # eq. 3.49: phi'' = ... + J theta' wr / Ixx with wr = -w1 + w2 - w3 + w4 (eq. 3.34)
    w = (220.0, 230.0, 220.0, 230.0)  # no roll/pitch torque (eqs 3.27-3.28), wr = +20 rad/s
    plant = ThesisPlant(P)
    plant.reset(
        VehicleState(
            0.0, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.5, 0.0), w
        )
    )
    s = plant.step(w, 1e-3)
    expected = P.rotor_inertia_kg_m2 * 0.5 * 20.0 / P.ixx_kg_m2 * 1e-3
    assert s.euler_rate_rad_s[0] == pytest.approx(expected, rel=1e-2)


def test_gyroscopic_term_sign_full():
    w = (220.0, 230.0, 220.0, 230.0)
    plant = RigidBodyPlant(P)
    plant.reset(
        VehicleState(
            0.0, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.5, 0.0), w
        )
    )
    s = plant.step(w, 1e-3)
    expected = P.rotor_inertia_kg_m2 * 0.5 * 20.0 / P.ixx_kg_m2 * 1e-3
    assert s.body_rate_rad_s[0] == pytest.approx(expected, rel=1e-2)


@pytest.mark.parametrize("cls", PLANTS)
def test_bad_commands_are_named_errors(cls):
    plant = hovering(cls)
    with pytest.raises(ValueError, match="rotor command 3"):
        plant.step((225.0, 225.0, float("nan"), 225.0), 0.001)
    with pytest.raises(ValueError, match="dt_s"):
        plant.step(HOVER, 0.0)
    with pytest.raises(ValueError, match="max_step_s"):
        cls(P, max_step_s=-1.0)


@pytest.mark.parametrize("cls", PLANTS)
def test_commands_are_clipped_to_limits(cls):
    plant = hovering(cls)
    plant.reset(VehicleState.at_rest((0.0, 0.0, 5.0), rotor_speed_rad_s=(385.0,) * 4))
    s = fly(plant, (1e6, 1e6, 1e6, 1e6), 0.1)
    assert s.rotor_speed_rad_s == pytest.approx((P.omega_max_rad_s,) * 4)


@pytest.mark.parametrize("cls", PLANTS)
def test_zero_command_stops_the_rotors_positive_is_clipped_to_idle(cls):
    """A command of exactly 0 = motors disarmed: the rotors stop (they used to read omega_min,
    50 rad/s); any positive command below omega_min is still an ESC at idle."""
    plant = cls(P)
    plant.reset(VehicleState.at_rest((0.0, 0.0, 5.0), rotor_speed_rad_s=HOVER))
    s = fly(plant, (0.0,) * 4, 0.005)
    if cls is RigidBodyPlant:  # spins down through the first-order motor lag, exactly
        decay = math.exp(-0.005 / P.motor_time_constant_s)
        assert s.rotor_speed_rad_s == pytest.approx(tuple(w * decay for w in HOVER), rel=1e-9)
    s = fly(plant, (0.0,) * 4, 2.0)
    assert max(s.rotor_speed_rad_s) < 1e-6
    if cls is ThesisPlant:  # no lag: stopped at once
        assert s.rotor_speed_rad_s == (0.0,) * 4
    s = fly(plant, (1.0, 1e-9, 0.0, -5.0), 3.0)  # small positive/negative -> idle, 0 -> stopped
    assert s.rotor_speed_rad_s[3] == pytest.approx(P.omega_min_rad_s)
    assert s.rotor_speed_rad_s[0] == pytest.approx(P.omega_min_rad_s)
    assert s.rotor_speed_rad_s[1] == pytest.approx(P.omega_min_rad_s)
    assert s.rotor_speed_rad_s[2] < 1e-6
