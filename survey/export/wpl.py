"""Plain-text ``QGC WPL 110`` waypoint file (docs/references.md S1.6).

One line per item, 12 tab-separated fields: index, current, frame, command, p1..p4, p5 = latitude,
p6 = longitude, p7 = altitude, autocontinue. Line (seq) 0 is the planned home (QGC and ArduPilot read
110 files that way), frame 0 (absolute). NaN params are written ``nan`` (Python's and Qt's float
parsers read it back).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from survey.mission import FRAME_GLOBAL, NAV_WAYPOINT, LoadedMission, MissionError, MissionItem

if TYPE_CHECKING:
    from survey.plan import SurveyPlan

HEADER = "QGC WPL 110"


def _fmt(v: float) -> str:
    if math.isnan(v):
        return "nan"
    return repr(float(v))


def wpl_text(
    items: tuple[MissionItem, ...], home_lat: float, home_lon: float, home_alt_m: float = 0.0
) -> str:
    lines = [HEADER]
    home = MissionItem(NAV_WAYPOINT, FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0, home_lat, home_lon, home_alt_m))
    for seq, it in enumerate((home, *items)):
        fields = [
            str(seq),
            "1" if seq == 0 else "0",
            str(it.frame),
            str(it.command),
            *(_fmt(p) for p in it.params),
            "1" if it.autocontinue else "0",
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def write_wpl(plan: SurveyPlan, path: str | Path) -> None:
    home = plan.home
    Path(path).write_text(wpl_text(plan.mission.items, home.lat_deg, home.lon_deg))


def parse_wpl(text: str, where: str = "wpl") -> tuple[LoadedMission | None, list[str]]:
    problems: list[str] = []
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        got = lines[0].strip() if lines else "(empty file)"
        return None, [f"{where}: first line is {got!r}, expected {HEADER!r}"]
    rows: list[MissionItem] = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t")
        if len(fields) != 12:
            problems.append(f"{where}:{n}: {len(fields)} tab-separated fields, QGC requires 12")
            continue
        try:
            seq, _cur, frame, cmd = (int(f) for f in fields[:4])
            params = tuple(float(f) for f in fields[4:11])
            auto = int(fields[11])
        except ValueError:
            problems.append(f"{where}:{n}: a field is not a number: {line!r}")
            continue
        if seq != len(rows):
            problems.append(f"{where}:{n}: index {seq}, expected {len(rows)}")
        rows.append(MissionItem(cmd, frame, params, bool(auto)))  # type: ignore[arg-type]
    if not rows:
        problems.append(f"{where}: no items")
        return None, problems
    home = rows[0]
    if abs(home.params[4]) > 90.0 or abs(home.params[5]) > 180.0:
        problems.append(f"{where}: home position {home.params[4]!r}, {home.params[5]!r} is not lat, lon")
        return None, problems
    loaded = LoadedMission(
        tuple(rows[1:]), (home.params[4], home.params[5]), home.params[6], (), None, "QGC WPL 110"
    )
    problems.extend(loaded.problems())
    return loaded, problems


def read_wpl(path: str | Path) -> tuple[LoadedMission | None, list[str]]:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionError(f"{path}: cannot read: {exc}") from None
    return parse_wpl(text, str(path))
