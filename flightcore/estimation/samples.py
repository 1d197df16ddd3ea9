"""Sensor samples as the estimator receives them (produced by `sitl.sensors`, a HIL simulator's
HIL_SENSOR / HIL_GPS messages (`from_hil_sensor`, `gps_from_hil`), or real drivers).

Frames: IMU in body FLU (x forward, y left, z up): the accelerometer measures specific force
f = R^T (a - g) with g = (0, 0, -9.81) in ENU, so a vehicle at rest reads f = (0, 0, +9.81);
the gyro measures body rates (p, q, r) about FLU axes. The magnetometer reads the Earth field in
body FLU (gauss). GPS reports WGS-84 latitude/longitude/altitude and velocity in NED m/s, as
receivers and MAVLink do, stamped with the time it was RECEIVED (`t_s`); the measurement is
valid `delay` earlier, which the estimator accounts for (EKF2_GPS_DELAY). ESC telemetry reports
the rotors' speeds in rad/s, in the mixer's rotor order (flightcore.mixer).

HIL (PX4 simulator API, docs/references.md H1.3) reports the body in FRD
and the barometer in hPa; `from_hil_sensor` converts (FRD -> FLU: y and z change sign, the baro
altitude from the pressure by the ISA) and keeps
only the field groups `fields_updated` marks complete, as PX4's SimulatorMavlink does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightcore.estimation.atmosphere import altitude_at_pressure
from flightcore.types import Vec3, Vec4


@dataclass(frozen=True, slots=True)
class ImuSample:
    t_s: float
    dt_s: float  # integration interval this sample covers
    accel_flu_m_s2: Vec3  # specific force, mean over dt_s
    gyro_flu_rad_s: Vec3  # body rate, mean over dt_s


@dataclass(frozen=True, slots=True)
class GpsSample:
    t_s: float  # time received
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    velocity_ned_m_s: Vec3
    fix_type: int = 3  # GPS_FIX_TYPE_3D_FIX
    satellites: int = 10
    eph_m: float = 0.9
    epv_m: float = 1.78
    speed_accuracy_m_s: float = 0.5


@dataclass(frozen=True, slots=True)
class BaroSample:
    t_s: float
    pressure_pa: float
    altitude_amsl_m: float  # from the pressure by the standard atmosphere
    temperature_c: float = 15.0


@dataclass(frozen=True, slots=True)
class MagSample:
    t_s: float
    field_flu_gauss: Vec3


@dataclass(frozen=True, slots=True)
class EscSample:
    """ESC telemetry (DShot / UAVCAN ESCs, PX4 SITL's simulated ESCs): the rotors' actual speeds."""

    t_s: float
    rotor_speed_rad_s: Vec4  # rotor order of flightcore.mixer, rad/s (rpm * 2 pi / 60)


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """Everything that became available since the previous step (any part may be empty): the
    sensor sample a `flightcore.vehicle.FlightStack` step takes. Each sample has its own `t_s`."""

    imu: tuple[ImuSample, ...] = ()
    gps: tuple[GpsSample, ...] = ()
    baro: tuple[BaroSample, ...] = ()
    mag: tuple[MagSample, ...] = ()
    esc: EscSample | None = None


# HIL_SENSOR fields_updated groups (MAVLink HIL_SENSOR_UPDATED_FLAGS; PX4 uses a group only when
# every bit of it is set, SimulatorMavlink.hpp SensorSource).
HIL_ACCEL = 0b111
HIL_GYRO = 0b111000
HIL_MAG = 0b111000000
HIL_BARO = (1 << 9) | (1 << 11) | (1 << 12)  # abs_pressure, pressure_alt, temperature
HIL_RESET = 1 << 31


def frd_to_flu(v: Vec3) -> Vec3:
    """Body FRD (PX4, MAVLink) -> body FLU (ours): x stays, y and z change sign."""
    return (v[0], -v[1], -v[2])


def from_hil_sensor(
    t_s: float,
    dt_s: float,
    fields_updated: int,
    accel_frd_m_s2: Vec3,
    gyro_frd_rad_s: Vec3,
    mag_frd_gauss: Vec3,
    abs_pressure_hpa: float,
    pressure_alt_m: float,
    temperature_c: float,
) -> SensorFrame:
    """One HIL_SENSOR message as a SensorFrame: t_s = time_usec * 1e-6, dt_s = time since the
    previous one. IMU only when both the ACCEL and GYRO groups are complete (the filter predicts
    from both), mag and baro when their groups are; a RESET-flagged message carries nothing.
    The baro altitude is the ISA altitude of abs_pressure, as PX4 computes it: pressure_alt_m
    (the message's field, taken so callers pass the message as it is) is not used, so a
    simulator's own pressure_alt convention cannot shift the height."""
    if fields_updated & HIL_RESET:
        return SensorFrame()
    imu: tuple[ImuSample, ...] = ()
    if fields_updated & HIL_ACCEL == HIL_ACCEL and fields_updated & HIL_GYRO == HIL_GYRO:
        imu = (ImuSample(t_s, dt_s, frd_to_flu(accel_frd_m_s2), frd_to_flu(gyro_frd_rad_s)),)
    mag = (MagSample(t_s, frd_to_flu(mag_frd_gauss)),) if fields_updated & HIL_MAG == HIL_MAG else ()
    baro: tuple[BaroSample, ...] = ()
    if fields_updated & HIL_BARO == HIL_BARO:
        p_pa = abs_pressure_hpa * 100.0
        baro = (BaroSample(t_s, p_pa, altitude_at_pressure(p_pa), temperature_c),)
    return SensorFrame(imu=imu, baro=baro, mag=mag)


def gps_from_hil(
    t_s: float,
    lat_e7: float,
    lon_e7: float,
    alt_mm: float,
    eph_cm: float,
    epv_cm: float,
    vn_cm_s: float,
    ve_cm_s: float,
    vd_cm_s: float,
    fix_type: int,
    satellites_visible: int,
) -> GpsSample:
    """One HIL_GPS message (degE7, mm, cm, cm/s NED; eph/epv in cm as PX4 reads them) as a
    GpsSample received at t_s. eph/epv 65535 (unknown) become inf, which the EKF rejects."""

    def cm(v: float) -> float:
        return math.inf if v == 65535 else v * 1e-2

    return GpsSample(
        t_s,
        lat_e7 * 1e-7,
        lon_e7 * 1e-7,
        alt_mm * 1e-3,
        (vn_cm_s * 1e-2, ve_cm_s * 1e-2, vd_cm_s * 1e-2),
        int(fix_type),
        int(satellites_visible),
        cm(eph_cm),
        cm(epv_cm),
    )
