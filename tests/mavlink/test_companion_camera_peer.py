"""A companion camera on the vehicle's own system (`survey capture`: system 1, component 100) is a
peer when the vehicle has no camera of its own (`sitl run --camera none`), and an echo of our own
frames when it has one (then only the vehicle itself speaks as 1/100)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.server import VehicleServer

from .fake_backend import FakeBackend
from .mavlink_harness import Harness, command_long, make_links

M = mavlink

AUTOPILOT_VERSION = 148


def _ask_version_from_companion_camera(h: Harness) -> list:
    cam = h.client("api", sysid=1, compid=M.MAV_COMP_ID_CAMERA)
    cam.send(command_long(command=M.MAV_CMD_REQUEST_MESSAGE, params=(AUTOPILOT_VERSION,)))
    return [m.get_type() for m in h.collect(cam, 30)]


def test_camera_component_on_our_system_is_heard_when_the_vehicle_has_no_camera():
    h = Harness(VehicleServer(FakeBackend(), make_links(), camera=None).open(), FakeBackend())
    try:
        got = _ask_version_from_companion_camera(h)
        assert "COMMAND_ACK" in got and "AUTOPILOT_VERSION" in got
        counters = h.server.link("api").counters
        assert counters.bad_reasons["own frame echoed"] == 0
        assert counters.messages_in["COMMAND_LONG"] == 1
    finally:
        h.close()


def test_camera_component_on_our_system_is_our_echo_when_the_vehicle_has_a_camera():
    h = Harness(VehicleServer(FakeBackend(), make_links()).open(), FakeBackend())
    try:
        got = _ask_version_from_companion_camera(h)
        assert "COMMAND_ACK" not in got and "AUTOPILOT_VERSION" not in got
        assert h.server.link("api").counters.bad_reasons["own frame echoed"] == 1
    finally:
        h.close()


def test_autopilot_component_on_our_system_is_always_an_echo():
    h = Harness(VehicleServer(FakeBackend(), make_links(), camera=None).open(), FakeBackend())
    try:
        ap = h.client("api", sysid=1, compid=1)
        ap.send(command_long(command=M.MAV_CMD_REQUEST_MESSAGE, params=(AUTOPILOT_VERSION,)))
        assert "COMMAND_ACK" not in [m.get_type() for m in h.collect(ap, 30)]
        assert h.server.link("api").counters.bad_reasons["own frame echoed"] == 1
    finally:
        h.close()
