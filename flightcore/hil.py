"""The flight core as the autopilot of an external simulator (PX4's simulator API, client side).

Types first (what crosses the simulator port, in flightcore's terms; `mavlink_bridge.simulator_api`
maps them to MAVLink), then `HilAutopilot`, the per-message logic that drives one
`flightcore.vehicle.FlightStack`, and `run_hil`, the loop over a `SimulatorPort`.

No MAVLink here: the port is a protocol, implemented by `mavlink_bridge.simulator_api.SimulatorClient`
and found by `flightcore hil` through the entry-point group `wheatcopter.mavlink`, as plants are
found (flightcore never imports mavlink_bridge, which imports flightcore).
"""
from __future__ import annotations

from dataclasses import dataclass

from flightcore.types import Vec3, Vec4


@dataclass(frozen=True, slots=True)
class SimulatorSensors:
    """One HIL_SENSOR as it came: body FRD, hPa (converted by `from_hil_sensor`)."""

    time_us: int
    fields_updated: int
    accel_frd_m_s2: Vec3
    gyro_frd_rad_s: Vec3
    mag_frd_gauss: Vec3
    abs_pressure_hpa: float
    pressure_alt_m: float
    temperature_c: float
    sensor_id: int = 0


@dataclass(frozen=True, slots=True)
class SimulatorGps:
    """One HIL_GPS as it came: degE7, mm, cm (eph/epv), cm/s NED."""

    time_us: int
    lat_e7: int
    lon_e7: int
    alt_mm: int
    eph_cm: int
    epv_cm: int
    vn_cm_s: int
    ve_cm_s: int
    vd_cm_s: int
    fix_type: int
    satellites_visible: int


@dataclass(frozen=True, slots=True)
class SimulatorTruth:
    """HIL_STATE_QUATERNION in our frames (world ENU from home, body FLU, ZYX Euler)."""

    time_us: int
    position_m: Vec3
    velocity_m_s: Vec3
    euler_rad: Vec3
    body_rate_rad_s: Vec3


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """One HIL_ACTUATOR_CONTROLS: motor commands in [0, 1] in PX4 quad-X order
    (flightcore.airframe), the armed flag and the lockstep flag."""

    time_us: int
    controls: Vec4
    armed: bool
    lockstep: bool = True
