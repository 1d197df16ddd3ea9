"""Closed loop on the thesis plant with the STSMC cascade: takeoff -> hover -> land -> disarm,
on the true state and on the EKF with px4-sitl sensor noise."""

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode

from .commander_loop import ClosedLoop


@pytest.mark.parametrize("estimator", ["truth", "ekf"])
def test_takeoff_hover_land_autodisarm(estimator):
    cl = ClosedLoop(estimator=estimator)
    cl.settle(1.0)
    assert cl.cmd.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.cmd.takeoff().result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.run_until(lambda: cl.cmd.landed_state == mavlink.MAV_LANDED_STATE_TAKEOFF, 2.0)
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LOITER, 10.0)
    cl.run(0.5)
    assert cl.cmd.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    cl.run(5.0)
    z = cl.plant.state.position_m[2]
    assert z == pytest.approx(2.5, abs=0.3 if estimator == "ekf" else 0.02)  # MIS_TAKEOFF_ALT
    assert cl.cmd.land().result == mavlink.MAV_RESULT_ACCEPTED
    assert cl.run_until(lambda: cl.cmd.landed_state == mavlink.MAV_LANDED_STATE_LANDING, 1.0)
    assert cl.run_until(lambda: cl.cmd.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND, 15.0)
    t_landed = cl.t
    assert cl.run_until(lambda: not cl.cmd.armed, 5.0)
    assert cl.t - t_landed == pytest.approx(2.0, abs=0.05)  # COM_DISARM_LAND
    assert cl.plant.state.position_m[2] < 0.05
    texts = cl.texts()
    for expected in (
        "Armed by external command",
        "Takeoff complete, holding",
        "Landing detected",
        "Disarmed by landing",
    ):
        assert expected in texts
    tr = cl.trace
    if estimator == "ekf":
        assert tr.rms(tr.est_err_xy) < 0.5 and tr.rms(tr.est_err_z) < 0.3
        assert tr.rms(tr.err_xy) < 0.5 and tr.rms(tr.err_z) < 0.4
    else:
        assert tr.rms(tr.err_xy) < 0.01 and tr.rms(tr.err_z) < 0.05
    telem = cl.cmd.telemetry()
    assert telem.battery_consumed_mah > 0 and not telem.armed


def test_hover_in_wind_holds_position():
    """3 m/s west wind with 1 m/s gusts (sitl.wind) as the plant's disturbance: the commander's
    hold and the STSMC keep the vehicle near its hold point."""
    from sitl.wind import WindModel

    cl = ClosedLoop()
    wind = WindModel.from_config(3.0, 270.0, 1.0, seed=11)
    cl.plant.disturbance = lambda t: wind.wrench(t, cl.plant.state.velocity_m_s)
    cl.settle(0.2)
    cl.cmd.arm()
    cl.cmd.takeoff()
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LOITER, 10.0)
    n0 = len(cl.trace.err_xy)
    cl.run(15.0)
    err = cl.trace.err_xy[n0:]
    assert max(err) < 0.5 and cl.trace.rms(err) < 0.25, (max(err), cl.trace.rms(err))
    f = wind.wrench(cl.t, (0.0, 0.0, 0.0)).force_world_n
    assert f[0] > 0.1  # the wind really pushes east
