"""What flightcore's commands find by entry point (group `wheatcopter.mavlink`), so that flightcore
never imports mavlink_bridge (which imports flightcore's types): the simulator-API client and the
GCS/API vehicle server with PX4 SITL's port layout, as `sitl run` serves it."""
from __future__ import annotations

from mavlink_bridge.connection import px4_sitl_links
from mavlink_bridge.server import VehicleServer
from mavlink_bridge.simulator_api import SimulatorClient


def simulator_client(url: str, frame, ground_truth: bool = True) -> SimulatorClient:
    """`--connect tcp:HOST:PORT`: the autopilot's side of the PX4 simulator API."""
    return SimulatorClient(url, frame, ground_truth=ground_truth)


def vehicle_server(commander, *, instance: int = 0, gcs_port: int = 14550, api_port: int = 14540,
                   tlog=None) -> VehicleServer:
    """The GCS (14550) and API (14540 + N) links of `sitl run`, serving `commander`."""
    return VehicleServer(commander, px4_sitl_links(instance, gcs_port=gcs_port, api_port=api_port),
                         tlog=tlog, system_id=instance + 1)
