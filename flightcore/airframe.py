"""Airframe files: the vehicle an external simulator (or a real frame) flies, in one TOML file.

The controller and the mixer work in rotor speeds (eqs 3.5, 3.27-3.29: thrust k_T w^2, yaw
torque k_D w^2). A simulator or an ESC takes a normalised motor command u in [0, 1] instead
(PX4's HIL_ACTUATOR_CONTROLS, `pwm_out_sim`), and each simulator maps u to thrust its own way
(docs/references.md H1.4): Gazebo-classic w = 1000 u + 100 rad/s and thrust
5.84e-6 w^2 (quadratic in u, with offset); jMAVSim thrust = 4.0 u N (linear). An airframe file
says which, so the mixer's rotor speeds are converted to u through the inverse of that curve.

    name = "gazebo-classic-iris"
    [body]
    mass_kg = 1.545
    inertia_kg_m2 = [0.029125, 0.029125, 0.055225]     # Ixx, Iyy, Izz (body axes)
    gravity_m_s2 = 9.80665
    [geometry]                                          # either a symmetric X ...
    arm_length_m = 0.23                                 #   (centre to rotor)
    [[geometry.rotor]]                                  # ... or four rotors, PX4 order
    position_frd_m = [0.13, 0.22]                       #   x forward, y right (PX4 CA_ROTORn_PX/PY)
    spin = "ccw"                                        #   seen from above
    [motor]
    curve = "rotor-speed"    # w = omega_per_u * u + omega_offset; thrust = k_thrust w^2
    omega_per_u_rad_s = 1000.0
    omega_offset_rad_s = 100.0
    k_thrust_n_s2 = 5.84e-6
    moment_constant_m = 0.06 # yaw torque = moment_constant * thrust (PX4 CA_ROTORn_KM)
    # curve = "thrust": thrust_n = [c0, c1, c2] (c0 + c1 u + c2 u^2), linear when c2 = 0;
    #                   torque_nm = [d0, d1, d2] optional, proportional to the thrust curve
    time_constant_up_s = 0.0125
    time_constant_down_s = 0.025
    rotor_inertia_kg_m2 = 2.74e-4
    u_idle = 0.0             # command of an armed, idling motor
    u_max = 1.0

Rotor order. The file lists rotors in PX4's quad-X actuator order (HIL_ACTUATOR_CONTROLS
controls[0..3], CA_ROTOR0..3): 0 front-right CCW, 1 rear-left CCW, 2 front-left CW, 3 rear-right
CW (identical in PX4, jMAVSim, Gazebo-classic iris and ArduPilot). The mixer numbers them as the
thesis does (flightcore.mixer: 1 rear-left CCW, 2 front-left CW, 3 front-right CCW, 4 rear-right
CW), so PX4 index i is mixer rotor `PX4_TO_MIXER[i]` (0-based).

Geometry. The thesis mixer is a symmetric X (one arm length l, moment arm l / sqrt 2 about both
axes). Rotor positions that are not symmetric (the iris: 0.13 m forward, 0.20-0.22 m sideways)
are reduced to the arm whose moment arm is the mean of the forward and sideways ones;
`geometry_asymmetry` says how far the true arms are from it (the controller's torque authority
is off by that fraction about roll and pitch, in opposite senses), and is printed by
`flightcore hil`.

A "thrust" curve has no rotor speed: the mixer still works in a virtual rotor speed
w = sqrt(thrust / k_thrust) (k_thrust from the file, or chosen so that u_max is 1000 rad/s), and
the rotor inertia (gyroscopic term) is 0 unless given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from flightcore.params import ParameterError, VehicleParams
from flightcore.tomlfile import read_toml
from flightcore.types import Vec4

# PX4 actuator index -> 0-based mixer rotor (module docstring): FR=3, RL=1, FL=2, RR=4.
PX4_TO_MIXER: tuple[int, int, int, int] = (2, 0, 1, 3)
# (sign of x forward, sign of y right, spin) per PX4 index, body FRD
PX4_QUAD_X: tuple[tuple[int, int, str], ...] = ((1, 1, "ccw"), (-1, -1, "ccw"), (1, -1, "cw"), (-1, 1, "cw"))
PX4_ROTOR_NAMES = ("front-right", "rear-left", "front-left", "rear-right")
BUILTIN_AIRFRAMES = ("thesis", "gazebo-classic-iris")
_VIRTUAL_OMEGA_MAX_RAD_S = 1000.0


class AirframeError(ValueError):
    """An airframe file is missing, malformed, or describes an impossible vehicle."""


@dataclass(frozen=True, slots=True)
class MotorCurve:
    """Motor command u -> thrust (N) and rotor speed (rad/s) of one rotor, and back.

    thrust_n(u) = c0 + c1 u + c2 u^2 (increasing on [u_idle, u_max]); the rotor speed the mixer
    works in is w = sqrt(thrust / k_thrust_n_s2)."""

    thrust_coeffs_n: tuple[float, float, float]
    k_thrust_n_s2: float
    moment_constant_m: float
    u_idle: float = 0.0
    u_max: float = 1.0

    def thrust_n(self, u: float) -> float:
        c0, c1, c2 = self.thrust_coeffs_n
        return c0 + u * (c1 + u * c2)

    def omega_rad_s(self, u: float) -> float:
        """Rotor speed of command u (clamped to [u_idle, u_max])."""
        u = min(max(u, self.u_idle), self.u_max)
        return math.sqrt(max(self.thrust_n(u), 0.0) / self.k_thrust_n_s2)

    def u_from_thrust(self, thrust_n: float) -> float:
        """Inverse of the thrust curve, clamped to [u_idle, u_max] (NaN -> u_idle)."""
        c0, c1, c2 = self.thrust_coeffs_n
        d = thrust_n - c0
        if not d > 0.0:  # also NaN
            return self.u_idle
        # the root of c2 u^2 + c1 u - d = 0 in the form without cancellation (c2 may be 0)
        u = 2.0 * d / (c1 + math.sqrt(c1 * c1 + 4.0 * c2 * d))
        return min(max(u, self.u_idle), self.u_max)

    def u_from_omega(self, omega_rad_s: float) -> float:
        """Command that makes rotor speed omega (the mixer's output -> u)."""
        return self.u_from_thrust(self.k_thrust_n_s2 * omega_rad_s * omega_rad_s)


@dataclass(frozen=True, slots=True)
class Airframe:
    """One vehicle: body, geometry and motor curve (module docstring). Build with
    `load_airframe`."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    gravity_m_s2: float
    arm_length_m: float  # symmetric-X equivalent (module docstring)
    geometry_asymmetry: float  # |roll arm - pitch arm| / (2 * mean arm); 0 for a symmetric X
    motor: MotorCurve
    time_constant_up_s: float
    time_constant_down_s: float
    rotor_inertia_kg_m2: float
    linear_drag_n_s_m: float = 0.0
    description: str = ""
    source: str = ""

    def vehicle_params(self) -> VehicleParams:
        """The controller's, mixer's and plant's parameters (one lag: the rising one, which the
        attitude loop sees; a plant lags falling speeds by it too)."""
        m = self.motor
        return VehicleParams(
            mass_kg=self.mass_kg,
            ixx_kg_m2=self.inertia_kg_m2[0],
            iyy_kg_m2=self.inertia_kg_m2[1],
            izz_kg_m2=self.inertia_kg_m2[2],
            k_thrust_n_s2=m.k_thrust_n_s2,
            k_drag_nm_s2=m.moment_constant_m * m.k_thrust_n_s2,
            rotor_inertia_kg_m2=self.rotor_inertia_kg_m2,
            arm_length_m=self.arm_length_m,
            gravity_m_s2=self.gravity_m_s2,
            omega_min_rad_s=m.omega_rad_s(m.u_idle),
            omega_max_rad_s=m.omega_rad_s(m.u_max),
            motor_time_constant_s=self.time_constant_up_s,
            linear_drag_n_s_m=self.linear_drag_n_s_m,
        )

    @property
    def hover_command(self) -> float:
        """u at which four rotors carry the weight: the curve's inverse at m g / 4."""
        return self.motor.u_from_thrust(self.mass_kg * self.gravity_m_s2 / 4.0)

    def commands_from_rotor_speeds(
        self, omega_rad_s: Vec4, armed: bool = True
    ) -> tuple[float, float, float, float]:
        """Mixer rotor speeds (mixer order) -> motor commands in PX4 order, in [0, 1].

        Disarmed, or a rotor commanded to exactly 0 (stopped): 0, as PX4 sends for a
        disarmed output."""
        if not armed:
            return (0.0, 0.0, 0.0, 0.0)
        f = self.motor.u_from_omega
        out = []
        for i in PX4_TO_MIXER:
            w = omega_rad_s[i]
            out.append(0.0 if w == 0.0 else f(w))
        return (out[0], out[1], out[2], out[3])

    def rotor_speeds_from_commands(self, controls: Vec4, armed: bool = True) -> Vec4:
        """Motor commands in PX4 order -> rotor speeds in mixer order (a simulator's side).

        Disarmed: all 0 (stopped), as Gazebo-classic does. Non-finite commands stop that rotor."""
        if not armed:
            return (0.0, 0.0, 0.0, 0.0)
        w = [0.0, 0.0, 0.0, 0.0]
        f = self.motor.omega_rad_s
        for px4_i, mixer_i in enumerate(PX4_TO_MIXER):
            u = controls[px4_i]
            w[mixer_i] = f(u) if math.isfinite(u) else 0.0
        return (w[0], w[1], w[2], w[3])


# ------------------------------------------------------------------------------------------------
# Loading and validation
# ------------------------------------------------------------------------------------------------
def _number(
    table: dict[str, Any],
    key: str,
    where: str,
    *,
    positive: bool = False,
    non_negative: bool = False,
    default: float | None = None,
) -> float:
    if key not in table:
        if default is not None:
            return default
        raise AirframeError(f"{where}: missing {key}")
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise AirframeError(f"{where}.{key}: expected a finite number, got {v!r}")
    if positive and v <= 0.0:
        raise AirframeError(f"{where}.{key}: must be > 0, got {v!r}")
    if non_negative and v < 0.0:
        raise AirframeError(f"{where}.{key}: must be >= 0, got {v!r}")
    return float(v)


def _numbers(table: dict[str, Any], key: str, where: str, n_min: int, n_max: int) -> tuple[float, ...]:
    v = table.get(key)
    if not isinstance(v, list) or not n_min <= len(v) <= n_max:
        raise AirframeError(
            f"{where}.{key}: expected a list of {n_min}"
            f"{'' if n_min == n_max else f'-{n_max}'} numbers, got {v!r}"
        )
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise AirframeError(f"{where}.{key}[{i}]: expected a finite number, got {x!r}")
        out.append(float(x))
    return tuple(out)


def _unknown(table: dict[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise AirframeError(
            f"{where}: unknown key(s) {', '.join(extra)} (allowed: {', '.join(sorted(allowed))})"
        )


def _table(data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    t = data.get(key)
    if not isinstance(t, dict):
        raise AirframeError(f"{where}: missing [{key}] table")
    return t


def _geometry(g: dict[str, Any], where: str) -> tuple[float, float]:
    """(symmetric-X arm length, asymmetry) from [geometry]."""
    _unknown(g, {"arm_length_m", "rotor"}, where)
    if ("arm_length_m" in g) == ("rotor" in g):
        raise AirframeError(
            f"{where}: give either arm_length_m (symmetric X) or four "
            "[[geometry.rotor]] entries, not both or neither"
        )
    if "arm_length_m" in g:
        return _number(g, "arm_length_m", where, positive=True), 0.0
    rotors = g["rotor"]
    if not isinstance(rotors, list) or len(rotors) != 4:
        raise AirframeError(
            f"{where}.rotor: expected 4 rotors (quad X), got "
            f"{len(rotors) if isinstance(rotors, list) else rotors!r}"
        )
    xs, ys = [], []
    for i, (r, (sx, sy, spin)) in enumerate(zip(rotors, PX4_QUAD_X)):
        w = f"{where}.rotor[{i}] ({PX4_ROTOR_NAMES[i]})"
        if not isinstance(r, dict):
            raise AirframeError(f"{w}: expected a table")
        _unknown(r, {"position_frd_m", "spin"}, w)
        x, y = _numbers(r, "position_frd_m", w, 2, 2)
        if x * sx <= 0.0 or y * sy <= 0.0:
            raise AirframeError(
                f"{w}: position {[x, y]} is not {PX4_ROTOR_NAMES[i]} in body FRD (x forward, "
                "y right); rotors must be listed in PX4 quad-X order: front-right, rear-left, "
                "front-left, rear-right"
            )
        if r.get("spin") != spin:
            raise AirframeError(f"{w}: spin must be {spin!r} in PX4 quad-X order, got {r.get('spin')!r}")
        xs.append(abs(x))
        ys.append(abs(y))
    pitch_arm, roll_arm = sum(xs) / 4.0, sum(ys) / 4.0
    mean = 0.5 * (pitch_arm + roll_arm)
    return math.sqrt(2.0) * mean, abs(roll_arm - pitch_arm) / (2.0 * mean)


def _motor(m: dict[str, Any], where: str) -> tuple[MotorCurve, float, float, float]:
    curve = m.get("curve")
    common = {
        "curve",
        "time_constant_up_s",
        "time_constant_down_s",
        "rotor_inertia_kg_m2",
        "u_idle",
        "u_max",
        "moment_constant_m",
    }
    u_idle = _number(m, "u_idle", where, non_negative=True, default=0.0)
    u_max = _number(m, "u_max", where, positive=True, default=1.0)
    if not u_idle < u_max <= 1.0:
        raise AirframeError(f"{where}: need 0 <= u_idle < u_max <= 1, got u_idle={u_idle}, u_max={u_max}")
    if curve == "rotor-speed":
        _unknown(
            m, common | {"omega_per_u_rad_s", "omega_offset_rad_s", "k_thrust_n_s2", "k_drag_nm_s2"}, where
        )
        a = _number(m, "omega_per_u_rad_s", where, positive=True)
        b = _number(m, "omega_offset_rad_s", where, non_negative=True, default=0.0)
        k = _number(m, "k_thrust_n_s2", where, positive=True)
        if ("moment_constant_m" in m) == ("k_drag_nm_s2" in m):
            raise AirframeError(f"{where}: give either moment_constant_m or k_drag_nm_s2")
        mc = (
            _number(m, "moment_constant_m", where, positive=True)
            if "moment_constant_m" in m
            else _number(m, "k_drag_nm_s2", where, positive=True) / k
        )
        coeffs = (k * b * b, 2.0 * k * a * b, k * a * a)  # k (a u + b)^2
        rotor_inertia = _number(m, "rotor_inertia_kg_m2", where, non_negative=True, default=0.0)
    elif curve == "thrust":
        _unknown(m, common | {"thrust_n", "torque_nm", "k_thrust_n_s2"}, where)
        c = _numbers(m, "thrust_n", where, 2, 3)
        coeffs = (c[0], c[1], c[2] if len(c) == 3 else 0.0)
        if "torque_nm" in m:
            if "moment_constant_m" in m:
                raise AirframeError(f"{where}: give either torque_nm or moment_constant_m")
            d = _numbers(m, "torque_nm", where, 2, 3)
            d3 = (d[0], d[1], d[2] if len(d) == 3 else 0.0)
            # the X-frame mixer needs k_D / k_T constant: torque proportional to thrust
            ratio = d3[1] / coeffs[1] if coeffs[1] else (d3[2] / coeffs[2] if coeffs[2] else 0.0)
            if not ratio > 0.0 or any(
                abs(di - ratio * ci) > 1e-9 * max(1.0, abs(di)) for di, ci in zip(d3, coeffs)
            ):
                raise AirframeError(
                    f"{where}.torque_nm: must be a positive multiple of thrust_n "
                    "(the X-frame mixer takes yaw torque = k * thrust)"
                )
            mc = ratio
        else:
            mc = _number(m, "moment_constant_m", where, positive=True)
        t_max = coeffs[0] + u_max * (coeffs[1] + u_max * coeffs[2])
        k = _number(
            m,
            "k_thrust_n_s2",
            where,
            positive=True,
            default=t_max / _VIRTUAL_OMEGA_MAX_RAD_S**2 if t_max > 0 else 1.0,
        )
        rotor_inertia = _number(m, "rotor_inertia_kg_m2", where, non_negative=True, default=0.0)
    else:
        raise AirframeError(f"{where}.curve: expected 'rotor-speed' or 'thrust', got {curve!r}")
    c0, c1, c2 = coeffs
    if c0 < 0.0:
        raise AirframeError(f"{where}: thrust at u=0 is {c0} N < 0")
    for u in (u_idle, u_max):  # the derivative is linear in u: positive at both ends suffices
        if not c1 + 2.0 * c2 * u > 0.0:
            raise AirframeError(
                f"{where}: the thrust curve must increase with u on "
                f"[u_idle, u_max]; its slope at u={u} is {c1 + 2.0 * c2 * u}"
            )
    tau_up = _number(m, "time_constant_up_s", where, positive=True)
    tau_down = _number(m, "time_constant_down_s", where, positive=True, default=tau_up)
    return MotorCurve(coeffs, k, mc, u_idle, u_max), tau_up, tau_down, rotor_inertia


def airframe_from_mapping(data: dict[str, Any], label: str = "airframe") -> Airframe:
    """Validate a parsed airframe file (module docstring) into an `Airframe`."""
    _unknown(data, {"name", "description", "source", "body", "geometry", "motor"}, label)
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise AirframeError(f"{label}: missing name (a non-empty string)")
    body = _table(data, "body", label)
    _unknown(body, {"mass_kg", "inertia_kg_m2", "gravity_m_s2", "linear_drag_n_s_m"}, f"{label} [body]")
    mass = _number(body, "mass_kg", f"{label} [body]", positive=True)
    inertia = _numbers(body, "inertia_kg_m2", f"{label} [body]", 3, 3)
    if min(inertia) <= 0.0:
        raise AirframeError(f"{label} [body].inertia_kg_m2: all must be > 0, got {list(inertia)}")
    g = _number(body, "gravity_m_s2", f"{label} [body]", positive=True, default=9.81)
    drag = _number(body, "linear_drag_n_s_m", f"{label} [body]", non_negative=True, default=0.0)
    arm, asym = _geometry(_table(data, "geometry", label), f"{label} [geometry]")
    motor, tau_up, tau_down, j_rotor = _motor(_table(data, "motor", label), f"{label} [motor]")
    af = Airframe(
        name.strip(),
        mass,
        (inertia[0], inertia[1], inertia[2]),
        g,
        arm,
        asym,
        motor,
        tau_up,
        tau_down,
        j_rotor,
        drag,
        str(data.get("description", "")),
        str(data.get("source", "")),
    )
    max_thrust = 4.0 * motor.thrust_n(motor.u_max)
    if max_thrust <= mass * g:
        raise AirframeError(
            f"{label}: four rotors at u_max make {max_thrust:.3f} N, not enough "
            f"to hover {mass} kg ({mass * g:.3f} N)"
        )
    try:
        af.vehicle_params()
    except ParameterError as exc:
        raise AirframeError(f"{label}: {exc}") from None
    return af


def load_airframe(path_or_name: str | Path) -> Airframe:
    """An airframe from a TOML file, or a shipped one by name (`BUILTIN_AIRFRAMES`)."""
    if str(path_or_name) in BUILTIN_AIRFRAMES:
        ref = resources.files("flightcore.airframes") / f"{path_or_name}.toml"
        with resources.as_file(ref) as p:
            return airframe_from_mapping(
                read_toml(p, AirframeError, "airframe file", label=str(path_or_name)), str(path_or_name)
            )
    data = read_toml(path_or_name, AirframeError, "airframe file")
    return airframe_from_mapping(data, str(path_or_name))
