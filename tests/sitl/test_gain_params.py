"""Every controller gain is a MAVLink parameter (FC_<GAIN>_<AXIS>, at most 16 characters), and a
gain whose name MAVLink cannot carry stops `sitl run` at start-up instead of going missing."""

from __future__ import annotations

from dataclasses import dataclass, fields

import pytest

from flightcore.api.parameters import ParamError
from flightcore.control.gains import AXES
from flightcore.params import VehicleParams
from sitl import app as sitl_app
from sitl.app import AppError, VehicleApp, gain_param_defs, gain_param_field, gain_param_name, make_controller
from sitl.config import AppConfig


def _cfg(controller: str) -> AppConfig:
    return AppConfig(speed=0.0, network=False, controller=controller, status_interval_s=0.0)


@pytest.mark.parametrize("controller", ["smc", "stsmc", "fuzzy-stsmc"])
def test_every_numeric_gain_of_every_axis_is_a_parameter(controller: str) -> None:
    c = make_controller(controller, VehicleParams())
    expected = {
        (f.name, axis)
        for axis in AXES
        for f in fields(c.base_gains[axis])
        if isinstance(getattr(c.base_gains[axis], f.name), float)
    }
    defs = gain_param_defs(c, lambda *_a: None)
    assert {gain_param_field(d.name) for d in defs} == expected
    assert len(defs) == len(expected)
    for d in defs:
        gain, axis = gain_param_field(d.name)
        assert len(d.name) <= 16
        assert d.default == getattr(c.base_gains[axis], gain)


def test_smc_boundary_layer_gains_appear_under_a_short_name() -> None:
    names = {d.name for d in gain_param_defs(make_controller("smc", VehicleParams()), lambda *_a: None)}
    assert {f"FC_BLAYER_{a.upper()}" for a in AXES} <= names
    assert gain_param_name("boundary_layer", "theta") == "FC_BLAYER_THETA"
    assert gain_param_field("FC_BLAYER_THETA") == ("boundary_layer", "theta")


def test_a_boundary_layer_set_over_mavlink_reaches_the_controller() -> None:
    app = VehicleApp(_cfg("smc"), status_stream=None, record=False)
    assert app.store["FC_BLAYER_Z"] == app.controller.base_gains["z"].boundary_layer
    assert app.store.try_set("FC_BLAYER_Z", 0.25) == ""
    assert app.controller.base_gains["z"].boundary_layer == 0.25


@dataclass(frozen=True)
class _LongGains:
    kp: float
    integral_gain_scale: float  # FC_INTEGRAL_GAIN_SCALE_X: 24 characters


class _LongController:
    name = "long"

    def __init__(self) -> None:
        self.base_gains = {axis: _LongGains(1.0, 2.0) for axis in AXES}


def test_a_gain_name_mavlink_cannot_carry_is_refused_by_name() -> None:
    with pytest.raises(ParamError, match=r"integral_gain_scale.*FC_INTEGRAL_GAIN_SCALE_X"):
        gain_param_defs(_LongController(), lambda *_a: None)


def test_the_app_does_not_start_with_such_a_gain(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sitl_app, "make_controller", lambda _name, _params: _LongController())
    with pytest.raises(AppError, match="integral_gain_scale") as exc:
        VehicleApp(_cfg("smc"), status_stream=None, record=False)
    assert exc.value.exit_code == 2
