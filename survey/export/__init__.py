"""Writers for a survey plan: QGC `.plan`, `QGC WPL 110`, GeoJSON, the flight core's trajectory table,
a PNG map; `write_outputs` picks them by file extension or writes all of them into a folder."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from survey.plan import SurveyPlan


class ExportError(ValueError):
    """An output path or format is unusable."""


def _writers() -> dict[str, Callable[[SurveyPlan, Path], None]]:
    from survey.export import geojson, png_map, qgc_plan, trajectory, wpl

    return {
        ".plan": qgc_plan.write_plan,
        ".waypoints": wpl.write_wpl,
        ".txt": wpl.write_wpl,
        ".geojson": geojson.write_geojson,
        ".csv": trajectory.write_table_csv,
        ".json": trajectory.write_trajectory_json,
        ".png": png_map.write_png,
    }


# What `--out DIR` writes (file name -> writer extension).
BUNDLE = {
    "mission.plan": ".plan",
    "mission.waypoints": ".waypoints",
    "plan.geojson": ".geojson",
    "trajectory.csv": ".csv",
    "trajectory.json": ".json",
    "map.png": ".png",
}


def write_file(plan: SurveyPlan, path: str | Path) -> Path:
    """Write one output, the format chosen by the extension."""
    path = Path(path)
    writers = _writers()
    ext = path.suffix.lower()
    if ext not in writers:
        raise ExportError(
            f"{path}: unknown output type {ext or '(none)'!r}; use one of {', '.join(sorted(writers))}"
        )
    if path.parent and not path.parent.exists():
        raise ExportError(f"{path}: folder {path.parent} does not exist")
    writers[ext](plan, path)
    return path


def write_bundle(plan: SurveyPlan, folder: str | Path) -> list[Path]:
    """Every output into `folder` (created if needed)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ExportError(f"{folder}: exists and is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    writers = _writers()
    out = []
    for name, ext in BUNDLE.items():
        writers[ext](plan, folder / name)
        out.append(folder / name)
    return out
