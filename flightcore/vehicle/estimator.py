"""The estimator port of the flight stack, and its two implementations.

An `Estimator` turns what the vehicle senses into the `VehicleState` the commander and the
controller fly on. `FlightStack.step` hands it, every step, the sensor sample that arrived (any
part may be missing), the true state if the caller has one (SITL's plant, a HIL simulator's
HIL_STATE_QUATERNION), and whether the land detector says the vehicle stands on the ground with
the motors idle or stopped; when the estimate is due it asks for the state at that time.

* `EkfEstimator`: flightcore's navigation EKF (flightcore.estimation.ekf) on whatever sensors feed
  the samples: sitl.sensors in `sitl run`, HIL_SENSOR / HIL_GPS in HIL, drivers on a vehicle.
* `TruthEstimator`: flies on the true state (`--estimator truth` studies; the lockstep runs).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

from flightcore.estimation.samples import SensorFrame
from flightcore.types import Vec4, VehicleState

if TYPE_CHECKING:  # the EKF (filterpy, numpy) loads only when one is built
    from flightcore.commander.geo import LocalFrame
    from flightcore.estimation.ekf import EkfConfig

ESTIMATORS = ("ekf", "truth")


@runtime_checkable
class Estimator(Protocol):
    """What the flight stack needs from a state estimator."""

    name: str

    def observe(
        self, t_s: float, sensors: SensorFrame | None, truth: VehicleState | None, on_ground: bool
    ) -> None:
        """Take what arrived at t_s: sensor samples (None: nothing new), the true state (None:
        unknown), and the land detector's on-ground verdict (landed, motors idle or stopped)."""
        ...

    def state(self, t_s: float, rotor_speed_rad_s: Vec4) -> VehicleState:
        """The estimate at t_s, with the rotors' speeds the stack knows (ESC telemetry, else the
        true state's, else the last command)."""
        ...

    def healthy(self, t_s: float) -> bool:
        """Good enough to fly on (arming check, failsafes)."""
        ...


class TruthEstimator:
    """Flies on the true state the caller passes each step (studies only: no real vehicle has it)."""

    name = "truth"

    def __init__(self) -> None:
        self._truth: VehicleState | None = None

    def observe(
        self, t_s: float, sensors: SensorFrame | None, truth: VehicleState | None, on_ground: bool
    ) -> None:
        if truth is not None:
            self._truth = truth

    def state(self, t_s: float, rotor_speed_rad_s: Vec4) -> VehicleState:
        if self._truth is None:
            raise ValueError("the truth estimator needs the true state: pass truth= to FlightStack.step")
        return self._truth

    def healthy(self, t_s: float) -> bool:
        return self._truth is not None


class EkfEstimator:
    """flightcore's navigation EKF behind the `Estimator` port.

    Samples are fused in time order as they arrive (`NavigationEkf.process`). While the land
    detector says the vehicle stands on the ground with the motors idle or stopped, the EKF also
    fuses its on-ground constraint (zero velocity, the home ground's height), once per IMU sample
    (PX4's EKF2 fuses zero velocity / on-ground height while landed). The estimate carries the
    rotor speeds the stack passes: ESC telemetry where the vehicle has it (PX4 SITL's simulated
    ESCs publish it, DShot and UAVCAN ESCs do on real vehicles). Commanded speeds would do for the
    gyroscopic term, not for the mass estimate: the lagged rotors make less thrust than noisy
    commands' squares say, and learnt from commands the estimate ran 6-10 % heavy and tipped
    fuzzy-stsmc into oscillation in 3 of 6 seeds (tests/fuzzy/test_fuzzy_ekf.py)."""

    name = "ekf"

    def __init__(self, frame: LocalFrame, config: EkfConfig | None = None) -> None:
        from flightcore.estimation.ekf import EkfConfig, NavigationEkf

        self.ekf = NavigationEkf(frame, EkfConfig() if config is None else config)

    def observe(
        self, t_s: float, sensors: SensorFrame | None, truth: VehicleState | None, on_ground: bool
    ) -> None:
        if sensors is None:
            return
        self.ekf.process(sensors)
        if on_ground and sensors.imu:
            self.ekf.fuse_on_ground(t_s)

    def state(self, t_s: float, rotor_speed_rad_s: Vec4) -> VehicleState:
        return self.ekf.state(t_s, rotor_speed_rad_s)

    def healthy(self, t_s: float) -> bool:
        return self.ekf.healthy(t_s)


def make_estimator(name: str, frame: LocalFrame, config: EkfConfig | None = None) -> Estimator:
    """`--estimator NAME`: "ekf" (on the local frame's home) or "truth"."""
    if name == "truth":
        return TruthEstimator()
    if name == "ekf":
        return EkfEstimator(frame, config)
    raise ValueError(f"unknown estimator {name!r}; estimators: {', '.join(ESTIMATORS)}")
