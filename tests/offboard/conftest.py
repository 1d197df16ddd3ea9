"""Fixtures for the offboard tests: the `offboard-client` entry point for subprocesses (the
sitl harness is imported as tests.sitl.sitl_harness)."""

from __future__ import annotations

import os
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from flightcore.offboard import ENTRY_POINT_GROUP, ENTRY_POINT_NAME

HERE = Path(__file__).parent


@pytest.fixture(scope="session")
def offboard_env(tmp_path_factory) -> dict:
    """Environment for a `python -m flightcore.cli offboard` subprocess. The link is found by
    entry point (pyproject.toml); an editable install made before it was added lacks it, so a
    minimal distribution declaring just that entry point is put on PYTHONPATH then (nothing is
    added once `pip install -e .` has registered it)."""
    path = [os.getcwd(), os.environ.get("PYTHONPATH", "")]
    if not any(ep.name == ENTRY_POINT_NAME for ep in entry_points(group=ENTRY_POINT_GROUP)):
        site = tmp_path_factory.mktemp("entry_points")
        dist = site / "wheatcopter_offboard_edge-0.dist-info"
        dist.mkdir()
        (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: wheatcopter-offboard-edge\nVersion: 0\n")
        (dist / "entry_points.txt").write_text(
            f"[{ENTRY_POINT_GROUP}]\n{ENTRY_POINT_NAME} = mavlink_bridge.offboard_client:PX4OffboardLink.connect\n"
        )
        path.insert(1, str(site))
    return {"PYTHONPATH": os.pathsep.join(p for p in path if p), "PYTHONUNBUFFERED": "1"}
