"""Battery drains with rotor power (P = sum k_D w^3 / eta), numbers checked by hand."""

import pytest

from flightcore.params import VehicleParams
from sitl.battery import Battery, BatteryParams, open_circuit_cell_voltage, rotor_shaft_power_w


def test_hover_shaft_power_matches_hand_computation():
    p = VehicleParams()
    w = p.hover_omega_rad_s  # 225.7 rad/s (Section 3.2)
    assert rotor_shaft_power_w((w,) * 4, p.k_drag_nm_s2) == pytest.approx(4 * 7.5e-7 * w**3)
    assert rotor_shaft_power_w((w,) * 4, p.k_drag_nm_s2) == pytest.approx(34.5, abs=0.1)


def test_drain_rate_and_current():
    p = VehicleParams()
    bp = BatteryParams(
        cells=3, capacity_mah=2200.0, r_internal_ohm_per_cell=0.0, efficiency=0.75, avionics_w=0.0
    )
    b = Battery(bp, p.k_drag_nm_s2)
    w = p.hover_omega_rad_s
    s = b.step((w,) * 4, 1.0)
    power = 4 * 7.5e-7 * w**3 / 0.75
    assert s.power_w == pytest.approx(power)
    assert s.current_a == pytest.approx(power / (3 * 4.2), rel=1e-6)  # full pack, no sag
    for _ in range(599):
        s = b.step((w,) * 4, 1.0)
    # ten minutes of hover at ~3.7 A uses about a quarter of 2200 mAh
    assert 0.2 < 1 - s.remaining < 0.35
    assert s.consumed_mah == pytest.approx((1 - s.remaining) * 2200.0)


def test_more_power_drains_faster_and_voltage_sags():
    p = VehicleParams()
    hover, fast = Battery(BatteryParams(), p.k_drag_nm_s2), Battery(BatteryParams(), p.k_drag_nm_s2)
    for _ in range(100):
        a = hover.step((225.7,) * 4, 1.0)
        b = fast.step((300.0,) * 4, 1.0)
    assert b.consumed_mah > 2.0 * a.consumed_mah  # (300/225.7)^3 = 2.35 times the shaft power
    assert b.voltage_v < a.voltage_v
    idle = Battery(BatteryParams(), p.k_drag_nm_s2)
    s = idle.step((300.0,) * 4, 1.0, armed=False)
    assert s.power_w == pytest.approx(BatteryParams().avionics_w)


def test_ocv_curve_monotonic_and_bounds():
    vs = [open_circuit_cell_voltage(i / 100) for i in range(101)]
    assert all(b >= a for a, b in zip(vs, vs[1:]))
    assert vs[0] == pytest.approx(3.3) and vs[-1] == pytest.approx(4.2)
    with pytest.raises(ValueError):
        BatteryParams(capacity_mah=0.0)


def test_simulated_battery_follows_the_bat1_parameters_and_reads_as_a_port():
    from flightcore.api.parameters import ParamStore
    from flightcore.commander.battery import BatteryReading
    from flightcore.commander.params import ensure_registered
    from sitl.battery import SimulatedBattery

    p = VehicleParams()
    store = ensure_registered(ParamStore())
    sim = SimulatedBattery(store, p.k_drag_nm_s2)
    full = sim.read(0.0)
    assert isinstance(full, BatteryReading) and full.measured and full.remaining == 1.0
    assert full.voltage_v == pytest.approx(int(store["BAT1_N_CELLS"]) * 4.2)
    w = (p.hover_omega_rad_s,) * 4
    for k in range(1, 101):  # 10 s of hover in 0.1 s steps
        sim.step(0.1 * k, w, armed=True)
    r = sim.read(10.0)
    assert r.t_s == pytest.approx(10.0) and r.current_a > 0.0
    assert r.consumed_mah == pytest.approx(r.current_a * 10.0 / 3.6, rel=0.01)  # A s -> mAh
    store.set("BAT1_CAPACITY", float(store["BAT1_CAPACITY"]) / 2)  # a GCS halves the pack
    sim.step(10.1, w, armed=True)
    assert sim.model.params.capacity_mah == pytest.approx(float(store["BAT1_CAPACITY"]))
    assert sim.read(10.1).remaining == pytest.approx(r.remaining, abs=1e-3)  # the fraction is kept
    before = sim.read(10.1).consumed_mah
    sim.step(10.1, w, armed=True)  # time did not move: nothing drains
    assert sim.read(10.1).consumed_mah == before
    with pytest.raises(ValueError, match="initial_remaining"):
        SimulatedBattery(store, p.k_drag_nm_s2, initial_remaining=1.5)
