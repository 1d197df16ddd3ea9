"""`survey plan` / `survey show` end to end (in process), and bad fields' exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from survey.cli import main
from survey.plan import SUMMARY_KEYS


def test_plan_json_has_exactly_the_issue_keys(capsys):
    assert main(["plan", "--field", "1ha", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert list(s) == list(SUMMARY_KEYS)
    assert set(s) == {
        "area_m2",
        "lanes",
        "captures",
        "path_length_m",
        "flight_time_s",
        "trigger_interval_s",
        "trigger_distance_m",
        "altitude_m",
        "footprint_m",
        "gsd_mm_px",
        "head_width_px",
        "imaged_fraction",
        "overlap_m",
        "energy_wh",
        "warnings",
    }
    assert s["trigger_interval_s"] == pytest.approx(72.0)  # 36 m at the default 0.5 m/s (Section 5.2)
    assert s["imaged_fraction"] == pytest.approx(9 * 14.03 * 8.40 / 1e4, abs=0.002)  # Wide lens: ~10 %


def test_thesis_preset_table(capsys):
    assert main(["plan", "--field", "1ha", "--preset", "thesis"]) == 0
    out = capsys.readouterr().out
    assert "thesis vs geometry" in out and "photos per hectare" in out
    assert "1.727 mm/px" in out and "Global Wheat Head Dataset" in out
    assert main(["plan", "--preset", "thesis", "--speed", "0.5", "--json"]) == 0  # flags override the preset
    s = json.loads(capsys.readouterr().out)
    assert s["trigger_interval_s"] == pytest.approx(72.0) and s["flight_time_s"] == pytest.approx(800.0)


def test_plan_then_show(tmp_path, capsys):
    assert (
        main(["plan", "--preset", "thesis", "--out", str(tmp_path / "o"), "-o", str(tmp_path / "x.plan")])
        == 0
    )
    capsys.readouterr()
    for name in ("o/mission.plan", "o/mission.waypoints", "x.plan"):
        assert main(["show", str(tmp_path / name)]) == 0
        out = capsys.readouterr().out
        assert "valid" in out and "expected photos" in out
    assert main(["show", str(tmp_path / "x.plan"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["valid"] and d["summary"]["expected_photos"] == 9 and d["summary"]["ends_with"] == "land"


def test_show_invalid_and_unreadable(tmp_path, capsys):
    (tmp_path / "bad.plan").write_text(
        json.dumps(
            {
                "fileType": "Plan",
                "version": 1,
                "mission": {
                    "version": 2,
                    "firmwareType": 12,
                    "vehicleType": 2,
                    "plannedHomePosition": [10.4, 37.9, 0],
                    "items": [
                        {
                            "type": "SimpleItem",
                            "command": 16,
                            "frame": 3,
                            "autoContinue": True,
                            "doJumpId": 1,
                            "params": [0, 0, 0, None, 37.9, 10.4],
                        }
                    ],
                },
            }
        )
    )
    assert main(["show", str(tmp_path / "bad.plan")]) == 1
    assert "exactly 7 params" in capsys.readouterr().out
    (tmp_path / "junk.plan").write_text("not json")
    assert main(["show", str(tmp_path / "junk.plan")]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["show", str(tmp_path / "missing.plan")]) == 2
    assert "cannot read" in capsys.readouterr().err


BAD_FIELDS = {
    "open ring": ([[[37.888, 10.423], [37.889, 10.423], [37.889, 10.424], [37.888, 10.424]]], "not closed"),
    "self-intersection": (
        [[[37.888, 10.423], [37.889, 10.424], [37.889, 10.423], [37.888, 10.424], [37.888, 10.423]]],
        "intersects itself",
    ),
    "1 m2": (
        [
            [
                [37.888, 10.423],
                [37.888009, 10.423],
                [37.888009, 10.423009],
                [37.888, 10.423009],
                [37.888, 10.423],
            ]
        ],
        "too small",
    ),
    "10000 ha": ([[[37.0, 10.0], [37.9, 10.0], [37.9, 10.9], [37.0, 10.9], [37.0, 10.0]]], "too large"),
    "lat > 90": ([[[37.888, 95.0], [37.889, 95.0], [37.889, 95.001], [37.888, 95.0]]], "out of range"),
}


@pytest.mark.parametrize("case", list(BAD_FIELDS))
def test_bad_fields_exit_2_with_the_problem(tmp_path, capsys, case):
    coords, expected = BAD_FIELDS[case]
    path = tmp_path / "field.geojson"
    path.write_text(
        json.dumps(
            {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": coords}}
        )
    )
    assert main(["plan", "--field", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("survey plan: error: ") and expected in err and str(path) in err


@pytest.mark.parametrize(
    "argv,expected",
    [
        (["--field", "10000ha"], "too large"),
        (["--field", "1ha", "--origin", "95,37"], "latitude 95.0"),
        (["--camera", "custom"], "needs the sensor width"),
        (["--mode", "cover", "--spacing", "40"], "exceeds"),
        (["-o", "x.kmz"], "unknown output type"),
        (["--speed", "-1"], "speed"),
    ],
)
def test_bad_options_exit_2(capsys, argv, expected):
    assert main(["plan", *argv]) == 2
    assert expected in capsys.readouterr().err


def test_custom_camera_and_overlaps(capsys):
    assert (
        main(
            [
                "plan",
                "--camera",
                "custom",
                "--sensor-width-mm",
                "6.17",
                "--sensor-height-mm",
                "4.55",
                "--focal-length-mm",
                "3.0",
                "--image-width-px",
                "5184",
                "--image-height-px",
                "3888",
                "--side-overlap",
                "30",
                "--front-overlap",
                "30",
                "--json",
            ]
        )
        == 0
    )
    s = json.loads(capsys.readouterr().out)
    assert s["gsd_mm_px"] == pytest.approx(1.587, abs=1e-3)
    assert s["overlap_m"]["cross_track"] == pytest.approx(0.3 * 4 * 6.17 / 3.0)


def test_planner_never_imports_torch():
    code = (
        "import sys, survey.cli; survey.cli.main(['plan', '--json']); "
        "bad = [m for m in ('torch', 'ultralytics', 'cv2') if m in sys.modules]; print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_docs_are_generated_from_the_code():
    from tools.docs.survey_doc import DOC, render

    assert DOC.read_text() == render(), "docs/survey.md is stale: run python -m tools.docs.survey_doc"


def test_vehicle_file_scales_hover_energy(tmp_path, capsys):
    # P = 4 k_D w_h^3 with w_h = sqrt(m g / 4 k_T): energy grows as m^1.5 for the same flight
    (tmp_path / "heavy.toml").write_text("[vehicle]\nmass_kg = 1.0\n")
    assert main(["plan", "--preset", "thesis", "--json"]) == 0
    light = json.loads(capsys.readouterr().out)["energy_wh"]
    assert main(["plan", "--preset", "thesis", "--vehicle", str(tmp_path / "heavy.toml"), "--json"]) == 0
    heavy = json.loads(capsys.readouterr().out)["energy_wh"]
    assert heavy / light == pytest.approx((1.0 / 0.65) ** 1.5)
    (tmp_path / "bad.toml").write_text("[vehicle]\nmass_kg = -1\n")
    assert main(["plan", "--vehicle", str(tmp_path / "bad.toml")]) == 2
    assert "mass_kg" in capsys.readouterr().err
