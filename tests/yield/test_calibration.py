"""Hand-count calibration: the ratio estimator by hand, the CSV's bad inputs, storage with the
mission (SQLite store, `survey calibrate --db`, the service's PUT/yield), and model-card checks."""

from __future__ import annotations

import json
import math

import pytest

from survey.calibration import (
    CalibrationError,
    calibrate_against,
    capture_aliases,
    fit_ratio,
    main,
    read_hand_counts,
)
from survey.service.store import CaptureStore, NewCapture


def test_ratio_estimator_against_hand_computation():
    # h = (110, 95, 130), c = (100, 90, 120): R = 335/310; residuals h - R c; Cochran eq. 6.9
    cal = fit_ratio([110, 95, 130], [100, 90, 120], ["1", "4", "8"])
    r = 335 / 310
    e = [110 - r * 100, 95 - r * 90, 130 - r * 120]
    se = math.sqrt(sum(x * x for x in e) / 2 / 3) / (310 / 3)
    assert cal.ratio == pytest.approx(r) and cal.ratio_se == pytest.approx(se) and cal.dof == 2
    assert cal.captures == ("1", "4", "8")
    assert type(cal).from_dict(json.loads(json.dumps(cal.to_dict()))) == cal


def _csv(tmp_path, text):
    p = tmp_path / "quadrats.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "body,message",
    [
        ("capture,hand_heads\n1,-3\n2,40\n", "negative"),
        ("capture,hand_heads\n1,12.5\n2,40\n", "not a whole number"),
        ("capture,hand_heads\n1,many\n2,40\n", "not a number"),
        ("capture,hand_heads\n1,10\n1,40\n", "listed twice"),
        ("photo,count\n1,10\n", "need a header"),
        ("capture,hand_heads\n", "no hand counts"),
    ],
)
def test_bad_hand_count_files_are_clear_errors(tmp_path, body, message):
    with pytest.raises(CalibrationError, match=message):
        read_hand_counts(_csv(tmp_path, body))


def test_single_quadrat_unknown_capture_and_zero_detections_are_refused():
    detected = {"0": 100, "1": 90, "2": 0}
    with pytest.raises(CalibrationError, match="at least 2 photos"):
        calibrate_against({"0": 104}, detected)
    with pytest.raises(CalibrationError, match=r"unknown capture\(s\) '7'"):
        calibrate_against({"0": 104, "7": 50}, detected)
    with pytest.raises(CalibrationError, match="found no heads"):
        calibrate_against({"0": 104, "2": 50}, detected)


def _mission_db(tmp_path, counts=(100, 90, 120, 80)):
    store = CaptureStore(tmp_path / "captures.sqlite")
    ids = []
    for i, heads in enumerate(counts):
        rec, _ = store.add(
            f"image {i}".encode(), NewCapture("m1", 800, 600, ".png", capture_index=i, gsd_mm_px=1.7)
        )
        store.claim_next()
        store.finish(rec["id"], heads)
        ids.append(rec["id"])
    return store, ids


def test_calibrate_cli_stores_the_ratio_with_the_mission(tmp_path, capsys):
    store, ids = _mission_db(tmp_path)
    csv = _csv(tmp_path, f"capture,hand_heads\n0,110\n{ids[2][:12]},130\n")
    assert (
        main(["--counts", str(csv), "--db", str(tmp_path / "captures.sqlite"), "--mission", "m1", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["ratio"] == pytest.approx(240 / 220) and out["n_quadrats"] == 2
    assert store.calibration("m1")["ratio"] == pytest.approx(240 / 220)
    # a capture the mission does not have: exit 2, the reason, nothing stored over the old one
    bad = _csv(tmp_path, "capture,hand_heads\n0,110\n99,130\n")
    assert main(["--counts", str(bad), "--db", str(tmp_path / "captures.sqlite"), "--mission", "m1"]) == 2
    assert "unknown capture(s) '99'" in capsys.readouterr().err
    assert store.calibration("m1")["ratio"] == pytest.approx(240 / 220)
    assert capture_aliases(store.mission("m1"))["3"] == 80


def test_service_uses_the_stored_calibration_for_every_later_yield(tmp_path):
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient

    from survey.counting.blob import BlobDetector
    from survey.service.app import ServiceConfig, create_app

    store, _ = _mission_db(tmp_path)
    app = create_app(
        ServiceConfig(
            tmp_path / "captures.sqlite",
            kernels_per_head=28,
            kernel_weight_g=0.034,
            kernels_per_head_sd=2.0,
            kernel_weight_g_sd=0.002,
        ),
        BlobDetector(),
        start_worker=False,
    )
    with TestClient(app) as client:
        raw = client.get("/missions/m1/yield").json()
        assert "calibrated" not in raw
        r = client.put("/missions/m1/calibration", json={"hand_counts": {"0": 110, "1": 99, "2": 2.5}})
        assert r.status_code == 422 and "whole number" in r.json()["detail"]
        r = client.put("/missions/m1/calibration", json={"hand_counts": {"0": 110}})
        assert r.status_code == 422 and "at least 2" in r.json()["detail"]
        r = client.put("/missions/m1/calibration", json={"hand_counts": {"0": 110, "1": 99, "3": 88}})
        assert r.status_code == 200
        ratio = 297 / 270
        y = client.get("/missions/m1/yield").json()
        c = y["calibrated"]
        assert c["calibration_ratio"] == pytest.approx(ratio)
        assert c["heads_per_m2"] == pytest.approx(ratio * raw["heads_per_m2"])
        assert c["raw_yield_t_ha"] == pytest.approx(raw["yield_t_ha"])
        assert c["cv_kernels_per_head"] == pytest.approx(2 / 28)
        lo, hi = c["yield_t_ha_ci95"]
        assert lo < c["yield_t_ha"] < hi


def test_model_card_sha256_mismatch_is_a_clear_error(tmp_path):
    from survey.counting.model_card import (
        InferenceSettings,
        ModelCard,
        WeightsChecksumError,
        card_path_for,
        sha256_file,
        verified_weights,
    )

    w = tmp_path / "m.pt"
    w.write_bytes(b"weights v1")
    card = ModelCard(
        "m",
        "m.pt",
        sha256_file(w),
        "YOLOv8n",
        "survey train --preset smoke",
        {},
        {},
        1,
        128,
        1.0,
        {},
        InferenceSettings(conf=0.3),
        w.stat().st_size,
    )
    card.write(card_path_for(w))
    assert verified_weights(w)[1] == card
    w.write_bytes(b"weights v2 (retrained, card not updated)")
    with pytest.raises(WeightsChecksumError, match="does not match its model card"):
        verified_weights(w)
