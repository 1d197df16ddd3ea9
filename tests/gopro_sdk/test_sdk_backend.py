"""`--camera gopro` (GoPro's SDK, `open_gopro.WirelessGoPro`) against the loopback fake HERO9 plugged in
through the SDK's own seams: its BLE client abstraction (`ble_adapter`, a `BLEController`), its Wi-Fi
controller (`wifi_adapter`) and its HTTP path (requests against the fake's loopback server). The
documented sequence, the HERO9 rules, the COHN workaround, the bound on `open()`, and each failure
scenario of issue 11."""

from __future__ import annotations

import threading
import time
from datetime import UTC, datetime

import pytest

from survey.capture.gopro import protocol as gp
from survey.capture.gopro.fake import FakeHero9
from survey.capture.port import CameraError
from tests.gopro_sdk.conftest import messages_written, sdk_camera

FORBIDDEN_ON_HERO9 = (
    "/gopro/camera/shutter",
    "/gopro/media/last_captured",
    "/gopro/camera/control",
    "/gopro/cohn",
)


def test_configure_and_shoot_the_documented_way(fake, tmp_path):
    cam = sdk_camera(fake)
    cam.configure()
    assert (fake.preset_group, fake.settings[122], fake.settings[83], fake.settings[59]) == (1001, 101, 1, 0)
    assert fake.statuses[gp.STATUS_AP_MODE] == 1  # the SDK turned the Wi-Fi AP on (0x17)
    assert fake.cohn_queries == 0  # the COHN workaround: no COHN query went out
    shot = cam.trigger(0)
    assert shot.camera_file == "100GOPRO/GOPR0003.JPG"  # two files were already on the card
    assert shot.size_bytes == len(fake.media[shot.camera_file])
    assert "01:01:01" in messages_written(fake, gp.COMMAND)  # the BLE shutter
    path = cam.fetch(shot, tmp_path / "p.jpg")
    assert path.read_bytes() == fake.media[shot.camera_file]
    assert not list(tmp_path.glob("*.part*"))
    # HERO9 rules: never the HTTP shutter, last_captured, USB control or COHN; and the SDK held its
    # HTTP requests until encoding had cleared (the fake refuses every request made while encoding)
    assert not [p for p in fake.http_log if p.startswith(FORBIDDEN_ON_HERO9)]
    assert fake.http_refused_while_encoding == 0
    assert cam.status().ready and cam.status().battery_pct == 80
    cam.close()
    assert not fake.ble.is_connected


def test_open_against_the_pre_cohn_answer_without_the_workaround_is_a_clear_error_in_time():
    """The fake answers the SDK's COHN status query with the bare error `f5:02` (gopro/OpenGoPro #927,
    a camera without COHN): open-gopro 0.22.0 never completes `open()`. The bound turns that into an
    error naming the cause, in the time given, and the camera is released."""
    with FakeHero9(cohn_reply="error") as fake:
        cam = sdk_camera(fake, open_timeout_s=2.0, cohn_workaround=False)
        t = time.monotonic()
        with pytest.raises(CameraError) as e:
            cam.configure()
        took = time.monotonic() - t
        assert (
            "did not finish within 2 s" in str(e.value) and "COHN" in str(e.value) and "#927" in str(e.value)
        )
        assert took < 2.0 + 5.0, took  # the bound plus releasing the SDK (its close is bounded too)
        assert fake.cohn_queries >= 1
        cam.close()
        assert not fake.ble.is_connected


def test_the_cohn_workaround_opens_the_same_camera():
    with FakeHero9(cohn_reply="error") as fake:
        cam = sdk_camera(fake, open_timeout_s=5.0)
        t = time.monotonic()
        cam.configure()
        assert time.monotonic() - t < 5.0 and fake.cohn_queries == 0
        cam.close()


def test_without_the_workaround_a_camera_that_has_cohn_opens():
    """Control: the same SDK opens when the camera answers with a COHN status (HERO12+)."""
    with FakeHero9(cohn_reply="status") as fake:
        cam = sdk_camera(fake, open_timeout_s=5.0, cohn_workaround=False)
        cam.configure()
        assert fake.cohn_queries >= 1
        cam.trigger(0)
        cam.close()


def test_open_with_no_ble_answer_at_all_is_a_clear_error_in_time():
    class Unreachable(FakeHero9):
        pass

    with FakeHero9() as fake:
        from survey.capture.gopro.sdk_backend import SdkGoProCamera
        from survey.capture.gopro.sdk_loopback import JoinedWifi, fake_ble_adapter

        base = fake_ble_adapter(fake)

        class NeverConnects(base):  # type: ignore[misc, valid-type]
            async def connect(self, disconnect_cb, device, timeout=15):
                import asyncio

                await asyncio.sleep(3600)

        cam = SdkGoProCamera(
            http_base_url=fake.url, ble_adapter=NeverConnects, wifi_adapter=JoinedWifi, open_timeout_s=1.0
        )
        t = time.monotonic()
        with pytest.raises(CameraError, match=r"within 1 s: no BLE connection"):
            cam.configure()
        assert time.monotonic() - t < 6.0
        cam.close()


def test_bad_arguments_are_refused():
    from survey.capture.gopro.sdk_backend import SdkGoProCamera

    with pytest.raises(ValueError, match="lens must be wide or linear"):
        SdkGoProCamera(lens="fisheye")
    with pytest.raises(ValueError, match="open_timeout_s must be > 0"):
        SdkGoProCamera(open_timeout_s=0)


def test_http_down_while_encoding_is_waited_out(tmp_path):
    """HERO9's HTTP server is down while encoding: the SDK holds HTTP until status 10 clears; here the
    server stays down 1 s longer than that and the SDK's retry of a refused connection covers it."""
    with FakeHero9(encoding_s=0.3) as fake:
        cam = sdk_camera(fake)
        cam.configure()
        fake.http_down_after_encoding_s = 1.0
        shot = cam.trigger(0)
        assert shot.camera_file.endswith("GOPR0003.JPG")
        assert fake.http_refused_while_encoding >= 1
        assert cam.fetch(shot, tmp_path / "p.jpg").read_bytes() == fake.media[shot.camera_file]
        cam.close()


def test_ble_drop_mid_shot_recovers_the_file_from_the_card(fake, tmp_path):
    cam = sdk_camera(fake)
    cam.configure()
    fake.drop_ble_on_shutter = True  # the photo is taken, the link dies before the answer
    t = time.monotonic()
    shot = cam.trigger(0)
    assert "recovered" in shot.extra and shot.camera_file.endswith("GOPR0003.JPG")
    assert fake.connects == 2 and cam.opens == 2
    assert time.monotonic() - t < 5.0  # the drop is seen at once, not after the SDK's 5 s write timeout
    assert cam.fetch(shot, tmp_path / "p.jpg").stat().st_size == len(fake.media[shot.camera_file])
    cam.close()


def test_ble_drop_mid_shot_without_a_photo_is_a_failed_trigger(fake):
    cam = sdk_camera(fake)
    cam.configure()
    fake.drop_ble_on_shutter = True
    fake.no_file_after_shot = True
    with pytest.raises(CameraError, match="no photo for trigger 0") as e:
        cam.trigger(0)
    assert not e.value.retryable
    cam.close()


def test_no_new_file_after_the_shot_is_a_failed_trigger(fake):
    cam = sdk_camera(fake, media_wait_s=1.0)
    cam.configure()
    fake.no_file_after_shot = True
    with pytest.raises(CameraError, match="no new file") as e:
        cam.trigger(0)
    assert not e.value.retryable
    cam.close()


def test_truncated_download_is_refused_then_retried(fake, tmp_path):
    cam = sdk_camera(fake)
    cam.configure()
    shot = cam.trigger(0)
    fake.truncate_downloads = 1  # the server declares the short length: only the size check sees it
    with pytest.raises(CameraError, match="truncated") as e:
        cam.fetch(shot, tmp_path / "p.jpg")
    assert e.value.retryable and not (tmp_path / "p.jpg").exists() and not list(tmp_path.glob("*.part*"))
    assert cam.fetch(shot, tmp_path / "p.jpg").read_bytes() == fake.media[shot.camera_file]
    cam.close()


def test_sd_full_is_refused_before_take_off():
    with FakeHero9(sd_full=True) as fake:
        cam = sdk_camera(fake)
        with pytest.raises(CameraError, match="SD card full") as e:
            cam.configure()
        assert not e.value.retryable
        cam.close()


def test_battery_low_is_refused():
    with FakeHero9(battery_pct=5) as fake:
        cam = sdk_camera(fake)
        with pytest.raises(CameraError, match=r"battery low \(5 % < 10 %"):
            cam.configure()
        cam.close()


def test_sd_filling_up_in_flight_stops_the_next_shot(fake):
    cam = sdk_camera(fake)
    cam.configure()
    fake.statuses[gp.STATUS_REMAINING_PHOTOS] = 1
    cam.trigger(0)  # the last photo that fits; the state read after it says 0 left
    with pytest.raises(CameraError, match="SD card full"):
        cam.trigger(1)
    cam.close()


def test_camera_asleep_after_missed_keep_alives_is_woken():
    with FakeHero9(encoding_s=0.1, sleep_after_s=0.5) as fake:
        cam = sdk_camera(fake, keep_alive_s=3600.0)  # keep-alives stop: the camera sleeps
        cam.configure()
        deadline = time.monotonic() + 5.0
        while fake.slept == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert fake.slept == 1 and not fake.ble.is_connected
        shot = cam.trigger(0)  # reconnects (a connect wakes it), configures again, shoots
        assert shot.camera_file.endswith("GOPR0003.JPG") and fake.connects == 2
        cam.close()


def test_keep_alive_every_interval_keeps_the_camera_awake():
    with FakeHero9(encoding_s=0.1, sleep_after_s=0.5) as fake:
        cam = sdk_camera(fake, keep_alive_s=0.2)  # the documented 3 s, scaled to the fake's sleep
        cam.configure()
        time.sleep(1.5)
        assert fake.slept == 0 and fake.keep_alives >= 5
        assert messages_written(fake, gp.SETTINGS).count("5b:01:42") == fake.keep_alives
        cam.close()


def test_clock_far_off_is_set_over_ble(tmp_path):
    from PIL import Image

    with FakeHero9(clock_offset_s=3 * 86_400.0) as fake:
        cam = sdk_camera(fake)
        cam.configure()
        assert cam.clock_set and abs(fake.clock_offset_s) < 1.5  # 0x0D has 1 s resolution
        assert any(m.startswith("0d:07:") for m in messages_written(fake, gp.COMMAND))
        shot = cam.trigger(0)
        exif = Image.open(cam.fetch(shot, tmp_path / "p.jpg")).getexif().get_ifd(0x8769)
        taken = datetime.strptime(exif[0x9003], "%Y:%m:%d %H:%M:%S").replace(tzinfo=UTC)
        assert abs(taken.timestamp() - time.time()) < 5.0  # the photo's own time is now right
        cam.close()


def test_shutter_while_busy_waits_for_ready(fake):
    cam = sdk_camera(fake)
    cam.configure()
    fake._set_status(gp.STATUS_BUSY, 1)
    threading.Timer(0.5, lambda: fake._set_status(gp.STATUS_BUSY, 0)).start()
    t = time.monotonic()
    cam.trigger(0)
    assert time.monotonic() - t >= 0.5
    cam.close()


def test_a_camera_that_never_clears_busy_is_a_clear_error(fake):
    cam = sdk_camera(fake, encoding_timeout_s=1.0)
    cam.configure()
    fake._set_status(gp.STATUS_BUSY, 1)
    with pytest.raises(CameraError, match=r"shutter.* within 1 s"):
        cam.trigger(0)
    fake._set_status(gp.STATUS_BUSY, 0)
    cam.close()


def test_survey_capture_builds_the_sdk_backend_from_its_options():
    import argparse

    from survey.capture.cli import add_arguments, build_camera
    from survey.capture.gopro.sdk_backend import SdkGoProCamera

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(
        ["--camera", "gopro", "--gopro-ble", "4500", "--gopro-lens", "linear", "--open-timeout", "12"]
        + ["--gopro-wifi-interface", "wlan1", "--gopro-no-cohn-workaround"]
    )
    cam = build_camera(args, [])
    assert isinstance(cam, SdkGoProCamera)
    assert (cam.target, cam.lens, cam.open_timeout_s, cam.wifi_interface) == ("4500", "linear", 12.0, "wlan1")
    assert not cam.cohn_workaround and cam.identity.lens == "Linear"
    cam.close()  # never opened: nothing to release but its temp folder
    with pytest.raises(ValueError, match="--open-timeout must be > 0"):
        build_camera(p.parse_args(["--camera", "gopro", "--open-timeout", "0"]), [])
