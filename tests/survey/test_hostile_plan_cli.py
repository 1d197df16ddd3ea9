"""Issue 16 findings 14 and 15: `survey plan` at the edges of its inputs.

Expected behaviour (the project brief's standard for bad input, and argparse's convention for
unusable arguments: exit status 2 with a message naming the problem): a field too detailed to
plan, or options that would make more lanes / photos than the documented limits, are refused at
once with the number, never a traceback, a MemoryError or a run of minutes. The planner's work
grows linearly with the field's vertex count (candidate headings from a simplified hull; shapely
prepared geometry), not with its square.
"""

from __future__ import annotations

import json
import math

import pytest

from survey import pattern
from survey.cli import main
from survey.field import MAX_FIELD_VERTICES
from survey.pattern import MAX_LANES, MAX_PHOTOS

LAT0, LON0 = 10.4232523, 37.8881862


def _wavy_field(path, n: int, radius_m: float = 100.0) -> str:
    pts = []
    for k in range(n):
        a = 2 * math.pi * k / n
        r = radius_m * (1 + 0.05 * math.sin(7 * a))
        pts.append(
            [
                LON0 + r * math.cos(a) / (111_320 * math.cos(math.radians(LAT0))),
                LAT0 + r * math.sin(a) / 111_320,
            ]
        )
    pts.append(pts[0])
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [pts]}))
    return str(path)


def test_f14_plan_work_does_not_grow_with_the_square_of_the_vertex_count(tmp_path, monkeypatch, capsys):
    """Finding 14: 10k vertices took 43 s (one full layout per convex-hull edge, each O(n)).
    Now the number of full layouts is bounded (here <= 12) whatever the vertex count."""
    calls = []
    real = pattern.layout
    monkeypatch.setattr(pattern, "layout", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert main(["plan", "--field", _wavy_field(tmp_path / "f.geojson", 10_000), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["lanes"] >= 1 and s["captures"] >= 1
    assert len(calls) <= 12, f"{len(calls)} full layouts for a 10k-vertex field"


def test_f14_a_field_beyond_the_documented_vertex_count_is_refused(tmp_path, capsys):
    assert main(["plan", "--field", _wavy_field(tmp_path / "f.geojson", MAX_FIELD_VERTICES + 1)]) == 2
    err = capsys.readouterr().err
    assert f"{MAX_FIELD_VERTICES + 1}" in err and "vertices" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "args",
    [
        ["--spacing", "1e-9"],
        ["--photo-spacing", "1e-9"],
        ["--spacing", "0.001"],
        ["--mode", "cover", "--altitude-above-canopy", "0.001"],
    ],
)
def test_f15_spacing_that_would_make_too_many_lanes_or_photos_is_refused_at_once(args, capsys):
    """Finding 15: 1e-9 m asked for 745 GiB, 0.001 m ran 33-73 s into a MemoryError. Refused before
    any grid is built, naming the number and the limit (MAX_LANES / MAX_PHOTOS)."""
    assert main(["plan", "--field", "1ha", *args]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and ("lanes" in err or "photos" in err), err
    assert str(MAX_LANES) in err or str(MAX_PHOTOS) in err


# --- the rest of the class: CLI arguments at the edges ------------------------------------------
_EDGE_ARGS = [
    ["--spacing", "0"],
    ["--spacing", "-1"],
    ["--spacing", "nan"],
    ["--spacing", "inf"],
    ["--spacing", "1e308"],
    ["--photo-spacing", "nan"],
    ["--photo-spacing", "0.0001"],
    ["--photo-spacing", "1e308"],
    ["--speed", "0"],
    ["--speed", "1e-9"],
    ["--speed", "nan"],
    ["--speed", "1e9"],
    ["--altitude-above-canopy", "0"],
    ["--altitude-above-canopy", "-1"],
    ["--altitude-above-canopy", "1e6"],
    ["--altitude-above-canopy", "nan"],
    ["--crop-height", "nan"],
    ["--crop-height", "-5"],
    ["--heading", "nan"],
    ["--heading", "inf"],
    ["--heading", "1e308"],
    ["--hold", "-1"],
    ["--hold", "nan"],
    ["--trigger", "waypoint", "--hold", "1e12"],
    ["--side-overlap", "100"],
    ["--side-overlap", "1e9"],
    ["--side-overlap", "-5"],
    ["--side-overlap", "nan"],
    ["--mode", "cover", "--side-overlap", "99.99999"],
    ["--mode", "cover", "--front-overlap", "99.99999"],
    ["--battery-wh", "0"],
    ["--battery-wh", "nan"],
    ["--battery-reserve", "100"],
    ["--battery-reserve", "nan"],
    ["--drive-efficiency", "0"],
    ["--drive-efficiency", "nan"],
    ["--rotor-radius-m", "0"],
    ["--rotor-radius-m", "nan"],
    ["--origin", "95,0"],
    ["--origin", "nan,nan"],
    ["--home", "1e308,0"],
    ["--field", "1e-9ha"],
    ["--field", "1e12ha"],
    ["--field", "0x0m"],
    ["--field", "nanha"],
    ["--field", "1e308x1e308m"],
    ["--field", "/nonexistent/field.geojson"],
    ["--field", "/tmp"],
    ["-o", "/nonexistent/dir/x.plan"],
    ["-o", "/tmp"],
    ["-o", "x.unknownext"],
    ["--camera", "custom"],
    [
        "--camera",
        "custom",
        "--sensor-width-mm",
        "0",
        "--sensor-height-mm",
        "1",
        "--focal-length-mm",
        "1",
        "--image-width-px",
        "1",
        "--image-height-px",
        "1",
    ],
    [
        "--camera",
        "custom",
        "--sensor-width-mm",
        "6",
        "--sensor-height-mm",
        "4",
        "--focal-length-mm",
        "3",
        "--image-width-px",
        "1000000000",
        "--image-height-px",
        "1000000000",
    ],
]


def _run_bounded(args: list[str], limit_s: float = 20.0) -> int:
    import signal

    def _expired(*_):
        raise TimeoutError(f"still running after {limit_s} s")

    old = signal.signal(signal.SIGALRM, _expired)
    signal.setitimer(signal.ITIMER_REAL, limit_s)
    try:
        return main(args)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("args", _EDGE_ARGS, ids=lambda a: " ".join(a)[:60])
def test_hostile_plan_arguments_exit_0_or_2_quickly_with_a_reason(args, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        rc = _run_bounded(["plan", *args, "--json"])
    except SystemExit as exc:  # argparse refusing a value: exit 2 with its usage message
        rc = exc.code
    except Exception as exc:
        pytest.fail(f"{type(exc).__name__}: {exc}")
    out, err = capsys.readouterr()
    assert rc in (0, 2) and "Traceback" not in err
    if rc == 2:
        assert "error" in err
    else:
        s = json.loads(out)
        assert all(math.isfinite(v) for v in (s["path_length_m"], s["flight_time_s"], s["energy_wh"]))
