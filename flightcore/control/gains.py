"""Per-axis controller gains as small frozen dataclasses, and the TOML file that holds the defaults.

Axis names are the thesis's six controlled variables: x, y, z (outer, position loop) and phi,
theta, psi (inner, attitude loop). Every law divides by Kd (eqs 4.19-4.144), so Kd > 0 is checked
here once (docs/thesis.md slip 4) instead of at every tick.

`gains.toml` beside this module holds the defaults, and, next to each set, how it was tuned.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from flightcore.tomlfile import read_toml

AXES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi")
OUTER_AXES: tuple[str, ...] = ("x", "y", "z")
INNER_AXES: tuple[str, ...] = ("phi", "theta", "psi")

GAINS_PATH = Path(__file__).with_name("gains.toml")


class GainError(ValueError):
    """A gain is missing, not a finite number, or out of its range (e.g. Kd <= 0)."""


def _check(obj: object, positive: tuple[str, ...], where: str = "", skip: tuple[str, ...] = ()) -> None:
    """Every field (but `skip`) a finite number, > 0 if named in `positive`, else >= 0."""
    label = f"{where}: " if where else ""
    for f in fields(obj):  # type: ignore[arg-type]
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise GainError(f"{label}{f.name}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise GainError(f"{label}{f.name}: must be finite, got {value!r}")
        if f.name in positive:
            if value <= 0.0:
                raise GainError(f"{label}{f.name}: must be > 0, got {value!r}")
        elif value < 0.0:
            raise GainError(f"{label}{f.name}: must be >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class StsmcAxisGains:
    """Super-twisting SMC on a PID surface, one axis (eqs 4.109-4.144).

    kp, ki, kd: surface S = kp e + ki int(e) + kd de/dt (eq. 4.11); kd > 0 (docs/thesis.md slip 4).
    k1: gain of -k1 |S|^(1/2) sign(S); k2: rate of the super-twisting integral, nu' = k2 sign(S)
    (docs/thesis.md slip 5). Units: k1 in [S]^(1/2)/s, k2 in [S]/s^2, where [S] is the unit of kd*de/dt.
    """

    kp: float
    ki: float
    kd: float
    k1: float
    k2: float

    def __post_init__(self) -> None:
        _check(self, ("kd",))


@dataclass(frozen=True, slots=True)
class SmcAxisGains:
    """Classical SMC on a PID surface, one axis (eqs 4.19, 4.36, 4.53, 4.70, 4.87, 4.104).

    k: the constant reaching rate Q of eq. 4.17 (S' = -Q sign(S)), in [S]/s.
    boundary_layer: 0 (default) keeps the thesis's discontinuous sign(S); phi > 0 replaces it by
    the saturation sat(S/phi), the usual chattering fix, which the thesis does not use.
    """

    kp: float
    ki: float
    kd: float
    k: float
    boundary_layer: float = 0.0

    def __post_init__(self) -> None:
        _check(self, ("kd",))


@dataclass(frozen=True, slots=True)
class AxisLimits:
    """Anti-windup bounds of one axis: |int(e)| <= integral_limit; STSMC: |nu| <= nu_limit."""

    integral_limit: float
    nu_limit: float

    def __post_init__(self) -> None:
        _check(self, ("integral_limit", "nu_limit"))


@dataclass(frozen=True, slots=True)
class PidGains:
    """PX4-style cascade gains (names follow PX4 parameters, docs/references.md C1.2).

    Position P (1/s) -> velocity PID (m/s^2 per m/s) -> attitude P (1/s) -> body-rate PID.
    Rate-loop gains are in PX4's normalised torque units; `CascadePid` scales them by the
    vehicle's unit torque (2 l T_max for roll/pitch, 4 (k_D/k_T) T_max for yaw).
    """

    mpc_xy_p: float = 0.95
    mpc_z_p: float = 1.0
    mpc_xy_vel_p_acc: float = 1.8
    mpc_xy_vel_i_acc: float = 0.4
    mpc_xy_vel_d_acc: float = 0.2
    mpc_z_vel_p_acc: float = 4.0
    mpc_z_vel_i_acc: float = 2.0
    mpc_z_vel_d_acc: float = 0.0
    mpc_xy_vel_max: float = 12.0
    mpc_z_vel_max_up: float = 3.0
    mpc_z_vel_max_dn: float = 1.5
    mc_roll_p: float = 6.5
    mc_pitch_p: float = 6.5
    mc_yaw_p: float = 2.8
    mc_rollrate_max_deg_s: float = 220.0
    mc_pitchrate_max_deg_s: float = 220.0
    mc_yawrate_max_deg_s: float = 200.0
    mc_rollrate_p: float = 0.15
    mc_rollrate_i: float = 0.2
    mc_rollrate_d: float = 0.003
    mc_pitchrate_p: float = 0.15
    mc_pitchrate_i: float = 0.2
    mc_pitchrate_d: float = 0.003
    mc_yawrate_p: float = 0.2
    mc_yawrate_i: float = 0.1
    mc_yawrate_d: float = 0.0
    mc_rr_int_lim: float = 0.3
    mc_yr_int_lim: float = 0.3
    mpc_tiltmax_air_deg: float = 45.0

    def __post_init__(self) -> None:
        _check(
            self,
            (
                "mpc_xy_p",
                "mpc_z_p",
                "mc_roll_p",
                "mc_pitch_p",
                "mc_yaw_p",
                "mc_rollrate_max_deg_s",
                "mc_pitchrate_max_deg_s",
                "mc_yawrate_max_deg_s",
                "mpc_tiltmax_air_deg",
            ),
            "pid",
        )


@dataclass(frozen=True, slots=True)
class CascadeLimits:
    """Limits shared by every cascade: tilt, thrust and attitude-reference shaping.

    tilt_max_deg: largest tilt the outer loop may ask for (PX4 MPC_TILTMAX_AIR = 45 deg).
    thrust_min_frac / thrust_max_frac: U1 bounds as fractions of 4 k_T w_max^2 (PX4 MPC_THR_MIN
    0.12; the max leaves headroom for torque).
    att_ref_tau_s: time constant of the filter that differentiates the desired roll and pitch
    (their first and second derivatives feed eqs 4.70/4.87); 0 means use zero derivatives.
    yaw_reserve_frac: share of the rotors' yaw range the mixer keeps for yaw when the thrust
    saturates (`flightcore.mixer.Mixer`, yaw_reserve_frac; 0 = yaw strictly last).
    """

    tilt_max_deg: float = 45.0
    thrust_min_frac: float = 0.12
    thrust_max_frac: float = 0.9
    att_ref_tau_s: float = 0.02
    att_rate_ref_max_rad_s: float = 4.0
    att_acc_ref_max_rad_s2: float = 60.0
    yaw_reserve_frac: float = 0.0

    def __post_init__(self) -> None:
        _check(
            self,
            ("tilt_max_deg", "thrust_max_frac", "att_rate_ref_max_rad_s", "att_acc_ref_max_rad_s2"),
            "limits",
        )
        if not self.yaw_reserve_frac <= 1.0:
            raise GainError(f"limits: yaw_reserve_frac must be in [0, 1], got {self.yaw_reserve_frac!r}")
        if not self.tilt_max_deg < 89.0:
            raise GainError(f"limits: tilt_max_deg must be < 89, got {self.tilt_max_deg!r}")
        if not self.thrust_min_frac < self.thrust_max_frac <= 1.0:
            raise GainError(
                "limits: need thrust_min_frac < thrust_max_frac <= 1, got "
                f"{self.thrust_min_frac!r}, {self.thrust_max_frac!r}"
            )


@dataclass(frozen=True, slots=True)
class HoverThrustConfig:
    """Settings of the mass estimator (gains.toml [hover_thrust]; units in the names).

    enabled: estimate the mass in flight (False: the laws use the nominal mass, as the thesis).
    filter_tau_s: time constant of the regressor filter F(s) (seconds).
    warmup_s: no learning for this long after leaving the ground: the filters restart there
      mid-acceleration and their start-up transient is not information.
    accel_noise_m_s2: standard deviation of the filtered vertical-acceleration measurement y.
    inv_mass_walk_per_kg_sqrt_s: random-walk rate of 1/m (1/kg per sqrt(s)): how fast a real
      mass change (a payload dropped, a 0.7 N push held for seconds) is followed.
    initial_std_frac: standard deviation of 1/m at a reset, as a fraction of the nominal 1/m.
    min_mass_frac, max_mass_frac: the estimate stays within these multiples of the nominal mass.
    min_thrust_frac: no learning while Tz < this fraction of the estimated hover thrust.
    innovation_clip_sigma: innovations are clipped to this many standard deviations.
    """

    enabled: bool = True
    filter_tau_s: float = 0.05
    warmup_s: float = 0.1
    accel_noise_m_s2: float = 0.22
    inv_mass_walk_per_kg_sqrt_s: float = 0.01
    initial_std_frac: float = 0.46
    min_mass_frac: float = 0.5
    max_mass_frac: float = 2.0
    min_thrust_frac: float = 0.3
    innovation_clip_sigma: float = 3.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise GainError(f"hover_thrust: enabled: expected true or false, got {self.enabled!r}")
        _check(
            self,
            (
                "filter_tau_s",
                "accel_noise_m_s2",
                "initial_std_frac",
                "min_mass_frac",
                "max_mass_frac",
                "innovation_clip_sigma",
            ),
            "hover_thrust",
            skip=("enabled",),
        )
        if not self.min_thrust_frac < 1.0:
            raise GainError(f"hover_thrust: min_thrust_frac: must be < 1, got {self.min_thrust_frac!r}")
        if not self.min_mass_frac <= 1.0 <= self.max_mass_frac:
            raise GainError(
                "hover_thrust: need min_mass_frac <= 1 <= max_mass_frac, got "
                f"{self.min_mass_frac!r}, {self.max_mass_frac!r}"
            )


@dataclass(frozen=True, slots=True)
class GainSet:
    """Everything a cascade needs besides the vehicle: per-axis gains, limits, loop rates."""

    stsmc: Mapping[str, StsmcAxisGains]
    smc: Mapping[str, SmcAxisGains]
    axis_limits: Mapping[str, AxisLimits]
    pid: PidGains
    limits: CascadeLimits
    outer_rate_hz: float
    inner_rate_hz: float
    hover_thrust: HoverThrustConfig = HoverThrustConfig()


def _table(data: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    value = data.get(key)
    if not isinstance(value, Mapping):
        raise GainError(f"{where}: missing table [{key}]")
    return value


def _build(cls: type, data: Mapping[str, Any], where: str) -> Any:
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise GainError(f"{where}: unknown key(s) {', '.join(unknown)}")
    try:
        return cls(**data)
    except TypeError as exc:  # a required gain missing
        raise GainError(f"{where}: {exc}") from None
    except GainError as exc:
        raise GainError(f"{where}: {exc}") from None


def gains_from_mapping(data: Mapping[str, Any], where: str = "gains") -> GainSet:
    """Validate a parsed gains file (same layout as gains.toml)."""
    per_axis: dict[str, dict[str, Any]] = {"stsmc": {}, "smc": {}, "limits": {}}
    classes = {"stsmc": StsmcAxisGains, "smc": SmcAxisGains, "limits": AxisLimits}
    for group, cls in classes.items():
        table = _table(data, group, where)
        for axis in AXES:
            per_axis[group][axis] = _build(
                cls, _table(table, axis, f"{where} [{group}]"), f"{where} [{group}.{axis}]"
            )
    rates = _table(data, "rates", where)
    outer, inner = rates.get("outer_hz"), rates.get("inner_hz")
    for name, value in (("outer_hz", outer), ("inner_hz", inner)):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not (math.isfinite(value) and value > 0)
        ):
            raise GainError(f"{where} [rates] {name}: must be a positive number, got {value!r}")
    return GainSet(
        stsmc=per_axis["stsmc"],
        smc=per_axis["smc"],
        axis_limits=per_axis["limits"],
        pid=_build(PidGains, data.get("pid", {}), f"{where} [pid]"),
        limits=_build(CascadeLimits, data.get("cascade", {}), f"{where} [cascade]"),
        outer_rate_hz=float(outer),  # type: ignore[arg-type]
        inner_rate_hz=float(inner),  # type: ignore[arg-type]
        hover_thrust=_build(HoverThrustConfig, data.get("hover_thrust", {}), f"{where} [hover_thrust]"),
    )


def load_gains(path: str | Path | None = None) -> GainSet:
    """Load and validate a gains file (default: flightcore/control/gains.toml)."""
    path = Path(path) if path is not None else GAINS_PATH
    return gains_from_mapping(read_toml(path, GainError, "gains file"), str(path))


_DEFAULT: GainSet | None = None


def default_gains() -> GainSet:
    """The gains in gains.toml, parsed once."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_gains()
    return _DEFAULT
