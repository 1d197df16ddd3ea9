"""What flightcore's commands find by entry point (group `wheatcopter.mavlink`), so that flightcore
never imports mavlink_bridge (which imports flightcore's types): the simulator-API client and the
GCS/API vehicle server with PX4 SITL's port layout, as `sitl run` serves it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from mavlink_bridge.connection import px4_sitl_links
from mavlink_bridge.server import VehicleServer
from mavlink_bridge.simulator_api import SimulatorClient

if TYPE_CHECKING:
    from flightcore.commander import Commander
    from flightcore.commander.geo import LocalFrame


def simulator_client(
    url: str, frame: LocalFrame, ground_truth: bool = True, connect_timeout_s: float = 30.0
) -> SimulatorClient:
    """`--connect tcp:HOST:PORT`: the autopilot's side of the PX4 simulator API."""
    return SimulatorClient(url, frame, ground_truth=ground_truth, connect_timeout_s=connect_timeout_s)


def vehicle_server(
    commander: Commander,
    *,
    instance: int = 0,
    gcs_port: int = 14550,
    api_port: int = 14540,
    gcs_bind_port: int | None = None,
    api_bind_port: int | None = None,
    tlog: str | Path | None = None,
) -> VehicleServer:
    """The GCS and API links of `sitl run` for instance N, serving `commander`: they bind
    18570 + N / 14580 + N (or the given ports; 0 = any free one) and push to gcs_port and
    api_port + N (QGroundControl and MAVSDK listen there)."""
    gcs, api = px4_sitl_links(instance, gcs_port=gcs_port, api_port=api_port)
    if gcs_bind_port is not None:
        gcs = replace(gcs, bind_port=gcs_bind_port)
    if api_bind_port is not None:
        api = replace(api, bind_port=api_bind_port)
    return VehicleServer(commander, [gcs, api], tlog=tlog, system_id=instance + 1)
