"""The vehicle app end to end: landing holds the vehicle on the ground even under a bad controller
on the EKF estimate (thrust cut, disarm, rotors stop), a controller gain set over the parameter
path applies on the next tick, and hostile sensor samples never bring the vehicle down."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest

from flightcore.api.vehicle import FlightMode
from flightcore.commander.landing import LANDED_ON_GROUND
from flightcore.estimation.samples import SensorFrame
from sitl.app import VehicleApp
from sitl.config import AppConfig

from .sitl_harness import TEST_CONTROLLER


def _app(**kw) -> VehicleApp:
    base = dict(speed=0.0, network=False, controller=TEST_CONTROLLER, status_interval_s=0.0)
    base.update(kw)
    return VehicleApp(AppConfig(**base), status_stream=None, record=True)


def _hover(app: VehicleApp, seconds: float = 9.0) -> None:
    app.run_until(2.0)
    c = app.commander
    assert c.arm().result == 0 and c.takeoff().result == 0
    app.run_for(seconds)
    assert c.mode == FlightMode.AUTO_LOITER


def test_landing_under_a_bad_controller_cuts_thrust_and_stays_down():
    """fuzzy-stsmc on the EKF estimate (known unstable there, docs/sitl.md): before the fix the
    estimate sank to -0.9 m, the landing reference stayed at -0.5 m, and the vehicle bounced up
    to 1 m and flew off with the estimate at +40 m. Now: landed within the floor timeout, thrust
    cut to idle, disarmed after COM_DISARM_LAND, rotors stopped, never off the ground again."""
    app = _app(controller="fuzzy-stsmc")
    _hover(app, 8.0)
    c = app.commander
    assert c.land().result == 0
    app.run_for(25.0, until=lambda: not c.armed)
    assert not c.armed
    app.run_for(3.0)
    log = app.log_arrays()
    t, z, armed = log["t"], log["position"][:, 2], log["armed"]
    ref_nan = np.isnan(log["ref_position"][:, 2])
    after = np.flatnonzero((t > 12.0) & ref_nan)[0]  # touchdown: the reference is dropped
    assert ref_nan[after:].all(), "a reference came back after touchdown"
    assert z[after:].max() < 0.1  # never pushed back up (before: bounced to 1 m and flew off)
    assert z[-1] == 0.0
    idle = armed[after:]
    assert np.allclose(log["omega"][after:][~idle][-1], 0.0, atol=1e-3)  # disarmed: rotors stopped
    assert app.estimator.ekf.fused["ground"] > 0
    assert c.landed_state == LANDED_ON_GROUND


def test_estimate_stays_on_the_ground_after_a_mission_landing():
    """A survey-style mission ending in NAV_LAND (the integrators' `survey fly` case). Before the
    fix the reference stayed at -0.5 m after touchdown, the rotors were driven up to 152 rad/s
    until the auto-disarm, and on the ground the EKF height sank to -0.15 m (vz 0.13 m/s) here;
    with the on-ground constraint it stays within 3 cm of the ground."""
    from sitl.missions import local_points, mission_items

    app = _app()
    app.run_until(2.0)
    c = app.commander
    c.set_mission(
        mission_items(
            local_points(c.frame, [(0.0, 0.0, 4.0), (6.0, 0.0, 4.0), (6.0, 6.0, 4.0)]),
            takeoff_alt_m=4.0,
            land=True,
            speed_m_s=2.0,
        )
    )
    assert c.start_mission().result == 0
    app.run_for(40.0, until=lambda: not c.armed)
    assert not c.armed
    app.run_for(10.0)
    log = app.log_arrays()
    landed = np.flatnonzero(log["armed"] & np.isnan(log["ref_position"][:, 2]) & (log["t"] > 5.0))
    assert landed.size  # armed on the ground with no reference: idling
    assert np.isnan(log["ref_position"][landed[0] :, 2]).all()
    on = log["t"] > log["t"][-1] - 10.0
    assert log["est_position"][on, 2].min() > -0.03
    assert np.abs(log["est_velocity"][on, 2]).max() < 0.05
    assert log["position"][landed[0] :, 2].max() < 0.01


def test_gain_set_over_mavlink_parameters_applies_on_the_next_tick():
    app = _app()
    _hover(app, 8.0)
    old = app.controller.base_gains["z"].kp
    assert app.store.try_set("FC_KP_Z", 2.0 * old) == ""
    t_set = app.now_s
    app.run_for(0.02)
    assert app.controller.current_gains()["z"].kp == 2.0 * old  # before the fix: only after reset()
    log = app.log_arrays()
    kp = log["gains"][:, list(log["gain_names"]).index("kp_z")]
    assert np.all(kp[log["t"] > t_set + 0.006] == 2.0 * old)
    app.run_for(2.0)
    assert abs(app.plant.state.position_m[2] - app.store["MIS_TAKEOFF_ALT"]) < 0.2


def _corrupt(frame: SensorFrame, rng: random.Random, p: float = 0.3) -> SensorFrame:
    """Each sensor's sample in the frame is replaced by a hostile one with probability p."""

    def bad() -> float:
        return rng.choice([math.nan, math.inf, -math.inf, 1e12, -1e30])

    imu = tuple(replace(s, accel_flu_m_s2=(bad(), 0.0, 9.8)) if rng.random() < p else s for s in frame.imu)
    gps = tuple(
        replace(g, lat_deg=g.lat_deg + rng.choice([0.01, -0.3, bad()])) if rng.random() < p else g
        for g in frame.gps
    )  # 1.1 km / 33 km jumps, or garbage
    baro = tuple(
        replace(b, altitude_amsl_m=rng.choice([bad(), b.altitude_amsl_m + 500.0])) if rng.random() < p else b
        for b in frame.baro
    )
    mag = tuple(
        replace(m, field_flu_gauss=rng.choice([(0.0, 0.0, 0.0), (bad(),) * 3])) if rng.random() < p else m
        for m in frame.mag
    )
    return replace(frame, imu=imu, gps=gps, baro=baro, mag=mag)


@pytest.mark.parametrize("seed", [1, 2])
def test_hostile_sensor_samples_are_rejected_and_the_vehicle_keeps_flying(seed):
    app = _app(seed=seed)
    _hover(app, 8.0)
    sensors = app.sensors
    real = sensors.sample
    rng = random.Random(seed)

    def sample(state):
        frame = real(state)
        return _corrupt(frame, rng)

    sensors.sample = sample
    ekf = app.estimator.ekf
    before = sum(ekf.rejected.values())
    app.run_for(6.0)
    assert sum(ekf.rejected.values()) - before > 100
    assert all(ekf.rejected[k] > 0 for k in ("imu", "gps", "baro", "mag")), ekf.rejected
    st = app.plant.state
    assert app.commander.armed and app.commander.mode == FlightMode.AUTO_LOITER
    # 30 % of every sensor's samples lost: the hold drifts a little, it does not fall or fly off
    assert abs(st.position_m[2] - app.store["MIS_TAKEOFF_ALT"]) < 0.3 and math.hypot(*st.position_m[:2]) < 1.0
    assert app.faults == 0


def test_mass_estimate_learns_in_the_air_only_and_mpc_use_hte_turns_it_off():
    """The in-flight mass estimate (flightcore/control/hover_thrust.py) is frozen while the land
    detector says landed (armed, spooling on the ground) and below 1 m during the take-off,
    learns the 0.65 kg vehicle in the air from the EKF state and the ESC-telemetry rotor speeds
    (within 5 %), and PX4's MPC_USE_HTE = 0 flies the nominal mass."""
    app = _app()
    est = app.controller.hover_thrust
    assert est is not None and app.store["MPC_USE_HTE"] == 1
    app.run_until(2.0)
    assert app.commander.arm().result == 0
    app.run_for(1.0)  # armed, idling on the ground, no reference: nothing to learn
    assert est.updates == 0
    assert app.commander.takeoff().result == 0
    _ = app.run_for(8.0)
    est = app.controller.hover_thrust  # reset at take-off: a new estimate from the nominal mass
    assert est is not None and est.updates > 500
    assert abs(app.controller.mass_kg - 0.65) < 0.0325
    log = app.log_arrays()
    assert np.nanmax(log["mass_kg"]) < 0.6825 and np.nanmin(log["mass_kg"]) > 0.6175
    low = (log["position"][:, 2] < 0.9) & np.isfinite(log["mass_kg"])
    assert np.all(log["mass_kg"][low] == 0.65)  # not learning on or near the ground
    assert app.store.try_set("MPC_USE_HTE", 0) == ""
    assert app.controller.hover_thrust is None and app.controller.mass_kg == 0.65
    app.run_for(2.0)
    assert abs(app.plant.state.position_m[2] - app.store["MIS_TAKEOFF_ALT"]) < 0.2
    assert app.store.try_set("MPC_USE_HTE", 1) == ""
    assert app.controller.hover_thrust is not None
    assert app.store.try_set("MPC_USE_HTE", 2) != ""  # out of range: refused, named
