"""The flight stack's own rules: motor policy (stopped / idle / flying, one reset per flight), the
landed verdict the controller gets, the held reference's extrapolation, the guidance and estimate
schedules on the caller's clock, the estimators behind the port, and the HIL sample mapping."""

from __future__ import annotations

import math

import pytest

from flightcore.commander.geo import LocalFrame
from flightcore.commander.landing import LANDED_IN_AIR, LANDED_ON_GROUND, LANDED_TAKEOFF
from flightcore.control.base import ControlOutput
from flightcore.estimation.samples import (
    HIL_BARO,
    HIL_RESET,
    EscSample,
    ImuSample,
    SensorFrame,
    from_hil_sensor,
    gps_from_hil,
)
from flightcore.params import VehicleParams
from flightcore.types import Reference, VehicleState
from flightcore.vehicle import (
    GROUND_CONTACT_HEIGHT_M,
    EkfEstimator,
    Estimator,
    FlightStack,
    MotorState,
    TrajectoryGuidance,
    TruthEstimator,
    extrapolate,
    make_estimator,
)

P = VehicleParams()
FLY = (500.0, 501.0, 502.0, 503.0)


class FakeController:
    name = "fake"
    gain_names = ()
    outer_rate_hz = inner_rate_hz = 1000.0

    def __init__(self) -> None:
        self.params = P
        self.resets: list[float] = []
        self.landed_calls: list[bool] = []
        self.refs: list[Reference] = []

    def reset(self, state=None) -> None:
        self.resets.append(state.t_s)

    def set_rates(self, outer_rate_hz=None, inner_rate_hz=None) -> None:
        pass

    def set_landed(self, landed: bool) -> None:
        self.landed_calls.append(landed)

    def update(self, ref, state, t_s):
        self.refs.append(ref)
        fault = "held" if math.isnan(ref.position_m[0]) else None
        return ControlOutput(t_s, (0.0,) * 4, FLY, (0.0,) * 3, (0.0,) * 3, (), (0.0,) * 6, fault)


class FakeGuidance:
    """Scripted: armed / landed state / reference set by the test; records its calls."""

    def __init__(self) -> None:
        self.armed = False
        self.landed_state = LANDED_ON_GROUND
        self.ref: Reference | None = None
        self.calls: list[tuple] = []

    def update(self, t_s, estimate, rotor_speed_rad_s=None, *, gps=None, estimator_healthy=True):
        self.calls.append((t_s, estimate, rotor_speed_rad_s, gps, estimator_healthy))
        return self.ref


def state(t: float, z: float = 0.0) -> VehicleState:
    return VehicleState(
        t, (0.0, 0.0, z), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (1.0, 2.0, 3.0, 4.0)
    )


def test_motor_policy_stopped_idle_flying_with_one_reset_per_flight():
    c, g = FakeController(), FakeGuidance()
    s = FlightStack(c, TruthEstimator(), g)
    assert s.step(0.0, truth=state(0.0)) == (0.0,) * 4 and s.motor_state is MotorState.STOPPED
    g.armed = True
    assert s.step(0.001, truth=state(0.001)) == (P.omega_min_rad_s,) * 4
    assert s.motor_state is MotorState.IDLE and s.output is None
    g.ref, g.landed_state = Reference((0.0, 0.0, 2.0)), LANDED_TAKEOFF
    for k in range(2, 5):
        assert s.step(k * 1e-3, truth=state(k * 1e-3)) == FLY
    assert s.motor_state is MotorState.FLYING and c.resets == [0.002]  # once, at lift-off
    g.ref = None
    s.step(0.005, truth=state(0.005))
    g.ref = Reference((0.0, 0.0, 2.0))
    s.step(0.006, truth=state(0.006))
    assert c.resets == [0.002, 0.006]  # a new flight: fresh integrators again
    g.armed, g.ref = False, None
    assert s.step(0.007, truth=state(0.007)) == (0.0,) * 4 and s.motor_state is MotorState.STOPPED


def test_controller_is_told_landed_on_the_ground_and_near_it_while_taking_off():
    c, g = FakeController(), FakeGuidance()
    s = FlightStack(c, TruthEstimator(), g)
    g.armed, g.ref, g.landed_state = True, Reference((0.0, 0.0, 5.0)), LANDED_TAKEOFF
    s.step(0.0, truth=state(0.0, z=0.2))
    s.step(0.001, truth=state(0.001, z=GROUND_CONTACT_HEIGHT_M + 0.1))
    g.landed_state = LANDED_IN_AIR
    s.step(0.002, truth=state(0.002, z=0.5))  # in the air: low, but the detector says flying
    assert c.landed_calls == [True, False]  # told on change only
    assert s.landed is False


def test_guidance_and_estimate_run_at_their_rates_and_the_reference_is_extrapolated_between():
    c, g = FakeController(), FakeGuidance()
    s = FlightStack(c, TruthEstimator(), g, guidance_rate_hz=50.0, estimate_rate_hz=500.0)
    g.armed, g.landed_state = True, LANDED_IN_AIR
    g.ref = Reference((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 2.0, 0.0), yaw_rad=0.1, yaw_rate_rad_s=1.0)
    for k in range(45):
        s.step(k * 1e-3, truth=state(k * 1e-3))
    assert [round(x[0], 6) for x in g.calls] == [0.0, 0.02, 0.04]
    ref = c.refs[25]  # 5 ms after the 20 ms guidance tick
    assert ref.position_m == pytest.approx((0.005, 0.5 * 2.0 * 0.005**2, 1.0))
    assert ref.velocity_m_s == pytest.approx((1.0, 0.01, 0.0)) and ref.yaw_rad == pytest.approx(0.105)
    assert extrapolate(g.ref, 0.0) == g.ref
    # estimate refreshed every 2 ms: the guidance at 20 ms saw the truth of 20 ms
    assert g.calls[1][1].t_s == pytest.approx(0.02)


def test_schedule_follows_a_jittery_clock_without_drift():
    c, g = FakeController(), FakeGuidance()
    s = FlightStack(c, TruthEstimator(), g, guidance_rate_hz=50.0)
    ts = [0.0, 0.013, 0.0199999999995, 0.021, 0.034, 0.061, 0.0605, 0.08]
    for t in ts:
        s.step(t, truth=state(t))
    assert [x[0] for x in g.calls] == [0.0, 0.0199999999995, 0.061, 0.08]


def test_rotor_speeds_come_from_esc_then_truth_then_the_last_command():
    c, g = FakeController(), FakeGuidance()
    g.armed = True
    s = FlightStack(c, TruthEstimator(), g)
    s.step(0.0, SensorFrame(esc=EscSample(0.0, (9.0, 9.0, 9.0, 9.0))), truth=state(0.0))
    assert g.calls[-1][2] == (9.0,) * 4
    s.step(0.001, truth=state(0.001))
    assert g.calls[-1][2] == (1.0, 2.0, 3.0, 4.0)
    s.step(0.002)  # nothing reported: taken to turn as commanded (idle)
    assert g.calls[-1][2] == (P.omega_min_rad_s,) * 4


def test_truth_estimator_needs_the_truth_and_the_ekf_is_an_estimator():
    s = FlightStack(FakeController(), TruthEstimator(), FakeGuidance())
    with pytest.raises(ValueError, match="truth="):
        s.step(0.0)
    frame = LocalFrame(10.4232523, 37.8881862, 2450.0)
    ekf = make_estimator("ekf", frame)
    assert isinstance(ekf, EkfEstimator) and isinstance(ekf, Estimator)
    assert isinstance(make_estimator("truth", frame), TruthEstimator)
    with pytest.raises(ValueError, match="unknown estimator"):
        make_estimator("kalman", frame)


def test_ekf_fuses_its_on_ground_constraint_only_with_imu_samples_while_on_ground():
    frame = LocalFrame(10.4232523, 37.8881862, 2450.0)
    est = EkfEstimator(frame)
    est.ekf.aligned = True  # skip alignment: only the on-ground bookkeeping is under test
    imu = ImuSample(0.1, 0.004, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0))
    est.observe(0.1, SensorFrame(), None, True)
    est.observe(0.1, SensorFrame(imu=(imu,)), None, False)
    assert est.ekf.fused["ground"] == 0
    est.observe(0.1, SensorFrame(imu=(imu,)), None, True)
    assert est.ekf.fused["ground"] == 1


def test_trajectory_guidance_is_armed_in_the_air_and_samples_the_trajectory():
    class Line:
        duration_s = 1.0

        def sample(self, t_s):
            return Reference((t_s, 0.0, 1.0))

    g = TrajectoryGuidance(Line())
    assert g.armed and g.landed_state == LANDED_IN_AIR
    assert g.update(0.5, state(0.5)).position_m == (0.5, 0.0, 1.0)


def test_fault_ticks_and_first_fault_are_counted():
    c, g = FakeController(), FakeGuidance()
    g.armed, g.landed_state, g.ref = True, LANDED_IN_AIR, Reference((math.nan, 0.0, 1.0))
    s = FlightStack(c, TruthEstimator(), g)
    for k in range(3):
        s.step(k * 0.5, truth=state(k * 0.5))
    assert s.fault_ticks == 3 and s.first_fault == "t=0.000 s: held"


def test_hil_sensor_maps_frd_hpa_and_field_groups():
    full = 0x1BFF
    f = from_hil_sensor(
        1.0, 0.004, full, (0.1, 0.2, -9.81), (0.01, 0.02, 0.03), (0.2, 0.01, 0.43), 955.99, 0.0, 20.0
    )
    assert f.imu[0].accel_flu_m_s2 == (0.1, -0.2, 9.81) and f.imu[0].gyro_flu_rad_s == (0.01, -0.02, -0.03)
    assert f.mag[0].field_flu_gauss == (0.2, -0.01, -0.43)
    # altitude from the pressure by the ISA, as PX4 (jMAVSim measured 955.99 hPa at 488 m AMSL,
    # docs/references.md H1.6), not from the message's pressure_alt (sent here as 0)
    assert f.baro[0].pressure_pa == pytest.approx(95599.0)
    assert f.baro[0].altitude_amsl_m == pytest.approx(488.0, abs=1.0)
    imu_only = from_hil_sensor(1.0, 0.004, 0b111111, (0.0, 0.0, -9.81), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
    assert imu_only.imu and not imu_only.mag and not imu_only.baro
    partial_baro = from_hil_sensor(
        1.0, 0.004, HIL_BARO & ~(1 << 12), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 1000.0, 100.0, 15.0
    )
    assert partial_baro == SensorFrame()  # a group counts only when every bit of it is set
    assert (
        from_hil_sensor(1.0, 0.004, HIL_RESET | full, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0, 0, 0)
        == SensorFrame()
    )
    g = gps_from_hil(2.0, 473977420, 85455940, 488000, 90, 178, 100, -50, 20, 3, 10)
    assert (g.lat_deg, g.lon_deg, g.alt_amsl_m) == pytest.approx((47.397742, 8.545594, 488.0))
    assert g.velocity_ned_m_s == pytest.approx((1.0, -0.5, 0.2)) and (g.eph_m, g.epv_m) == pytest.approx(
        (0.9, 1.78)
    )
    assert math.isinf(gps_from_hil(2.0, 0, 0, 0, 65535, 65535, 0, 0, 0, 0, 0).eph_m)
