"""The GoPro backend against the loopback fake HERO9 (Open GoPro HTTP + BLE behind the transport seam):
the documented sequence, the HERO9 rules, and each failure scenario of issue 11."""

from __future__ import annotations

import time

import httpx
import pytest

from survey.capture.gopro import protocol as gp
from survey.capture.gopro.backend import GoProCamera
from survey.capture.gopro.fake import FakeHero9
from survey.capture.port import CameraError


@pytest.fixture
def fake():
    with FakeHero9(encoding_s=0.2) as cam:
        yield cam


def _camera(fake: FakeHero9, **kw) -> GoProCamera:
    return GoProCamera(fake.ble, fake.url, open_timeout_s=5.0, media_wait_s=1.0, **kw)


def _sent(fake: FakeHero9, uuid: str) -> list[str]:
    return [gp.hexs(d) for u, d in fake.ble_log if u == uuid]


def test_packet_framing_round_trip():
    for n in (3, 19, 31, 32, 100, 300):
        payload = bytes(range(256)) * 2
        payload = payload[:n]
        asm = gp.Reassembler()
        got = [asm.feed(p) for p in gp.packets(payload)]
        assert got[-1] == payload and all(g is None for g in got[:-1])
        assert all(len(p) <= gp.PACKET_MAX for p in gp.packets(payload))
    assert gp.hexs(gp.packets(gp.shutter())[0]) == "03:01:01:01"  # ble_2_0 quick reference
    assert gp.hexs(gp.packets(gp.keep_alive())[0]) == "03:5b:01:42"
    assert gp.hexs(gp.packets(gp.load_preset_group())[0]) == "04:3e:02:03:e9"
    assert gp.hexs(gp.packets(gp.setting(122, 101))[0]) == "03:7a:01:65"


def test_configure_and_shoot_the_documented_way(fake, tmp_path):
    cam = _camera(fake)
    cam.configure()
    assert (
        fake.preset_group == 1001
        and fake.settings[122] == 101
        and fake.settings[83] == 1
        and fake.settings[59] == 0
    )
    assert fake.statuses[gp.STATUS_AP_MODE] == 1
    shot = cam.trigger(0)
    assert shot.camera_file == "100GOPRO/GOPR0003.JPG"  # two files were already on the card
    assert "03:01:01:01" in _sent(fake, gp.COMMAND)
    path = cam.fetch(shot, tmp_path / "p.jpg")
    assert path.read_bytes() == fake.media[shot.camera_file]
    # HERO9 rules: never the HTTP shutter, last_captured, USB control or COHN
    assert not [
        p
        for p in fake.http_log
        if p.startswith(
            ("/gopro/camera/shutter", "/gopro/media/last_captured", "/gopro/camera/control", "/gopro/cohn")
        )
    ]
    cam.close()


def test_http_down_while_encoding_is_waited_out(tmp_path):
    with FakeHero9(encoding_s=0.6) as fake:
        cam = _camera(fake)
        cam.configure()
        fake.statuses[gp.STATUS_ENCODING] = 0
        # the backend waits for the encoding edge; a media list while encoding is refused, then retried
        shot = cam.trigger(0)
        assert shot.camera_file.endswith("GOPR0003.JPG")
        r = httpx.Client(base_url=fake.url)
        fake._set_status(gp.STATUS_ENCODING, 1)
        with pytest.raises(httpx.HTTPError):
            r.get("/gopro/media/list", timeout=1.0)
        fake._set_status(gp.STATUS_ENCODING, 0)
        assert fake.http_refused_while_encoding >= 1
        assert r.get("/gopro/camera/shutter/start").status_code == 404  # HERO9: no HTTP shutter
        assert r.get("/gopro/media/last_captured").status_code == 404
        cam.close()


def test_ble_drop_mid_shot_recovers_the_file_from_the_card(fake, tmp_path):
    cam = _camera(fake)
    cam.configure()
    fake.drop_ble_on_shutter = True
    shot = cam.trigger(0)
    assert "recovered" in shot.extra and shot.camera_file.endswith("GOPR0003.JPG")
    assert fake.connects == 2
    assert cam.fetch(shot, tmp_path / "p.jpg").stat().st_size == len(fake.media[shot.camera_file])


def test_no_new_file_after_the_shot_is_a_failed_trigger(fake):
    cam = _camera(fake)
    cam.configure()
    fake.no_file_after_shot = True
    with pytest.raises(CameraError, match="no new file") as e:
        cam.trigger(0)
    assert not e.value.retryable


def test_truncated_download_is_refused_then_retried(fake, tmp_path):
    cam = _camera(fake)
    cam.configure()
    shot = cam.trigger(0)
    fake.truncate_downloads = 1
    with pytest.raises(CameraError, match="truncated") as e:
        cam.fetch(shot, tmp_path / "p.jpg")
    assert e.value.retryable and not (tmp_path / "p.jpg").exists() and not list(tmp_path.glob("*.part*"))
    assert cam.fetch(shot, tmp_path / "p.jpg").read_bytes() == fake.media[shot.camera_file]


def test_sd_full_is_refused_before_take_off():
    with FakeHero9(sd_full=True) as fake, pytest.raises(CameraError, match="SD card full"):
        _camera(fake).configure()


def test_battery_low_is_refused():
    with FakeHero9(battery_pct=5) as fake, pytest.raises(CameraError, match="battery low"):
        _camera(fake).configure()


def test_camera_asleep_after_missed_keep_alives_is_woken(monkeypatch):
    import survey.capture.gopro.backend as backend

    with FakeHero9(encoding_s=0.1, sleep_after_s=0.5) as fake:
        monkeypatch.setattr(backend, "KEEP_ALIVE_S", 3600.0)  # keep-alives stop: the camera sleeps
        cam = _camera(fake)
        cam.configure()
        time.sleep(0.8)
        assert fake.slept == 1 and not fake.ble.is_connected
        shot = cam.trigger(0)  # reconnects (a connect wakes it), configures again, shoots
        assert shot.camera_file.endswith("GOPR0003.JPG") and fake.connects == 2
        cam.close()
    with FakeHero9(encoding_s=0.1, sleep_after_s=0.5) as fake:
        monkeypatch.setattr(backend, "KEEP_ALIVE_S", 0.2)  # the documented 3 s, scaled to the fake's sleep
        cam = _camera(fake)
        cam.configure()
        time.sleep(1.2)
        assert fake.slept == 0 and fake.keep_alives >= 4
        assert "03:5b:01:42" in _sent(fake, gp.SETTINGS)
        cam.close()


def test_clock_far_off_is_set_over_ble():
    with FakeHero9(clock_offset_s=3 * 86_400.0) as fake:
        cam = _camera(fake)
        cam.configure()
        assert abs(fake.clock_offset_s) < 1.5  # 0x0D has 1 s resolution
        assert any(h.startswith("09:0d:07") for h in _sent(fake, gp.COMMAND))


def test_open_timeout_is_a_clear_error():
    class Hanging:
        is_connected = False

        def connect(self, timeout_s):
            time.sleep(5)

    cam = GoProCamera(Hanging(), "http://127.0.0.1:9", open_timeout_s=0.3)
    t = time.monotonic()
    with pytest.raises(CameraError, match=r"did not finish within 0\.3 s"):
        cam.configure()
    assert time.monotonic() - t < 2.0


def test_shutter_while_busy_waits_for_ready(fake):
    cam = _camera(fake)
    cam.configure()
    fake._set_status(gp.STATUS_BUSY, 1)
    import threading

    threading.Timer(0.3, lambda: fake._set_status(gp.STATUS_BUSY, 0)).start()
    t = time.monotonic()
    cam.trigger(0)
    assert time.monotonic() - t >= 0.3
