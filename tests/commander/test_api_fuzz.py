"""Property test: whatever numbers arrive from the wire, the backend answers and never raises."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import CommandResult, FlightMode, MissionItem, OffboardSetpoint
from flightcore.commander import Commander
from flightcore.params import VehicleParams
from flightcore.types import VehicleState

HOME = (10.4232523, 37.8881862, 2450.0)
num = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.none(), st.integers(-(10**9), 10**9))
vec = st.one_of(st.none(), st.tuples(num, num, num))
RESULTS = {
    mavlink.MAV_RESULT_ACCEPTED,
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    mavlink.MAV_RESULT_DENIED,
    mavlink.MAV_RESULT_UNSUPPORTED,
}


@settings(max_examples=int(__import__("os").environ.get("FUZZ_EXAMPLES", "150")), deadline=None)
@given(
    ops=st.lists(
        st.tuples(
            st.integers(0, 11),
            num,
            num,
            num,
            num,
            vec,
            vec,
            st.integers(0, 4095),
            st.sampled_from(list(FlightMode)),
        ),
        max_size=12,
    )
)
def test_backend_never_raises(ops):
    c = Commander(VehicleParams(), *HOME)
    t = 0.0
    for op, a, b, d, e, v1, v2, mask, mode in ops:
        t += 0.05
        r = None
        if op == 0:
            r = c.arm(force=bool(mask & 1))
        elif op == 1:
            r = c.disarm(force=bool(mask & 1))
        elif op == 2:
            r = c.set_mode(mode)
        elif op == 3:
            r = c.takeoff(a, b, d, e)
        elif op == 4:
            r = c.reposition(a, b, d, e)
        elif op == 5:
            r = c.change_speed(a)
        elif op == 6:
            r = c.camera_command(int(mask % 3000), (a, b, d, e))
        elif op == 7:
            c.offboard_setpoint(OffboardSetpoint(t, mask, mask % 12, v1, v2, None, a, b))
        elif op == 8:
            items = [
                MissionItem(
                    0,
                    6,
                    int(mask % 300),
                    1,
                    1,
                    0.0 if a is None else float(a),
                    0,
                    0,
                    0,
                    int(mask) * 1000,
                    int(mask) * 2000,
                    5.0,
                )
            ]
            chk = c.check_mission(items)
            assert chk.result in (mavlink.MAV_MISSION_ACCEPTED,) or chk.reason
            c.set_mission(items)
        elif op == 9:
            r = c.start_mission(mask % 3)
        elif op == 10:
            r = c.set_mission_current(mask % 4)
        else:
            c.on_gcs_heartbeat(a if isinstance(a, float) else t)
        if r is not None:
            assert isinstance(r, CommandResult) and r.result in RESULTS
            assert r.result == mavlink.MAV_RESULT_ACCEPTED or r.reason
        c.update(t, VehicleState.at_rest(t_s=t))
        tel = c.telemetry()
        assert math.isfinite(tel.lat_deg)
        assert tel.battery_remaining_pct == -1 and math.isnan(tel.battery_voltage_v)  # no port: not measured
        c.drain_events()
