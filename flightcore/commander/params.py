"""PX4-named vehicle parameters the commander reads: names, types, PX4 defaults and ranges.

Each definition says where its default comes from. "PX4" = the PX4-Autopilot parameter metadata
(`commander_params.yaml`, `navigator/*_params.c`, `mc_pos_control_params.c`,
`battery_params_*.c`, `geofence_params.c`); "PX4 MC" = PX4's multicopter defaults
(`ROMFS/px4fmu_common/init.d/rc.mc_defaults`); "airframe" = a value chosen for the thesis's
0.65 kg survey quad (PX4 airframe files override defaults the same way), with the reason.

They are `flightcore.api.parameters.ParamDef`s, so the MAVLink parameter protocol serves them as they are
and the commander reads them back by name; the controller's gains and fuzzy ranges join the same
store through `all_definitions(extra)`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import fields, is_dataclass, replace

from flightcore.api.parameters import INT32, REAL32, ParamDef, ParamStore


def _f(
    name: str, default: float, lo: float, hi: float, desc: str, unit: str = "", source: str = "PX4"
) -> ParamDef:
    return ParamDef(name, float(default), REAL32, float(lo), float(hi), desc, unit=unit, source=source)


def _i(name: str, default: int, lo: int, hi: int, desc: str, unit: str = "", source: str = "PX4") -> ParamDef:
    return ParamDef(name, int(default), INT32, int(lo), int(hi), desc, unit=unit, source=source)


COMMANDER_PARAMS: tuple[ParamDef, ...] = (
    # --- takeoff, cruise, landing (navigator / multicopter position control) -----------------
    _f("MIS_TAKEOFF_ALT", 2.5, 0.0, 80.0, "Takeoff altitude above home", "m"),
    _f("MPC_XY_CRUISE", 5.0, 0.5, 20.0, "Default horizontal speed in auto modes", "m/s"),
    _f("MPC_XY_VEL_MAX", 12.0, 0.5, 20.0, "Maximum horizontal speed", "m/s"),
    _f("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "Maximum climb rate", "m/s"),
    _f("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "Maximum descent rate", "m/s"),
    _f("MPC_TKO_SPEED", 1.5, 1.0, 5.0, "Takeoff climb rate", "m/s"),
    _f("MPC_LAND_SPEED", 0.7, 0.6, 4.0, "Landing descent rate (below MPC_LAND_ALT2)", "m/s"),
    _f("MPC_LAND_ALT1", 10.0, 0.0, 122.0, "Height above home where landing slow-down starts", "m"),
    _f("MPC_LAND_ALT2", 5.0, 0.0, 122.0, "Height above home below which MPC_LAND_SPEED applies", "m"),
    _f("MPC_ACC_HOR", 3.0, 2.0, 15.0, "Horizontal acceleration limit for velocity setpoints", "m/s^2"),
    _f("MPC_ACC_UP_MAX", 4.0, 1.0, 15.0, "Vertical acceleration limit (up)", "m/s^2"),
    _f("MPC_YAWRAUTO_MAX", 45.0, 5.0, 360.0, "Maximum yaw rate in auto modes", "deg/s"),
    _f(
        "NAV_ACC_RAD",
        2.0,
        0.05,
        200.0,
        "Default waypoint acceptance radius",
        "m",
        "PX4 MC (rc.mc_defaults sets 2 m; the generic default is 10 m)",
    ),
    _f("NAV_MC_ALT_RAD", 0.8, 0.05, 200.0, "Altitude acceptance radius for multicopters", "m"),
    _f(
        "MIS_DIST_1WP",
        10_000.0,
        -1.0,
        50_000.0,
        "Farthest first waypoint from home; a mission beyond it "
        "is refused at upload (<= 0: only the 50 km limit)",
        "m",
        "PX4 (there a warning only)",
    ),
    _f(
        "MIS_DIST_WPS",
        10_000.0,
        -1.0,
        50_000.0,
        "Farthest distance between two subsequent waypoints; a "
        "mission beyond it is refused at upload (<= 0: off)",
        "m",
        "PX4 1.12 (900 m there; 10 km here)",
    ),
    # --- return to launch ------------------------------------------------------------------
    _f(
        "RTL_RETURN_ALT",
        15.0,
        0.0,
        150.0,
        "Return altitude above home",
        "m",
        "airframe (PX4 default 60 m; the survey flies at 5 m over open fields)",
    ),
    _f(
        "RTL_DESCEND_ALT",
        10.0,
        2.0,
        100.0,
        "Altitude above home to descend to before landing",
        "m",
        "airframe (PX4 default 30 m; scaled with RTL_RETURN_ALT)",
    ),
    _f("RTL_LAND_DELAY", 0.0, -1.0, 300.0, "Hover time at RTL_DESCEND_ALT before landing (-1 = stay)", "s"),
    # --- arming / disarming ----------------------------------------------------------------
    _f("COM_DISARM_LAND", 2.0, -1.0, 20.0, "Auto-disarm this long after landing (<= 0 disables)", "s"),
    _f(
        "COM_DISARM_PRFLT",
        10.0,
        -1.0,
        20.0,
        "Auto-disarm if no takeoff this long after arming (<= 0 disables)",
        "s",
    ),
    _i("COM_ARM_WO_GPS", 1, 0, 1, "Allow arming without a GPS fix (1 = allow, as PX4)"),
    _f(
        "COM_ARM_BAT_MIN",
        0.0,
        0.0,
        0.9,
        "Minimum battery fraction to arm (0 = BAT_LOW_THR)",
        "",
        "wheatcopter (PX4 refuses arming below the low-battery warning)",
    ),
    # --- data link, offboard --------------------------------------------------------------
    _i(
        "NAV_DLL_ACT",
        0,
        0,
        6,
        "GCS link loss action: 0 disabled, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm",
    ),
    _i("COM_DL_LOSS_T", 10, 5, 300, "GCS link loss time threshold", "s"),
    _f("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "Offboard setpoint loss time threshold", "s"),
    _i(
        "COM_OBL_RC_ACT",
        0,
        0,
        7,
        "Offboard loss action: 0 Position, 1 Altitude, 2 Manual, 3 Return, "
        "4 Land, 5 Hold, 6 Terminate, 7 Disarm (no RC here: 0-2 hold position)",
    ),
    _f(
        "COM_POS_FS_DELAY",
        1.0,
        1.0,
        100.0,
        "Delay before the position-loss failsafe (no valid estimate in the air)",
        "s",
    ),
    # --- geofence --------------------------------------------------------------------------
    _i(
        "GF_ACTION",
        2,
        0,
        5,
        "Geofence breach action: 0 None, 1 Warning, 2 Hold, 3 Return, 4 Terminate, 5 Land",
    ),
    _f("GF_MAX_HOR_DIST", 0.0, 0.0, 10000.0, "Maximum horizontal distance from home (0 = off)", "m"),
    _f("GF_MAX_VER_DIST", 0.0, 0.0, 10000.0, "Maximum height above home (0 = off)", "m"),
    # --- battery ---------------------------------------------------------------------------
    _f("BAT_LOW_THR", 0.15, 0.12, 0.5, "Low battery warning threshold (fraction remaining)"),
    _f("BAT_CRIT_THR", 0.07, 0.05, 0.5, "Critical battery threshold (fraction remaining)"),
    _f("BAT_EMERGEN_THR", 0.05, 0.03, 0.5, "Emergency battery threshold (fraction remaining)"),
    _i(
        "COM_LOW_BAT_ACT",
        0,
        0,
        3,
        "Battery failsafe: 0 Warning, 2 Land at critical, 3 Return at critical and land at emergency",
    ),
    _i("BAT1_N_CELLS", 3, 1, 16, "Number of series cells", "", "airframe (3S pack for a 0.65 kg quad)"),
    _f(
        "BAT1_CAPACITY",
        2200.0,
        1.0,
        100000.0,
        "Battery capacity",
        "mAh",
        "airframe (PX4 default -1 = unknown; a 3S 2200 mAh pack, ~30 min hover)",
    ),
    _f("BAT1_V_CHARGED", 4.05, 0.0, 5.0, "Cell voltage reported as full", "V"),
    _f("BAT1_V_EMPTY", 3.6, 0.0, 5.0, "Cell voltage reported as empty", "V"),
    _f(
        "BAT1_R_INTERNAL",
        0.005,
        0.0,
        0.2,
        "Internal resistance per cell",
        "Ohm",
        "airframe (PX4 -1 = estimate online)",
    ),
    # --- compatibility parameters clients read (contract section 2b, 6) ---------------------
    _i(
        "CAL_GYRO0_ID",
        1310988,
        0,
        2147483647,
        "Gyro calibration id (non-zero = calibrated)",
        "",
        "PX4 SITL (older MAVSDK reads it for health)",
    ),
    _i("CAL_ACC0_ID", 1310988, 0, 2147483647, "Accel calibration id (non-zero = calibrated)", "", "PX4 SITL"),
    _i("CAL_MAG0_ID", 197388, 0, 2147483647, "Mag calibration id (non-zero = calibrated)", "", "PX4 SITL"),
    _i("SYS_HITL", 0, -1, 2, "Hardware-in-the-loop mode (0 = off)"),
    _i("SYS_AUTOSTART", 10016, 0, 9999999, "Airframe id (10016 = PX4 SITL iris)", "", "PX4 SITL"),
)

COMMANDER_PARAMS_BY_NAME: Mapping[str, ParamDef] = {p.name: p for p in COMMANDER_PARAMS}


def all_definitions(extra: Iterable[ParamDef] = ()) -> tuple[ParamDef, ...]:
    """The commander's definitions followed by `extra` (controller gains, fuzzy ranges...).

    Hook for the flight core's tunables: a controller exposes its gains as ParamDefs (names such
    as `FC_STSMC_K1_Z`), the app passes them here, and the whole list goes into one store.
    Raises ValueError on a duplicate name.
    """
    out = list(COMMANDER_PARAMS)
    seen = set(COMMANDER_PARAMS_BY_NAME)
    for d in extra:
        if d.name in seen:
            raise ValueError(f"duplicate parameter name {d.name!r}")
        seen.add(d.name)
        out.append(d)
    return tuple(out)


def ensure_registered(store: ParamStore, defs: Iterable[ParamDef] = COMMANDER_PARAMS) -> ParamStore:
    """Register every definition the store does not have yet (an app may have registered some,
    e.g. with its own defaults from `--params`); returns the store."""
    store.register(*(d for d in defs if d.name not in store))
    return store


def dataclass_params(
    prefix: str,
    obj: object,
    apply: Callable[[object], None],
    ranges: Mapping[str, tuple[float, float]] | None = None,
    names: Mapping[str, str] | None = None,
) -> tuple[ParamDef, ...]:
    """Expose the numeric fields of a frozen dataclass (controller gains, fuzzy ranges) as REAL32
    parameters named `PREFIX_FIELD` (upper case, <= 16 characters; `names` maps a field to a
    shorter suffix). Setting one rebuilds the dataclass with `dataclasses.replace` and hands the
    new object to `apply`; a ValueError from the dataclass's validation refuses the value (the
    store keeps the old one and the GCS gets the refusal). `ranges` gives (min, max) per field.

    Example: `dataclass_params("FC_Z", gains.z, lambda g: controller.set_axis_gains("z", g))`.
    """
    if not is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"dataclass_params: {obj!r} is not a dataclass instance")
    holder = {"obj": obj}
    out = []
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        suffix = (names or {}).get(f.name, f.name).upper()
        name = f"{prefix}_{suffix}"
        if len(name) > 16:
            raise ValueError(
                f"parameter name {name!r} is longer than 16 characters: pass a "
                f"shorter name for field {f.name!r} in `names`"
            )
        lo, hi = (ranges or {}).get(f.name, (-1e9, 1e9))

        def on_change(_name: str, new: float, field_name: str = f.name) -> None:
            try:
                updated = replace(holder["obj"], **{field_name: new})
            except (TypeError, ValueError) as exc:
                raise ValueError(str(exc)) from None
            apply(updated)
            holder["obj"] = updated

        out.append(
            ParamDef(
                name,
                float(value),
                REAL32,
                float(lo),
                float(hi),
                f"{type(obj).__name__}.{f.name}",
                on_change=on_change,
            )
        )
    return tuple(out)
