"""The field workflow orchestrator (`survey demo --quick`): plan, sitl, fly, samples, service, yield, map."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from survey.field_demo import DensityField

REPO = Path(__file__).resolve().parents[2]


def test_density_field_varies_within_agronomic_range_and_its_mean_converges():
    d = DensityField(100.0, 100.0)
    vals = [d.at(x, y) for x in range(0, 101, 5) for y in range(0, 101, 5)]
    assert min(vals) >= 200.0 and max(vals) <= 800.0
    assert max(vals) - min(vals) > 150.0  # the map has something to show
    coarse, fine = d.field_mean(40), d.field_mean(200)
    assert coarse == pytest.approx(fine, rel=2e-3)
    assert min(vals) < fine < max(vals)


def test_speed_below_ten_is_refused():
    r = subprocess.run(
        [sys.executable, "-m", "survey.field_demo", "--speed", "4"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "--speed must be >= 10" in r.stderr


@pytest.mark.slow
def test_quick_demo_end_to_end(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run(
        [sys.executable, "-m", "survey.field_demo", "--quick", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    for step in ("[1/6] plan", "[2/6] vehicle", "[3/6] fly", "[4/6] photos", "[5/6] count"):
        assert step in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["flight"]["photos"] == s["flight"]["photos_planned"] == 4
    assert s["flight"]["max_distance_to_planned_capture_m"] < 1.5
    # the real path has one GSD, the plan's: survey capture renders every photo at it
    det = s["detector"]
    assert {k: det[k] for k in ("kind", "weights", "counted_by")} == {
        "kind": "blob",
        "weights": None,
        "counted_by": "survey serve",
    }
    assert det["gsd_mm_px"] == pytest.approx(s["plan"]["gsd_mm_px"], rel=0.01)
    est = s["estimate"]
    assert est["n_samples"] == est["n_counted"] == 4 and est["n_pending"] == 0
    lo, hi = est["yield_t_ha_ci95"]
    assert lo <= est["yield_t_ha"] <= hi
    # the estimate is what the detected counts say (Section 6.3.2: heads x 28 x 0.034 g / area)
    dens = [x["heads_detected"] / x["sample_area_m2"] for x in s["samples"]]
    assert est["heads_per_m2"] == pytest.approx(sum(dens) / 4)
    assert est["yield_t_ha"] == pytest.approx(sum(dens) / 4 * 28 * 0.034e-3 * 10)
    g = s["ground_truth"]
    assert g["field_yield_t_ha"] == pytest.approx(g["field_heads_per_m2"] * 28 * 0.034e-3 * 10)
    # each photo was rendered over the field whose density it reports, at the vehicle's true position
    d = DensityField(24.0, 24.0)
    for x in s["samples"]:
        assert x["true_heads_per_m2"] == pytest.approx(d.at(x["true_x_m"], x["true_y_m"]))
    # the real path: survey capture geotagged and posted every photo (EXIF GPS read back by Pillow)
    c = s["capture"]
    assert c["photos_posted"] == c["photos_geotagged"] == 4 and c["exif_gps_matches_geotag"]
    assert c["triggers"] == 4 and c["same_instant_triggers"] == 0  # one CAMERA_TRIGGER per capture point
    assert c["geotag_error_h_m_max"] < 0.5
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(json.loads((out / "captures.json").read_text())["captures"]) == 4
    assert "ground truth (whole field)" in r.stdout and "95 % interval" in r.stdout
    # 3 photos "hand counted" from the truth, the mission calibrated with them, raw + calibrated printed
    hand = [x for x in s["samples"] if x["index"] in s["hand_counts"]["captures"]]
    assert len(hand) == 3
    k = est["calibration"]
    assert k["hand_heads"] == [x["true_heads_in_area"] for x in hand]
    assert k["ratio"] == pytest.approx(sum(k["hand_heads"]) / sum(x["heads_detected"] for x in hand))
    c = est["calibrated"]
    assert c["yield_t_ha"] == pytest.approx(k["ratio"] * est["yield_t_ha"])
    assert s["truth_in_ci95"] == (c["yield_t_ha_ci95"][0] <= g["field_yield_t_ha"] <= c["yield_t_ha_ci95"][1])
    assert "raw (detector counts)" in r.stdout and "calibrated (x" in r.stdout
    assert math.isfinite(s["flight"]["achieved_speed"])
