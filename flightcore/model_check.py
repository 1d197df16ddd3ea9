"""Open-loop model verification, Section 3.2: hover, rise, descend, roll, pitch, yaw.

Each case sets U1..U4 as the thesis does, turns them into rotor speeds with the mixer
(eqs 3.52-3.55), holds those speeds on a plant for 1 s and reports how each axis moved.
Expected directions follow eqs 3.46-3.55 (docs/thesis.md slip 2: for U4 > 0 rotors 2 and 4 speed up,
not 1 and 3 as the Section 3.2 text says):

* hover (U1 = mg, from 5 m): nothing moves; w = 225.7 rad/s.
* rise (U1 = 8 N, from the ground): z rises; w = 252.8 rad/s.
* descend (U1 = 5 N, from 5 m): z falls; w = 199.8 rad/s.
* roll (U2 = 1e-4 N m): phi > 0, the vehicle drifts to -y (eq. 3.47) and sinks (eq. 3.48).
* pitch (U3 = 1e-4 N m): theta > 0, drifts to +x (eq. 3.46) and sinks.
* yaw (U4 = 1e-4 N m): psi > 0 (counter-clockwise seen from above), position unchanged.

Rotor speeds against the Section 3.2 text: pitch gives w1 = w4 = 225.689, w2 = w3 = 225.667 rad/s
(text: 225.69 and 225.665). Roll gives w1 = w2 = 225.689, w3 = w4 = 225.667 (text: 225.690 and
225.695 — above hover, which cannot lower the thrust on that side: a slip). Yaw gives
w2 = w4 = 225.752, w1 = w3 = 225.604 (text: 225.76 and 225.6 with the pairs swapped, docs/thesis.md slip 2).

The plant is found by entry point (`flightcore.ports.load_plant_class`): flightcore never imports
the simulator. An axis counts as moved when |change| > `MOVE_THRESHOLD` (1e-9 m or rad; the
smallest real effect, the roll/pitch sink, is about 7e-6 m after 1 s).
"""

from __future__ import annotations

from typing import Any

from tabulate import tabulate

from flightcore.mixer import Mixer
from flightcore.params import VehicleParams
from flightcore.ports import load_plant_class
from flightcore.types import VehicleState

MOVE_THRESHOLD = 1e-9
AXES = ("x", "y", "z", "phi", "theta", "psi")
CASE_NAMES = ("hover", "rise", "descend", "roll", "pitch", "yaw")
_TORQUE_NM = 1e-4  # Section 3.2's roll, pitch and yaw inputs


def _cases(
    params: VehicleParams,
) -> dict[str, tuple[tuple[float, float, float, float], float, dict[str, str]]]:
    """name -> (U1..U4, start altitude m, expected moves of the non-'0' axes)."""
    mg = params.weight_n
    t = _TORQUE_NM
    return {
        "hover": ((mg, 0.0, 0.0, 0.0), 5.0, {}),
        "rise": ((8.0, 0.0, 0.0, 0.0), 0.0, {"z": "+"}),
        "descend": ((5.0, 0.0, 0.0, 0.0), 5.0, {"z": "-"}),
        "roll": ((mg, t, 0.0, 0.0), 5.0, {"phi": "+", "y": "-", "z": "-"}),
        "pitch": ((mg, 0.0, t, 0.0), 5.0, {"theta": "+", "x": "+", "z": "-"}),
        "yaw": ((mg, 0.0, 0.0, t), 5.0, {"psi": "+"}),
    }


def _sign(v: float) -> str:
    return "+" if v > MOVE_THRESHOLD else ("-" if v < -MOVE_THRESHOLD else "0")


def verify_model(
    plant_name_or_class: str | type = "thesis",
    params: VehicleParams | None = None,
    duration_s: float = 1.0,
    dt_s: float = 0.001,
) -> dict[str, dict[str, Any]]:
    """Run the six Section 3.2 cases; result keyed hover, rise, descend, roll, pitch, yaw."""
    params = params or VehicleParams()
    plant_cls = (
        load_plant_class(plant_name_or_class) if isinstance(plant_name_or_class, str) else plant_name_or_class
    )
    mixer = Mixer(params)
    n = max(1, round(duration_s / dt_s))
    results: dict[str, dict[str, Any]] = {}
    for name, (u, z0, expected_moves) in _cases(params).items():
        omega = mixer.inverse(*u)
        plant = plant_cls(params)
        start = VehicleState.at_rest((0.0, 0.0, z0), rotor_speed_rad_s=omega)
        plant.reset(start)
        state = start
        for _ in range(n):
            state = plant.step(omega, dt_s)
        dpos = [b - a for a, b in zip(start.position_m, state.position_m)]
        deul = [b - a for a, b in zip(start.euler_rad, state.euler_rad)]
        moves = {axis: _sign(v) for axis, v in zip(AXES, dpos + deul)}
        expected = {axis: expected_moves.get(axis, "0") for axis in AXES}
        results[name] = {
            "rotor_speeds_rad_s": list(omega),
            "u": list(u),
            "delta_position_m": dpos,
            "delta_euler_rad": deul,
            "moves": moves,
            "expected_moves": expected,
            "as_expected": moves == expected,
            "duration_s": n * dt_s,
        }
    return results


def render_table(results: dict[str, dict[str, Any]]) -> str:
    """The verify-model results as a text table (one row per case)."""
    rows = []
    for name, r in results.items():
        w = r["rotor_speeds_rad_s"]
        rows.append(
            [
                name,
                *(f"{v:.4g}" for v in r["u"]),
                *(f"{v:.3f}" for v in w),
                *(f"{v:+.3e}" for v in r["delta_position_m"] + r["delta_euler_rad"]),
                " ".join(f"{a}{m}" for a, m in r["moves"].items()),
                "yes" if r["as_expected"] else "NO",
            ]
        )
    headers = [
        "case",
        "U1 N",
        "U2 N m",
        "U3 N m",
        "U4 N m",
        "w1",
        "w2",
        "w3",
        "w4",
        "dx m",
        "dy m",
        "dz m",
        "dphi",
        "dtheta",
        "dpsi",
        "moves (1 s)",
        "as eqs",
    ]
    return tabulate(rows, headers=headers, tablefmt="simple", disable_numparse=True)
