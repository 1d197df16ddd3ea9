"""The vehicle: one `FlightStack` (estimator, guidance, controller, motor policy) that every loop
drives, its `Estimator` port (EKF, truth) and its `Guidance` port (commander, trajectory)."""

from flightcore.vehicle.estimator import ESTIMATORS, EkfEstimator, Estimator, TruthEstimator, make_estimator
from flightcore.vehicle.guidance import Guidance, NoGuidance, TrajectoryGuidance
from flightcore.vehicle.stack import GROUND_CONTACT_HEIGHT_M, FlightStack, MotorState, extrapolate

__all__ = [
    "ESTIMATORS",
    "GROUND_CONTACT_HEIGHT_M",
    "EkfEstimator",
    "Estimator",
    "FlightStack",
    "Guidance",
    "MotorState",
    "NoGuidance",
    "TrajectoryGuidance",
    "TruthEstimator",
    "extrapolate",
    "make_estimator",
]
