"""Fixtures for the MAVLink protocol tests (helpers live in mavlink_harness.py)."""

from __future__ import annotations

import pytest

from mavlink_bridge.server import VehicleServer

from .fake_backend import FakeBackend
from .mavlink_harness import Harness, make_links


@pytest.fixture
def harness():
    """A VehicleServer (links "gcs" normal, "api" onboard, free ports) around a FakeBackend."""
    backend = FakeBackend()
    h = Harness(VehicleServer(backend, make_links()).open(), backend)
    yield h
    h.close()
