"""Fixtures for the yield/counting tests: no network, synthetic images, optional vision stack."""

from __future__ import annotations

import ipaddress
import socket

import numpy as np
import pytest

from survey.synthetic import CanopySpec, generate_canopy


def _is_loopback(host: object) -> bool:
    if not isinstance(host, str):
        return False
    if host in ("localhost", ""):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class NetworkAttempt(AssertionError):
    """A test tried to reach a non-loopback address."""


@pytest.fixture(autouse=True)
def no_network(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Fail any connect or DNS lookup to a non-loopback host; record what was tried."""
    attempts: list[str] = []
    real_connect, real_connect_ex = socket.socket.connect, socket.socket.connect_ex
    real_getaddrinfo = socket.getaddrinfo

    def guard(addr: object) -> None:
        host = addr[0] if isinstance(addr, tuple) else addr
        if not _is_loopback(host):
            attempts.append(str(host))
            raise NetworkAttempt(f"network access to {host!r} attempted")

    def connect(self: socket.socket, addr: object) -> object:
        if self.family in (socket.AF_INET, socket.AF_INET6):
            guard(addr)
        return real_connect(self, addr)

    def connect_ex(self: socket.socket, addr: object) -> object:
        if self.family in (socket.AF_INET, socket.AF_INET6):
            guard(addr)
        return real_connect_ex(self, addr)

    def getaddrinfo(host: str | bytes | None, *args: object, **kwargs: object) -> object:
        h = host.decode() if isinstance(host, bytes) else host
        if h is not None and not _is_loopback(h):
            attempts.append(str(h))
            raise NetworkAttempt(f"DNS lookup of {h!r} attempted")
        return real_getaddrinfo(host, *args, **kwargs)

    monkeypatch.setattr(socket.socket, "connect", connect)
    monkeypatch.setattr(socket.socket, "connect_ex", connect_ex)
    monkeypatch.setattr(socket, "getaddrinfo", getaddrinfo)
    return attempts


@pytest.fixture(scope="session")
def sparse_canopies():
    """Three 1024-px canopies at 0.5 mm/px, 150 heads/m², with their labels."""
    return [generate_canopy(CanopySpec(heads_per_m2=150), seed=s) for s in range(3)]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
