"""verify-model (Section 3.2) on both plants, through the entry points."""

import json

import pytest

from flightcore.model_check import CASE_NAMES, render_table, verify_model
from flightcore.params import VehicleParams


@pytest.fixture(scope="module", params=["thesis", "full"])
def results(request):
    return verify_model(request.param)


def test_keys_and_json(results):
    assert tuple(results) == CASE_NAMES
    json.dumps(results)
    for r in results.values():
        assert len(r["rotor_speeds_rad_s"]) == 4 and len(r["u"]) == 4
        assert len(r["delta_position_m"]) == 3 and len(r["delta_euler_rad"]) == 3


def test_section_3_2_rotor_speeds(results):
    for case, w in (("hover", 225.7), ("rise", 252.8), ("descend", 199.8)):
        assert results[case]["rotor_speeds_rad_s"] == pytest.approx([w] * 4, abs=0.1)


def test_directions_follow_the_equations(results):
    assert {k: v["moves"] for k, v in results.items()} == {
        "hover": dict(x="0", y="0", z="0", phi="0", theta="0", psi="0"),
        "rise": dict(x="0", y="0", z="+", phi="0", theta="0", psi="0"),
        "descend": dict(x="0", y="0", z="-", phi="0", theta="0", psi="0"),
        "roll": dict(x="0", y="-", z="-", phi="+", theta="0", psi="0"),
        "pitch": dict(x="+", y="0", z="-", phi="0", theta="+", psi="0"),
        "yaw": dict(x="0", y="0", z="0", phi="0", theta="0", psi="+"),
    }
    assert all(r["as_expected"] for r in results.values())
    w = results["yaw"]["rotor_speeds_rad_s"]  # docs/thesis.md slip 2: w2, w4 rise for U4 > 0
    assert w[1] == w[3] > w[0] == w[2]


def test_rise_and_descend_amounts(results):
    g, m = 9.81, 0.65
    assert results["rise"]["delta_position_m"][2] == pytest.approx(0.5 * (8 / m - g), rel=1e-6)
    assert results["descend"]["delta_position_m"][2] == pytest.approx(0.5 * (5 / m - g), rel=1e-6)
    # roll: phi = U2/(2 Ixx) t^2
    assert results["roll"]["delta_euler_rad"][0] == pytest.approx(1e-4 / 7.5e-3 / 2, rel=1e-3)


def test_table_renders(results):
    text = render_table(results)
    for name in CASE_NAMES:
        assert name in text
    assert "NO" not in text.split()


def test_plant_class_and_params_accepted():
    from sitl.plant.thesis import ThesisPlant

    r = verify_model(ThesisPlant, VehicleParams(mass_kg=1.0), duration_s=0.1)
    assert r["hover"]["rotor_speeds_rad_s"][0] == pytest.approx((9.81 / (4 * 3.13e-5)) ** 0.5)


def test_pitch_speeds_match_section_3_2_text(results):
    w = results["pitch"]["rotor_speeds_rad_s"]  # text: W1 = W4 = 225.69, W2 = W3 = 225.665
    assert w[0] == w[3] == pytest.approx(225.69, abs=0.005)
    assert w[1] == w[2] == pytest.approx(225.665, abs=0.005)
