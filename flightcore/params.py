"""Vehicle (airframe) parameters: Table 3.1 of the thesis plus the limits a real vehicle has.

World frame: x East, y North, z Up (ENU); body frame: x forward, y left, z up (FLU). Rotor
numbering and spin follow eqs 3.27-3.29 (X frame): rotors 1 and 3 give -k_tau*omega^2 yaw torque,
rotors 2 and 4 give +k_tau*omega^2 (eq. 3.29).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from flightcore.tomlfile import read_toml

GRAVITY_M_S2 = 9.81  # the thesis's g: m*g = 0.650*9.81 = 6.3765 N (Section 3.2)


class ParameterError(ValueError):
    """A vehicle parameter is missing, of the wrong type or out of its physical range."""


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Physical parameters of the quadcopter (SI units, names carry the unit)."""

    mass_kg: float = 0.650  # Table 3.1
    ixx_kg_m2: float = 7.5e-3  # Table 3.1
    iyy_kg_m2: float = 7.5e-3  # Table 3.1
    izz_kg_m2: float = 1.3e-2  # Table 3.1
    k_thrust_n_s2: float = 3.13e-5  # k_T, Table 3.1
    k_drag_nm_s2: float = 7.5e-7  # k_D (the thesis's k_tau), Table 3.1
    rotor_inertia_kg_m2: float = 6e-5  # J_r, Table 3.1
    arm_length_m: float = 0.23  # l, Table 3.1
    gravity_m_s2: float = GRAVITY_M_S2
    # Not in the thesis (docs/thesis.md slip 8: the motor table mixes units). Documented defaults:
    # omega_max gives T/W = 4*k_T*w^2/(m g) ~ 2.9 (a typical survey quad); omega_min keeps
    # the ESCs spinning (PX4's idle) and is well below hover (225.7 rad/s).
    omega_min_rad_s: float = 50.0
    omega_max_rad_s: float = 385.0
    motor_time_constant_s: float = 0.02  # first-order lag of rotor speed (full plant only)
    # Linear aerodynamic drag (full plant only), force = -c * v_air in the world frame.
    linear_drag_n_s_m: float = 0.0
    rotational_drag_nm_s_rad: float = 0.0

    def __post_init__(self) -> None:
        positive = (
            "mass_kg",
            "ixx_kg_m2",
            "iyy_kg_m2",
            "izz_kg_m2",
            "k_thrust_n_s2",
            "k_drag_nm_s2",
            "arm_length_m",
            "gravity_m_s2",
            "omega_max_rad_s",
            "motor_time_constant_s",
        )
        non_negative = (
            "rotor_inertia_kg_m2",
            "omega_min_rad_s",
            "linear_drag_n_s_m",
            "rotational_drag_nm_s_rad",
        )
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{f.name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{f.name}: must be finite, got {value!r}")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in non_negative:
            if getattr(self, name) < 0.0:
                raise ParameterError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.omega_min_rad_s >= self.omega_max_rad_s:
            raise ParameterError(
                f"omega_min_rad_s: must be < omega_max_rad_s ({self.omega_min_rad_s!r} >= "
                f"{self.omega_max_rad_s!r})"
            )
        max_thrust = 4.0 * self.k_thrust_n_s2 * self.omega_max_rad_s**2
        if max_thrust <= self.mass_kg * self.gravity_m_s2:
            raise ParameterError(
                f"omega_max_rad_s: {self.omega_max_rad_s!r} rad/s gives {max_thrust:.3f} N, "
                f"not enough to hover {self.mass_kg!r} kg"
            )

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

    @property
    def hover_omega_rad_s(self) -> float:
        """Rotor speed at hover: 4 k_T w^2 = m g (Section 3.2: 225.7 rad/s)."""
        return math.sqrt(self.weight_n / (4.0 * self.k_thrust_n_s2))

    def with_mass(self, mass_kg: float) -> VehicleParams:
        return replace(self, mass_kg=mass_kg)

    @classmethod
    def from_mapping(cls, data: dict[str, Any]) -> VehicleParams:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(f"unknown vehicle parameter(s): {', '.join(unknown)}")
        return cls(**data)

    @classmethod
    def from_toml(cls, path: str | Path) -> VehicleParams:
        """Load from a TOML file; keys are the field names, a `[vehicle]` table is optional."""
        data = read_toml(path, ParameterError, "vehicle parameter file")
        data = data.get("vehicle", data)
        return cls.from_mapping(data)
