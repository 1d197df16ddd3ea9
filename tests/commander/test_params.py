"""PX4-named parameters in the MAVLink store, and the hook that exposes controller gains."""

import pytest

from flightcore.api.parameters import INT32, REAL32, ParamDef, ParamStore
from flightcore.commander import Commander
from flightcore.commander.params import COMMANDER_PARAMS, all_definitions, dataclass_params
from flightcore.control.gains import StsmcAxisGains, default_gains
from flightcore.params import VehicleParams

HOME = (10.4232523, 37.8881862, 2450.0)


def test_px4_names_types_and_defaults():
    store = Commander(VehicleParams(), *HOME).parameters
    expect = {
        "MIS_TAKEOFF_ALT": (2.5, REAL32),
        "MPC_XY_CRUISE": (5.0, REAL32),
        "MPC_LAND_SPEED": (0.7, REAL32),
        "NAV_DLL_ACT": (0, INT32),
        "COM_DL_LOSS_T": (10, INT32),
        "COM_OF_LOSS_T": (1.0, REAL32),
        "COM_OBL_RC_ACT": (0, INT32),
        "GF_ACTION": (2, INT32),
        "GF_MAX_HOR_DIST": (0.0, REAL32),
        "BAT_LOW_THR": (0.15, REAL32),
        "BAT_CRIT_THR": (0.07, REAL32),
        "COM_LOW_BAT_ACT": (0, INT32),
        "COM_DISARM_LAND": (2.0, REAL32),
        "CAL_GYRO0_ID": (1310988, INT32),
    }
    for name, (value, kind) in expect.items():
        assert store[name] == value and store.definition(name).type == kind, name
    assert all(len(d.name) <= 16 for d in COMMANDER_PARAMS)
    assert "out of range" in store.try_set("NAV_DLL_ACT", 9)
    assert store.try_set("MIS_TAKEOFF_ALT", 5.0) == "" and store["MIS_TAKEOFF_ALT"] == 5.0


def test_existing_store_keeps_app_values():
    store = ParamStore([ParamDef("MIS_TAKEOFF_ALT", 6.0, REAL32, 0.0, 80.0)])
    c = Commander(VehicleParams(), *HOME, parameters=store)
    assert c.parameters is store and store["MIS_TAKEOFF_ALT"] == 6.0 and "RTL_RETURN_ALT" in store


def test_controller_gains_as_parameters():
    applied = []
    defs = dataclass_params("FC_Z", default_gains().stsmc["z"], applied.append)
    assert [d.name for d in defs] == ["FC_Z_KP", "FC_Z_KI", "FC_Z_KD", "FC_Z_K1", "FC_Z_K2"]
    c = Commander(VehicleParams(), *HOME, extra_params=defs)
    store = c.parameters
    assert store["FC_Z_KP"] == 6.0
    assert store.try_set("FC_Z_K1", 1.5) == ""
    assert applied[-1] == StsmcAxisGains(kp=6.0, ki=9.0, kd=1.0, k1=1.5, k2=1.0)
    problem = store.try_set("FC_Z_KD", -1.0)  # the gain set's own validation refuses it
    assert problem and store["FC_Z_KD"] == 1.0 and len(applied) == 1
    with pytest.raises(ValueError, match="duplicate"):
        all_definitions(defs + defs)
    with pytest.raises(ValueError, match="16 characters"):
        dataclass_params("FC_VERYLONGPREFIX", default_gains().stsmc["z"], applied.append)


def test_every_commander_parameter_has_a_unit_field_and_names_its_source():
    """Units and sources are fields of the definition (docs/commander.md prints them), not text
    inside the description: every definition says where its default comes from, its unit is one
    of the SI-style units used, and no description still carries a bracketed unit or a
    "(default: ...)" suffix."""
    units = {"", "m", "m/s", "m/s^2", "s", "deg/s", "V", "Ohm", "mAh"}
    for p in COMMANDER_PARAMS:
        assert p.source.startswith(("PX4", "airframe", "wheatcopter")), (p.name, p.source)
        assert p.unit in units, (p.name, p.unit)
        assert "(default:" not in p.description and not p.description.endswith("]"), p.name
    by_name = {p.name: p for p in COMMANDER_PARAMS}
    assert (by_name["MPC_XY_CRUISE"].unit, by_name["MPC_XY_CRUISE"].source) == ("m/s", "PX4")
    assert by_name["BAT1_N_CELLS"].unit == "" and by_name["BAT1_N_CELLS"].source.startswith("airframe")
    # the fields are optional for other definitions and default to empty
    assert (ParamDef("X", 1.0).unit, ParamDef("X", 1.0).source) == ("", "")
