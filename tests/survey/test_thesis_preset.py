"""`survey plan --field 1ha --preset thesis` reproduces Section 5.2 and Table 6.1 / Appendix E."""

from __future__ import annotations

import pytest

from flightcore.trajectory import square_survey
from survey.plan import SUMMARY_KEYS, thesis_comparison

# Table 6.1, typed from the thesis: time (s), X, Y, Z (m)
TABLE_6_1 = [
    (0, 0, 0, 0),
    (2.5, 0, 0, 5),
    (11.5, 0, 18, 5),
    (61.5, 100, 18, 5),
    (79.5, 100, 54, 5),
    (129.5, 0, 54, 5),
    (147.5, 0, 90, 5),
    (197.5, 100, 90, 5),
    (200, 100, 90, 0),
]

# Appendix E.1's printed coefficients (a0, a1, a2, a3) of the moving axis of each segment, and the
# number of decimals the thesis printed (the tolerance is half a unit in the last printed place).
APPENDIX_E = [
    (0.0, 2.5, "z", (0.0, 0.0, 2.4, -0.64), 12),
    (
        2.5,
        11.5,
        "y",
        (4.9382716049382717, -4.2592592592592596, 1.03703703703703712, -0.0493827160493827116),
        12,
    ),
    (11.5, 61.5, "x", (18.3034, -3.3948, 0.1752, -0.0016), 4),
    (
        61.5,
        79.5,
        "y",
        (4150.458333333333, -181.08333333333348, 2.6111111111111132, -0.0123456790123456788),
        9,
    ),
    (79.5, 129.5, "x", (-1462.3658, 49.4172, -0.5016, 0.0016), 4),
    (
        129.5,
        147.5,
        "y",
        (32455.7793209876544, -707.453703703703664, 5.12962962962962968, -0.0123456790123456788),
        9,
    ),
    (147.5, 197.5, "x", (7745.225, -139.83, 0.828, -0.0016), 3),
    (197.5, 200.0, "z", (-5024000.0, 75840.0, -381.6, 0.64), 1),
]


def test_trajectory_table_equals_table_6_1(thesis_plan):
    rows = [(w.t_s, w.x_m, w.y_m, w.z_m) for w in thesis_plan.trajectory.waypoints]
    assert len(rows) == len(TABLE_6_1)
    for got, want in zip(rows, TABLE_6_1):
        assert got == pytest.approx(want, abs=1e-9)
    assert all(w.yaw_rad == 0.0 for w in thesis_plan.trajectory.waypoints)  # psi_d = 0
    # the flight core's own Table 6.1 preset is the same trajectory
    ref = square_survey()
    for a, b in zip(thesis_plan.trajectory.waypoints, ref.waypoints):
        assert (a.t_s, a.x_m, a.y_m, a.z_m) == pytest.approx((b.t_s, b.x_m, b.y_m, b.z_m), abs=1e-9)


def test_segments_match_appendix_e(thesis_plan):
    segs = thesis_plan.trajectory.segments
    assert len(segs) == len(APPENDIX_E)
    for seg, (t0, tf, axis, coeffs, decimals) in zip(segs, APPENDIX_E):
        assert (seg.t0_s, seg.tf_s) == pytest.approx((t0, tf))
        got = getattr(seg, axis)
        tol = 0.5 * 10.0**-decimals
        for g, w in zip(got, coeffs):
            assert g == pytest.approx(w, abs=max(tol, 1e-9 * abs(w))), (t0, axis, got, coeffs)
        for other in {"x", "y", "z"} - {axis}:  # the other axes hold still
            o = getattr(seg, other)
            assert o[1:] == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_section_5_2_numbers(thesis_plan):
    s = thesis_plan.summary()
    assert set(s) == set(SUMMARY_KEYS)
    assert s["lanes"] == 3 and s["captures"] == 9  # the geometry's 9, not the text's 10
    assert [lane.start_xy[1] for lane in thesis_plan.pattern.lanes] == pytest.approx([18, 54, 90], abs=1e-6)
    assert s["altitude_m"] == 5.0 and s["trigger_distance_m"] == 36.0
    assert s["trigger_interval_s"] == pytest.approx(18.0)  # at Table 6.1's 2 m/s (72 s at 0.5 m/s)
    assert s["path_length_m"] == pytest.approx(400.0, abs=1e-6)
    assert s["flight_time_s"] == pytest.approx(200.0)
    assert s["footprint_m"]["width"] == pytest.approx(36.09, abs=0.005)
    assert s["overlap_m"]["cross_track"] == pytest.approx(0.0857, abs=1e-3)  # not the text's 0.04 m
    assert 1.6 <= s["gsd_mm_px"] <= 1.75
    assert any("Global Wheat Head Dataset" in w for w in s["warnings"])


def test_discrepancies_are_reported(thesis_plan):
    rows = {r["quantity"]: r for r in thesis_comparison(thesis_plan)}
    assert rows["photos per hectare"]["thesis"] == "10" and rows["photos per hectare"]["geometry"].startswith(
        "9 "
    )
    assert "0.04" in rows["overlap of neighbouring photos"]["thesis"]
    assert "0.09 m" in rows["overlap of neighbouring photos"]["geometry"]
    assert "2 m/s" in rows["speed"]["geometry"] and "0.5" in rows["speed"]["thesis"]
    assert "72 s at the text's 0.5 m/s" in rows["photo interval"]["geometry"]
    assert "10.6 % with the HERO9 Wide lens" in rows["share of the field imaged"]["geometry"]
    joined = " ".join(thesis_plan.summary()["warnings"])
    assert "thesis vs geometry, photos per hectare" in joined


def test_energy_from_hover_power(thesis_plan):
    from flightcore.params import VehicleParams

    v = VehicleParams()
    omega = (v.mass_kg * v.gravity_m_s2 / (4 * v.k_thrust_n_s2)) ** 0.5
    assert omega == pytest.approx(225.7, abs=0.05)  # Section 3.2
    p_elec = 4 * v.k_drag_nm_s2 * omega**3 / 0.7
    assert thesis_plan.hover_power_w() == pytest.approx(p_elec)
    assert thesis_plan.summary()["energy_wh"] == pytest.approx(p_elec * 200.0 / 3600.0)
