"""What `sitl run` is asked to simulate: one frozen, validated configuration.

The CLI (sitl.cli) parses arguments into an `AppConfig`; tests build one directly. Nothing here opens
a socket or a file: `sitl.app.VehicleApp` does that from the config.

Port layout (PX4 SITL, `ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink`; docs/references.md P0), for
instance N:
  GCS link   binds 18570 + N and sends to 127.0.0.1:14550 (the GCS port, not offset: QGC listens
             on 14550 and tells vehicles apart by system id)
  API link   binds 14580 + N and sends to 127.0.0.1:14540 + N (MAVSDK / offboard, onboard rates)
  system id  1 + N (PX4 sets MAV_SYS_ID = instance + 1), component 1 (autopilot)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from flightcore.control.registry import DEFAULT_CONTROLLER as REGISTRY_DEFAULT_CONTROLLER

# The thesis field near Yebokla, Ethiopia (Section 1, Figure 1.1): 10°25'23.7084" N,
# 37°53'17.4702" E. The thesis gives no elevation. 2450 m AMSL is an assumption: the highland
# plateau around Debre Markos, about 20 km south-west of the field, lies at about 2400-2500 m.
# The flight is relative to home, so the value only shows up in AMSL telemetry; override it
# with --home.
THESIS_FIELD_LAT_DEG = 10.0 + 25.0 / 60.0 + 23.7084 / 3600.0
THESIS_FIELD_LON_DEG = 37.0 + 53.0 / 60.0 + 17.4702 / 3600.0
THESIS_FIELD_ALT_AMSL_M = 2450.0

PX4_GCS_REMOTE_PORT = 14550
PX4_GCS_LOCAL_PORT = 18570
PX4_API_REMOTE_PORT = 14540
PX4_API_LOCAL_PORT = 14580

CONTROLLERS = ("fuzzy-stsmc", "stsmc", "smc", "pid")
DEFAULT_CONTROLLER = REGISTRY_DEFAULT_CONTROLLER  # fuzzy-stsmc (issue 13)
PLANTS = ("full", "thesis")
SENSOR_NOISE = ("none", "px4-sitl")
ESTIMATORS = ("ekf", "truth")
UNSIGNED_POLICIES = ("none", "api", "gcs", "all")


class ConfigError(ValueError):
    """A `sitl run` option is invalid (the message names the option and the value)."""


@dataclass(frozen=True, slots=True)
class Home:
    """Home / EKF origin: WGS-84 degrees and metres above mean sea level."""

    lat_deg: float = THESIS_FIELD_LAT_DEG
    lon_deg: float = THESIS_FIELD_LON_DEG
    alt_amsl_m: float = THESIS_FIELD_ALT_AMSL_M

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_amsl_m"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"home {name}: must be a finite number, got {v!r}")
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ConfigError(f"home latitude must be in [-90, 90] degrees, got {self.lat_deg!r}")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ConfigError(f"home longitude must be in [-180, 180] degrees, got {self.lon_deg!r}")
        if not -500.0 <= self.alt_amsl_m <= 9000.0:
            raise ConfigError(f"home altitude must be in [-500, 9000] m AMSL, got {self.alt_amsl_m!r}")

    @classmethod
    def parse(cls, text: str) -> Home:
        """'LAT,LON,ALT' in degrees, degrees, metres AMSL."""
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 3:
            raise ConfigError(f"--home expects LAT,LON,ALT (three numbers), got {text!r}")
        try:
            lat, lon, alt = (float(p) for p in parts)
        except ValueError:
            raise ConfigError(f"--home expects LAT,LON,ALT as numbers, got {text!r}") from None
        return cls(lat, lon, alt)


@dataclass(frozen=True, slots=True)
class WindConfig:
    """Mean wind (m/s, blowing *from* `from_deg`, meteorological convention) plus gusts (m/s rms)."""

    speed_m_s: float = 0.0
    from_deg: float = 0.0
    gust_m_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "from_deg", "gust_m_s"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"wind {name}: must be a finite number, got {v!r}")
        if not 0.0 <= self.speed_m_s <= 30.0:
            raise ConfigError(f"wind speed must be in [0, 30] m/s, got {self.speed_m_s!r}")
        if not 0.0 <= self.gust_m_s <= 15.0:
            raise ConfigError(f"wind gust must be in [0, 15] m/s, got {self.gust_m_s!r}")

    @property
    def calm(self) -> bool:
        return self.speed_m_s == 0.0 and self.gust_m_s == 0.0

    @classmethod
    def parse(cls, text: str) -> WindConfig:
        """'SPEED[,FROM_DEG[,GUST]]', e.g. '3,270,1' = 3 m/s from the west with 1 m/s gusts."""
        parts = [p.strip() for p in text.split(",")]
        if not 1 <= len(parts) <= 3:
            raise ConfigError(f"--wind expects SPEED[,FROM_DEG[,GUST]], got {text!r}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(f"--wind expects numbers SPEED[,FROM_DEG[,GUST]], got {text!r}") from None
        return cls(*values)


@dataclass(frozen=True, slots=True)
class AppConfig:
    """Everything `sitl run` needs; validated on construction."""

    instance: int = 0
    gcs_port: int | None = None  # remote GCS port; None = PX4 default 14550
    api_port: int | None = None  # remote API port; None = 14540 + instance
    gcs_bind_port: int | None = None  # local; None = 18570 + instance, 0 = any free port
    api_bind_port: int | None = None  # local; None = 14580 + instance, 0 = any free port
    bind_address: str = "127.0.0.1"
    remote_address: str = "127.0.0.1"
    home: Home = field(default_factory=Home)
    speed: float = 1.0  # simulated seconds per wall second; 0 = as fast as possible
    plant: str = "full"
    # stsmc until fuzzy-stsmc flies on the EKF estimate: on it (not on the true state) its roll
    # oscillates (docs/sitl.md). Its touchdown no longer takes off again: the land detector lands
    # it and the commander cuts the thrust to idle (tests/sitl/test_landing_and_params.py).
    controller: str = DEFAULT_CONTROLLER
    wind: WindConfig = field(default_factory=WindConfig)
    sensor_noise: str = "px4-sitl"
    estimator: str = "ekf"
    tlog_path: str | None = None
    log_path: str | None = None  # flight-core high-rate log (.npz or .csv)
    log_rate_hz: float = 100.0
    signing_key: bytes | None = None
    allow_unsigned: str = "api"  # which links accept unsigned frames when a key is set
    params_path: str | None = None
    seed: int = 0
    duration_s: float = math.inf  # simulated seconds; inf = until SIGINT/SIGTERM
    status_interval_s: float = 1.0  # wall seconds between console status lines; 0 = none
    network: bool = True  # False: no sockets (in-process studies of the flight stack)
    camera: str = "hero9"  # the built-in MAVLink camera (component 100); "none" when a companion is one

    def __post_init__(self) -> None:
        if not isinstance(self.instance, int) or not 0 <= self.instance <= 255:
            raise ConfigError(f"--instance must be an integer in [0, 255], got {self.instance!r}")
        for name in ("gcs_port", "api_port"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or not 1 <= v <= 65535):
                raise ConfigError(f"--{name.replace('_', '-')} must be a UDP port in [1, 65535], got {v!r}")
        for name in ("gcs_bind_port", "api_bind_port"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or not 0 <= v <= 65535):
                raise ConfigError(f"--{name.replace('_', '-')} must be a UDP port in [0, 65535], got {v!r}")
        if not (isinstance(self.speed, (int, float)) and math.isfinite(self.speed) and self.speed >= 0.0):
            raise ConfigError(f"--speed must be a number >= 0 (0 = as fast as possible), got {self.speed!r}")
        if self.plant not in PLANTS:
            raise ConfigError(f"--plant must be one of {', '.join(PLANTS)}, got {self.plant!r}")
        if self.controller not in CONTROLLERS:
            raise ConfigError(
                f"--controller must be one of {', '.join(CONTROLLERS)}, got {self.controller!r}"
            )
        if self.sensor_noise not in SENSOR_NOISE:
            raise ConfigError(
                f"--sensor-noise must be one of {', '.join(SENSOR_NOISE)}, got {self.sensor_noise!r}"
            )
        if self.estimator not in ESTIMATORS:
            raise ConfigError(f"--estimator must be one of {', '.join(ESTIMATORS)}, got {self.estimator!r}")
        if self.allow_unsigned not in UNSIGNED_POLICIES:
            raise ConfigError(
                f"--allow-unsigned must be one of {', '.join(UNSIGNED_POLICIES)}, got {self.allow_unsigned!r}"
            )
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ConfigError(
                f"--signing-key must be 32 bytes (64 hex digits), got {len(self.signing_key)} bytes"
            )
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"--seed must be a non-negative integer, got {self.seed!r}")
        if not (
            isinstance(self.duration_s, (int, float))
            and self.duration_s > 0.0
            and not math.isnan(self.duration_s)
        ):
            raise ConfigError(f"--duration must be > 0 seconds, got {self.duration_s!r}")
        if not (
            isinstance(self.log_rate_hz, (int, float))
            and 0.0 < self.log_rate_hz <= 1000.0
            and 1000.0 / self.log_rate_hz == round(1000.0 / self.log_rate_hz)
        ):
            raise ConfigError(
                f"--log-rate must divide 1000 Hz (e.g. 1000, 250, 100, 50), got {self.log_rate_hz!r}"
            )
        if self.log_path is not None and not self.log_path.endswith((".npz", ".csv")):
            raise ConfigError(f"--log must end in .npz or .csv, got {self.log_path!r}")
        if self.status_interval_s < 0.0:
            raise ConfigError(f"status interval must be >= 0, got {self.status_interval_s!r}")

    # -- PX4 port layout ----------------------------------------------------------------------
    @property
    def system_id(self) -> int:
        return 1 + self.instance

    @property
    def gcs_remote_port(self) -> int:
        return self.gcs_port if self.gcs_port is not None else PX4_GCS_REMOTE_PORT

    @property
    def api_remote_port(self) -> int:
        return self.api_port if self.api_port is not None else PX4_API_REMOTE_PORT + self.instance

    @property
    def gcs_local_port(self) -> int:
        return self.gcs_bind_port if self.gcs_bind_port is not None else PX4_GCS_LOCAL_PORT + self.instance

    @property
    def api_local_port(self) -> int:
        return self.api_bind_port if self.api_bind_port is not None else PX4_API_LOCAL_PORT + self.instance
