"""fuzzy-stsmc flies on the EKF estimate of the `sitl run` vehicle (in process, no sockets).

The issue-3 report had fuzzy-stsmc unstable on the estimate (roll 0.5 rad rms, peaks 1.58 rad,
yaw swinging +-2.8 rad in a 10 m square). On the current tree it flies the square bounded, but
noisier than the fixed-gain STSMC (its attitude gains are several times larger and amplify the
estimate's noise): measured with seed 0, 2 m/s wind, 6 m square, tilt max 0.46 rad, roll rms
0.11 rad (STSMC 0.26, 0.07), yaw error max 0.24 rad (STSMC 0.02), position error max 0.24 m
(STSMC 0.30). The in-flight mass estimate stays within 0.64-0.66 kg of the true 0.65 kg here;
learnt from the commanded rotor speeds instead of the ESC telemetry the EKF state now carries,
it ran 6-10 % heavy and tipped fuzzy-stsmc into oscillation (tilt 1.3-1.4 rad) in 3 of 6 seeds
(flightcore/vehicle/estimator.py, EkfEstimator). The bounds below are ~1.5x the measured values,
far below the reported failure.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.app import VehicleApp
from sitl.config import AppConfig, WindConfig
from sitl.missions import square_mission


def _fly_square(controller: str, side_m: float = 6.0, duration_s: float = 25.0) -> dict:
    cfg = AppConfig(
        speed=0.0,
        seed=0,
        controller=controller,
        network=False,
        status_interval_s=0.0,
        estimator="ekf",
        wind=WindConfig(2.0, 270.0, 0.5),
    )
    app = VehicleApp(cfg, status_stream=None, record=True)
    with app:
        app.run_until(3.0)
        app.commander.set_mission(square_mission(app.commander.frame, side_m))
        assert app.commander.start_mission().result == 0
        app.run_until(3.0 + duration_s, until=lambda: not app.commander.armed)
    return app.log_arrays()


def test_fuzzy_stsmc_flies_a_square_on_the_ekf_estimate():
    log = _fly_square("fuzzy-stsmc")
    t = log["t"]
    flying = (t > 5.0) & log["armed"] & np.isfinite(log["ref_position"][:, 0])
    assert flying.sum() > 1500  # >= 15 s of mission at the 100 Hz log rate
    roll, pitch = log["euler"][flying, 0], log["euler"][flying, 1]
    yaw_err = np.angle(np.exp(1j * (log["euler"][flying, 2] - log["ref_yaw"][flying])))
    pos_err = np.linalg.norm(log["position"][flying] - log["ref_position"][flying], axis=1)
    assert np.isfinite(log["u"][flying]).all()
    assert max(np.abs(roll).max(), np.abs(pitch).max()) < 0.7  # rad (failure: 1.58)
    assert math.sqrt(float(np.mean(roll**2))) < 0.17  # rad rms (failure: 0.5)
    assert np.abs(yaw_err).max() < 0.35  # rad (failure: +-2.8)
    assert pos_err.max() < 0.4  # m, true position vs reference
    mass = log["mass_kg"][flying]
    assert np.nanmin(mass) > 0.62 and np.nanmax(mass) < 0.68  # kg: learnt near the true 0.65
