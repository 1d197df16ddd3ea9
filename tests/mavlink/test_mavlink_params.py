"""ParamStore and the parameter protocol (docs/references.md P6): list (paced), read by name/index, set
with range/type checks, PX4 byte-wise INT32 encoding."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.parameters import INT32, REAL32, ParamDef, ParamError, ParamStore
from mavlink_bridge.params import decode_wire, encode_wire

M = mavlink


def test_bytewise_int32_is_px4_encoding():
    # PX4/MAVSDK: the int32's bytes reinterpreted as float32 (CAL_GYRO0_ID = 1311244)
    wire = encode_wire(1311244, INT32)
    assert struct.pack("<f", wire) == struct.pack("<i", 1311244)
    assert wire != 1311244.0 and decode_wire(wire, INT32) == 1311244
    assert math.isnan(encode_wire(-1, INT32)) and decode_wire(encode_wire(-1, INT32), INT32) == -1
    assert encode_wire(2.5, REAL32) == 2.5


@given(
    st.integers(-(2**31), 2**31 - 1).filter(
        lambda v: not (0x7F800001 <= v <= 0x7FBFFFFF or -8388607 <= v <= -4194305)
    )
)
def test_bytewise_round_trip_property(v):
    assert decode_wire(encode_wire(v, INT32), INT32) == v


def test_paramdef_validation_names_the_problem():
    with pytest.raises(ParamError, match="1-16 characters"):
        ParamDef("THIS_NAME_IS_TOO_LONG", 1.0)
    with pytest.raises(ParamError, match="MPC_XY_CRUISE: default 50"):
        ParamDef("MPC_XY_CRUISE", 50.0, REAL32, 0.0, 20.0)
    with pytest.raises(ParamError, match="type 3"):
        ParamDef("X", 1, 3)
    store = ParamStore([ParamDef("A", 1.0)])
    with pytest.raises(ParamError, match="twice"):
        store.register(ParamDef("A", 2.0))


def test_store_set_range_type_and_on_change():
    seen = []

    def on_change(name, value):
        if value == 13:
            raise ValueError("unlucky")
        seen.append((name, value))

    s = ParamStore(
        [
            ParamDef("NAV_DLL_ACT", 0, INT32, 0, 6, on_change=on_change),
            ParamDef("MIS_TAKEOFF_ALT", 2.5, REAL32, 0, 100),
        ]
    )
    assert s.try_set("NAV_DLL_ACT", 2) == "" and s["NAV_DLL_ACT"] == 2 and seen == [("NAV_DLL_ACT", 2)]
    assert "out of range" in s.try_set("NAV_DLL_ACT", 7)
    assert "not an integer" in s.try_set("NAV_DLL_ACT", 1.5)
    assert "NaN" in s.try_set("MIS_TAKEOFF_ALT", math.nan)
    assert "no parameter" in s.try_set("NOPE", 1)
    s.definition("NAV_DLL_ACT")
    s2 = ParamStore([ParamDef("LUCK", 0, INT32, 0, 20, on_change=on_change)])
    assert "unlucky" in s2.try_set("LUCK", 13) and s2["LUCK"] == 0


def test_load_qgc_params_file(tmp_path):
    s = ParamStore(
        [ParamDef("MIS_TAKEOFF_ALT", 2.5, REAL32, 0, 100), ParamDef("NAV_DLL_ACT", 0, INT32, 0, 6)]
    )
    f = tmp_path / "p.params"
    f.write_text("# comment\n1\t1\tMIS_TAKEOFF_ALT\t7.5\t9\nNAV_DLL_ACT 2\n")
    assert s.load_file(f) == 2 and s["MIS_TAKEOFF_ALT"] == 7.5 and s["NAV_DLL_ACT"] == 2
    f.write_text("NAV_DLL_ACT 9\n")
    with pytest.raises(ParamError, match=r"p.params:1: NAV_DLL_ACT: 9.0 out of range"):
        s.load_file(f)


def _values(msgs):
    return [m for m in msgs if m.get_type() == "PARAM_VALUE"]


def test_request_list_is_complete_indexed_and_paced(harness):
    c = harness.client("gcs", sysid=255, compid=190)
    n = len(harness.backend.parameters)
    c.send(M.MAVLink_param_request_list_message(1, 0))
    first_tick = _values(harness.collect(c, 1, dt=0.001))
    assert 0 < len(first_tick) <= 20  # paced: never the whole list in one burst
    got = first_tick + _values(harness.collect(c, 100))
    assert sorted(m.param_index for m in got) == list(range(n))
    assert all(m.param_count == n for m in got)
    by_name = {m.param_id: m for m in got}
    assert by_name["CAL_GYRO0_ID"].param_type == INT32
    assert decode_wire(by_name["CAL_GYRO0_ID"].param_value, INT32) == 1311244
    assert by_name["MIS_TAKEOFF_ALT"].param_type == REAL32 and by_name["MIS_TAKEOFF_ALT"].param_value == 2.5


def test_read_by_name_and_index(harness):
    c = harness.client("api")
    c.send(M.MAVLink_param_request_read_message(1, 1, b"RTL_RETURN_ALT", -1))
    pv = harness.wait(c, "PARAM_VALUE")
    assert pv.param_id == "RTL_RETURN_ALT" and pv.param_value == 60.0 and pv.param_index == 1
    c.send(M.MAVLink_param_request_read_message(1, 1, b"", 3))
    assert harness.wait(c, "PARAM_VALUE").param_id == "NAV_DLL_ACT"
    c.send(M.MAVLink_param_request_read_message(1, 1, b"NO_SUCH", -1))
    err = harness.wait(c, "PARAM_ERROR")
    assert err.error == M.MAV_PARAM_ERROR_DOES_NOT_EXIST and (err.target_system, err.target_component) == (
        245,
        190,
    )


def test_set_takeoff_alt_round_trip_like_mavsdk(harness):
    c = harness.client("api")
    c.send(M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 5.0, REAL32))
    pv = harness.wait(c, "PARAM_VALUE")
    assert (pv.param_id, pv.param_value, pv.param_type) == ("MIS_TAKEOFF_ALT", 5.0, REAL32)
    assert harness.backend.parameters["MIS_TAKEOFF_ALT"] == 5.0
    c.send(M.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    assert harness.wait(c, "PARAM_VALUE").param_value == 5.0


def test_set_int_param_bytewise(harness):
    c = harness.client("api")
    c.send(M.MAVLink_param_set_message(1, 1, b"NAV_DLL_ACT", encode_wire(2, INT32), INT32))
    pv = harness.wait(c, "PARAM_VALUE")
    assert pv.param_type == INT32 and decode_wire(pv.param_value, INT32) == 2
    assert harness.backend.parameters["NAV_DLL_ACT"] == 2
    c.send(M.MAVLink_param_set_message(1, 1, b"NEG_INT", encode_wire(-5, INT32), INT32))
    assert decode_wire(harness.wait(c, "PARAM_VALUE").param_value, INT32) == -5


@pytest.mark.parametrize(
    "name, wire, ptype, why",
    [
        (b"NAV_DLL_ACT", encode_wire(9, INT32), INT32, "out of range"),
        (b"MPC_XY_CRUISE", 100.0, REAL32, "out of range"),
        (b"MPC_XY_CRUISE", math.nan, REAL32, "NaN"),
        (b"MPC_XY_CRUISE", 5.0, INT32, "is REAL32"),
    ],
)
def test_refused_set_keeps_value_and_says_why(harness, name, wire, ptype, why):
    c = harness.client("api")
    before = harness.backend.parameters[name.decode()]
    c.send(M.MAVLink_param_set_message(1, 1, name, wire, ptype))
    err = harness.wait(c, "PARAM_ERROR")
    assert err.param_id == name.decode() and err.error == M.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    pv = harness.wait(c, "PARAM_VALUE")  # the unchanged value, for clients without PARAM_ERROR
    assert decode_wire(pv.param_value, pv.param_type) == before
    assert why in harness.wait(c, "STATUSTEXT").text
    assert harness.backend.parameters[name.decode()] == before


def test_vehicle_side_change_is_announced_on_every_link(harness):
    gcs, api = harness.client("gcs"), harness.client("api")
    gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    api.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    harness.step(2)
    harness.backend.parameters.set("RTL_RETURN_ALT", 42.0)  # e.g. the vehicle loading --params
    for c in (gcs, api):
        pv = harness.wait(c, "PARAM_VALUE")
        assert (pv.param_id, pv.param_value, pv.param_index) == ("RTL_RETURN_ALT", 42.0, 1)


def test_set_is_answered_once_per_link(harness):
    c = harness.client("api")
    c.send(M.MAVLink_param_set_message(1, 1, b"MPC_XY_CRUISE", 5.0, REAL32))  # unchanged value
    c.send(M.MAVLink_param_set_message(1, 1, b"RTL_RETURN_ALT", 30.0, REAL32))
    got = [m.param_id for m in harness.collect(c, 3) if m.get_type() == "PARAM_VALUE"]
    assert got == ["MPC_XY_CRUISE", "RTL_RETURN_ALT"]
