"""The ISA troposphere: pressure <-> altitude, as a barometer's driver converts (PX4 computes the
baro altitude from the pressure the same way; HIL_SENSOR's pressure_alt is not used).
Used by the simulated barometer (sitl.sensors) and by HIL samples (estimation.samples)."""

from __future__ import annotations

from flightcore.params import GRAVITY_M_S2

# ISA troposphere (for pressure <-> altitude)
_P0_PA, _T0_K, _L_K_M, _R_AIR, _M_AIR = 101325.0, 288.15, 0.0065, 8.31446, 0.0289644


# A barometer reports within its range, like a real MS5611 (10-1200 mbar): clamping keeps the ISA
# power law real-valued however far a diverged simulation carries the vehicle.
_BARO_MIN_PA, _BARO_MAX_PA = 1000.0, 120000.0


def pressure_at_altitude(alt_m: float) -> float:
    """Static pressure (Pa) at alt_m metres AMSL, ISA troposphere, clamped to the sensor range."""
    base = max(1.0 - _L_K_M * alt_m / _T0_K, 1e-6)
    p: float = _P0_PA * base ** (GRAVITY_M_S2 * _M_AIR / (_R_AIR * _L_K_M))
    return min(max(p, _BARO_MIN_PA), _BARO_MAX_PA)


def altitude_at_pressure(p_pa: float) -> float:
    """Pressure altitude (m AMSL) of p_pa, ISA troposphere (the inverse of pressure_at_altitude)."""
    p = min(max(p_pa, _BARO_MIN_PA), _BARO_MAX_PA)
    h_m: float = _T0_K / _L_K_M * (1.0 - (p / _P0_PA) ** (_R_AIR * _L_K_M / (GRAVITY_M_S2 * _M_AIR)))
    return h_m
