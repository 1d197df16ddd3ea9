"""Fixtures for the SDK-backed `--camera gopro` backend against the loopback fake HERO9."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from survey.capture.gopro import protocol as gp
from survey.capture.gopro.fake import FakeHero9
from survey.capture.gopro.sdk_backend import SdkGoProCamera
from survey.capture.gopro.sdk_loopback import JoinedWifi, fake_ble_adapter


@pytest.fixture
def fake() -> Iterator[FakeHero9]:
    with FakeHero9(encoding_s=0.2) as cam:
        yield cam


def sdk_camera(fake: FakeHero9, **kw: Any) -> SdkGoProCamera:
    """The backend with the fake plugged into the SDK's seams (BLE adapter, Wi-Fi adapter, base URL)."""
    kw.setdefault("open_timeout_s", 10.0)
    kw.setdefault("media_wait_s", 3.0)
    return SdkGoProCamera(
        http_base_url=fake.url, ble_adapter=fake_ble_adapter(fake), wifi_adapter=JoinedWifi, **kw
    )


def messages_written(fake: FakeHero9, uuid: str) -> list[str]:
    """Whole messages the SDK wrote on one characteristic (packets reassembled), as hex."""
    asm = gp.Reassembler()
    out = []
    for u, pkt in fake.ble_log:
        if u == uuid and (msg := asm.feed(pkt)) is not None:
            out.append(gp.hexs(msg))
    return out


def pytest_configure(config: pytest.Config) -> None:
    # open-gopro 0.22.0 builds an unregister coroutine for every status observable it opens and never
    # awaits the ones it does not need (api/builders.py): its warning, not ours
    config.addinivalue_line("filterwarnings", "ignore:coroutine 'enforce_message_rules' was never awaited")
