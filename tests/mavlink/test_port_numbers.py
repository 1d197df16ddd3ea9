"""The vehicle port's enumerations (flightcore.api) are numbered as MAVLink numbers them, so the
bridge puts them on the wire as they are: every member against pymavlink's constant of that name,
and the commander's own command / landed-state numbers too. Also: the dependency direction (the
flight core imports neither pymavlink nor the bridge; the bridge imports the ports)."""

from __future__ import annotations

import ast
import pathlib

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.parameters import ParamType
from flightcore.api.vehicle import CommandOutcome, CoordinateFrame, MissionOutcome, MissionType
from flightcore.commander import landing, mission

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "enum, prefix",
    [
        (CommandOutcome, "MAV_RESULT_"),
        (MissionOutcome, "MAV_MISSION_"),
        (CoordinateFrame, "MAV_FRAME_"),
        (MissionType, "MAV_MISSION_TYPE_"),
        (ParamType, "MAV_PARAM_TYPE_"),
    ],
)
def test_enums_are_numbered_as_mavlink(enum, prefix):
    for member in enum:
        assert getattr(mavlink, prefix + member.name) == member.value, f"{enum.__name__}.{member.name}"


def test_commander_numbers_are_mavlinks():
    for value in mission.SUPPORTED_COMMANDS:
        assert mission.command_name(value) == mavlink.enums["MAV_CMD"][value].name
    for name in ("UNDEFINED", "ON_GROUND", "IN_AIR", "TAKEOFF", "LANDING"):
        assert getattr(landing, f"LANDED_{name}") == getattr(mavlink, f"MAV_LANDED_STATE_{name}")
    for name in ("NO_MISSION", "NOT_STARTED", "ACTIVE", "PAUSED", "COMPLETE"):
        assert getattr(mission, f"MISSION_STATE_{name}") == getattr(mavlink, f"MISSION_STATE_{name}")


def _imports(package: str) -> set[str]:
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split(".")[0])
    return found


def test_flight_core_imports_neither_pymavlink_nor_the_bridge():
    assert not {"pymavlink", "mavlink_bridge", "sitl", "survey"} & _imports("flightcore")
    assert {"flightcore"} & _imports("mavlink_bridge")  # the bridge implements the ports


def test_command_name_table_is_pymavlinks():
    from tools.gen_command_names import TARGET, table_source

    assert TARGET.read_text() == table_source(), "run python -m tools.gen_command_names"
