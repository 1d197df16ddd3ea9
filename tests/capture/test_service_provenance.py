"""The capture service keeps what `survey capture` knows about each photo (camera, file, trigger,
geotag source and accuracy, attitude), validates it, and an older database gains the column."""

from __future__ import annotations

import io
import json
import sqlite3

import httpx
from PIL import Image

from .capture_helpers import capture_service


def _jpeg(seed: int) -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", (64, 48), (seed, 90, 40)).save(buf, "JPEG")
    return buf.getvalue()


META = {
    "mission_id": "prov",
    "lat": 10.42,
    "lon": 37.88,
    "altitude_m": 5.0,
    "gsd_mm_px": 1.73,
    "camera_model": "HERO9 Black",
    "camera_serial": "C3441324500000",
    "lens": "Wide",
    "file_name": "100GOPRO/GOPR0042.JPG",
    "trigger_seq": 41,
    "geotag_source": "GLOBAL_POSITION_INT+ATTITUDE interpolated at CAMERA_TRIGGER time",
    "geotag_accuracy_h_m": 0.5,
    "geotag_accuracy_v_m": 1.0,
    "roll_deg": 1.5,
    "pitch_deg": -2.0,
}


def test_provenance_is_stored_and_returned(tmp_path):
    with capture_service(tmp_path / "s.sqlite") as url:
        r = httpx.post(
            url + "/captures",
            files={"image": ("a.jpg", _jpeg(1), "image/jpeg")},
            data={"metadata": json.dumps(META)},
        )
        assert r.status_code == 201, r.text
        rec = httpx.get(f"{url}/captures/{r.json()['id']}").json()
        assert rec["provenance"] == {k: v for k, v in META.items() if k in rec["provenance"]}
        assert rec["provenance"]["trigger_seq"] == 41 and rec["provenance"]["lens"] == "Wide"
        bad = {**META, "roll_deg": 400.0}
        r = httpx.post(
            url + "/captures",
            files={"image": ("b.jpg", _jpeg(2), "image/jpeg")},
            data={"metadata": json.dumps(bad)},
        )
        assert r.status_code == 422 and "roll_deg" in r.text
        plain = {k: META[k] for k in ("mission_id", "lat", "lon", "gsd_mm_px")}
        r = httpx.post(
            url + "/captures",
            files={"image": ("c.jpg", _jpeg(3), "image/jpeg")},
            data={"metadata": json.dumps(plain)},
        )
        assert (
            r.status_code == 201
            and httpx.get(f"{url}/captures/{r.json()['id']}").json()["provenance"] is None
        )


def test_an_older_database_gains_the_provenance_column(tmp_path):
    from survey.service.store import CaptureStore

    db = tmp_path / "old.sqlite"
    CaptureStore(db).close()
    con = sqlite3.connect(db)
    con.execute("ALTER TABLE captures DROP COLUMN provenance")
    con.commit()
    con.close()
    store = CaptureStore(db)
    assert "provenance" in {r[1] for r in store._db.execute("PRAGMA table_info(captures)")}
    store.close()
