"""A changed base gain (PARAM_SET FC_KP_Z -> controller.base_gains['z']) applies on the next tick,
not at the next reset, with the surface integral rescaled so Ki int(e) is continuous."""

from __future__ import annotations

from dataclasses import replace

import pytest

from flightcore.control import CascadeController
from flightcore.control.gains import AXES
from flightcore.params import VehicleParams
from flightcore.types import Reference, VehicleState

P = VehicleParams()


def _state(t: float, z: float) -> VehicleState:
    w = P.hover_omega_rad_s
    return VehicleState.at_rest((0.0, 0.0, z), 0.0, t, (w, w, w, w))


def _ref(z: float) -> Reference:
    return Reference((0.0, 0.0, z), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)


def _run(c, t0: float, n: int, dt: float = 0.001):
    out = None
    for k in range(n):
        t = t0 + k * dt
        out = c.update(_ref(5.0), _state(t, 4.8), t)  # 0.2 m below: the z integral builds up
    return out


@pytest.mark.parametrize("law", ["stsmc", "smc"])
def test_gain_change_applies_on_the_next_tick_and_integral_term_is_continuous(law):
    c = CascadeController(P, law)
    c.reset(_state(0.0, 4.8))
    _run(c, 0.0, 200)
    iz = AXES.index("z")
    old = c.base_gains["z"]
    surf = c._axes[iz].surface
    integral_term = old.ki * surf.integral
    assert surf.integral != 0.0
    new = replace(old, kp=old.kp * 2.0, ki=old.ki * 4.0)
    c.base_gains["z"] = new  # what sitl.app's FC_KP_Z / FC_KI_Z handler does
    out = _run(c, 0.2, 1)
    assert c.current_gains()["z"] == new  # before the fix: still `old` until reset()
    names = list(c.gain_names)
    assert out.gains[names.index("kp_z")] == pytest.approx(new.kp)
    # bumpless: Ki int(e) carried over; the tick then integrates e = -0.2 m over one outer period
    step = -0.2 / c.outer_rate_hz
    assert new.ki * surf.integral == pytest.approx(integral_term + new.ki * step, rel=1e-9)
