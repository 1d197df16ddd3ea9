"""The loopback fake HERO9 and the Open GoPro packet framing, in the main venv (no SDK): the HERO9 rules
the fake enforces and the two answers it gives the SDK's opening (pair-finish, COHN status query).
The `--camera gopro` backend itself (GoPro's SDK) is tested in its own venv: tests/gopro_sdk, run
from the main suite by tests/capture/test_gopro_sdk_suite.py."""

from __future__ import annotations

import httpx
import pytest

from survey.capture.gopro import fake as fake_mod
from survey.capture.gopro import protocol as gp
from survey.capture.gopro.fake import FakeHero9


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


def test_reassembler_takes_a_13_bit_header():
    """GoPro's SDK writes every request with the 13-bit header (`20:LL`): the fake must read it."""
    asm = gp.Reassembler()
    assert asm.feed(bytes.fromhex("2003010101")) == bytes.fromhex("010101")


def test_fake_http_follows_the_hero9_rules():
    with FakeHero9(encoding_s=0.6) as fake:
        r = httpx.Client(base_url=fake.url)
        assert r.get("/gopro/camera/shutter/start").status_code == 404  # HERO9: no HTTP shutter
        assert r.get("/gopro/media/last_captured").status_code == 404
        assert r.get("/gopro/cohn/status").status_code == 404
        assert r.get("/gopro/camera/control/wired_usb?p=1").status_code == 404
        fake._set_status(gp.STATUS_ENCODING, 1)
        with pytest.raises(httpx.HTTPError):  # the HTTP server is down while encoding
            r.get("/gopro/media/list", timeout=1.0)
        fake._set_status(gp.STATUS_ENCODING, 0)
        assert fake.http_refused_while_encoding == 1
        assert r.get("/gopro/media/list").json()["media"][0]["fs"][0]["n"] == "GOPR0001.JPG"
        info = r.get("/gopro/media/info", params={"path": "100GOPRO/GOPR0001.JPG"}).json()
        assert int(info["s"]) == len(fake.media["100GOPRO/GOPR0001.JPG"])
        r.close()


@pytest.mark.parametrize("reply", ["error", "status", "none"])
def test_fake_answers_pair_finish_and_the_cohn_query(reply):
    with FakeHero9(cohn_reply=reply) as fake:
        got: list[tuple[str, bytes]] = []
        fake.ble.connect(1.0)
        for u in (gp.QUERY_RESPONSE, fake_mod.NET_MGMT_RESPONSE):
            fake.ble.start_notify(u, lambda uuid, pkt: got.append((uuid, bytes(pkt))))
        fake.ble.write(fake_mod.NET_MGMT, gp.packets(fake_mod.PAIR_FINISH)[0])
        assert got.pop(0) == (fake_mod.NET_MGMT_RESPONSE, gp.packets(fake_mod.PAIR_FINISH_OK)[0])
        fake.ble.write(gp.QUERY, bytes.fromhex("04f56f0801"))  # the SDK's COHN status query
        want = fake_mod.COHN_REPLIES[reply]
        assert got == ([(gp.QUERY_RESPONSE, gp.packets(want)[0])] if want else [])
        assert fake.cohn_queries == 1


def test_fake_refuses_an_unknown_cohn_mode():
    with pytest.raises(ValueError, match="cohn_reply must be one of"):
        FakeHero9(cohn_reply="maybe")


def test_fake_drop_calls_the_disconnect_callback():
    with FakeHero9() as fake:
        calls: list[int] = []
        fake.ble.connect(1.0)
        fake.ble.on_drop = lambda: calls.append(1)
        fake.ble.drop()
        fake.ble.drop()  # already down: no second callback
        assert calls == [1] and not fake.ble.is_connected


def _gopro_args(*extra: str):
    import argparse

    from survey.capture.cli import add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(["--camera", "gopro", *extra])


def test_camera_gopro_without_the_sdk_says_where_it_lives():
    import importlib.util

    from survey.capture.cli import build_camera

    if importlib.util.find_spec("open_gopro") is not None:
        pytest.skip("GoPro's SDK is installed here: tests/gopro_sdk covers --camera gopro")
    with pytest.raises(ValueError, match=r"make setup-gopro.*\.venv-gopro/bin/survey capture"):
        build_camera(_gopro_args(), [])
