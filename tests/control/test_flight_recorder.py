"""flightcore.loop.FlightRecorder, the one flight-log recorder (simulate and sitl run): rows with
no reference or no controller output, chunks, and the columns against the appended values."""

import math

import numpy as np

from flightcore.control.registry import make_controller
from flightcore.loop import FlightRecorder
from flightcore.params import VehicleParams
from flightcore.types import Reference, VehicleState


def test_rows_without_output_or_reference_are_nan_and_the_rest_is_kept():
    p = VehicleParams()
    ctrl = make_controller("stsmc", p)
    rec = FlightRecorder()
    states = [VehicleState.at_rest((0.1 * k, 0.0, 0.2 * k), 0.3, t_s=0.01 * k) for k in range(6)]
    ref = Reference((1.0, 2.0, 3.0), yaw_rad=0.5)
    out = ctrl.update(ref, states[0], 0.0)
    # disarmed on the ground first (no reference, no output), then flying with one held output
    for k, st in enumerate(states):
        flying = k >= 2
        rec.append(0.01 * k, st, ref if flying else None, out if flying else None)
    log = rec.log(ctrl, plant_name="thesis")
    assert len(rec) == 6 and log.t.tolist() == [0.01 * k for k in range(6)]
    assert (
        np.isnan(log.u[:2]).all() and np.isnan(log.mass_kg[:2]).all() and np.isnan(log.ref_position[:2]).all()
    )
    assert (log.u[2:] == np.array(out.u)).all() and (log.mass_kg[2:] == out.mass_kg).all()
    assert log.ref_euler[2:, 2].tolist() == [0.5] * 4 and math.isnan(
        log.ref_euler[0, 2]
    )  # psi_ref: the reference's
    assert log.position[:, 2].tolist() == [0.2 * k for k in range(6)]
    assert log.gains.shape == (6, len(ctrl.gain_names))
    chunk = rec.log(ctrl, start=1, end=4)
    assert chunk.t.tolist() == log.t[1:4].tolist() and np.array_equal(chunk.u, log.u[1:4], equal_nan=True)
    rec.append(0.06, states[-1], ref, out)  # a log copies unless asked to share: more rows may come
    assert len(rec.log(ctrl).t) == 7
