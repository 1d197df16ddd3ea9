"""CameraTrigger against PX4's camera_trigger driver: one shutter per position, even when a transect
entry's DO_SET_CAM_TRIGG_DIST [d, 0, 1] asks for a distance trigger's first shot and a "trigger once"
together; no shot asked for while paused; v2 captures not gated by the pause."""

from __future__ import annotations

import math

from flightcore.commander.camera import (
    CMD_DO_DIGICAM_CONTROL,
    CMD_DO_SET_CAM_TRIGG_DIST,
    CMD_IMAGE_START_CAPTURE,
    CameraTrigger,
    CapturePose,
)


def _pose(t_s: float, x_m: float, y_m: float = 0.0) -> CapturePose:
    return CapturePose(t_s, x_m, y_m, 47.0, 8.0, 500.0, 5.0, (1.0, 0.0, 0.0, 0.0))


def _triggers(cam: CameraTrigger, poses: list[CapturePose]) -> list[dict]:
    out = []
    for p in poses:
        out += [e.data for e in cam.update(p) if e.kind == "camera_trigger"]
    return out


def test_transect_entry_fires_one_trigger_not_two():
    cam = CameraTrigger()
    cam.command(CMD_DO_SET_CAM_TRIGG_DIST, (10.0, 0.0, 1.0))
    first = _triggers(cam, [_pose(1.0, 0.0)])
    assert [e["seq"] for e in first] == [0]
    # then one per 10 m of ground distance, sampled every 0.5 m
    rest = _triggers(cam, [_pose(1.0 + 0.1 * i, 0.5 * i) for i in range(1, 61)])
    assert [e["seq"] for e in rest] == [1, 2, 3]
    times = [e["time_usec"] for e in first + rest]
    assert len(set(times)) == len(times)  # never two triggers at one time_usec


def test_a_survey_of_three_transects_gives_one_trigger_per_capture_point():
    """The plan's pattern (survey.mission): [d, 0, 1] at each run's first capture, [0, 0, 0] after its
    last; three runs of 3 points 36 m apart = 9 triggers, as the demo's 9 photos."""
    cam, t, seqs, pitch = CameraTrigger(), 0.0, [], 36.0
    for run in range(3):
        cam.command(CMD_DO_SET_CAM_TRIGG_DIST, (pitch, 0.0, 1.0))
        for i in range(73):  # 0..72 m along the run, 1 m steps
            t += 0.5
            seqs += [e["seq"] for e in _triggers(cam, [_pose(t, float(i), 100.0 * run)])]
        cam.command(CMD_DO_SET_CAM_TRIGG_DIST, (0.0, 0.0, 0.0))
        for i in range(5):  # the turn to the next run: paused, nothing
            t += 0.5
            seqs += [e["seq"] for e in _triggers(cam, [_pose(t, 72.0, 100.0 * run + 20.0 * i)])]
    assert seqs == list(range(9))


def test_trigger_once_while_paused_is_not_taken_as_px4():
    cam = CameraTrigger()
    cam.command(CMD_DO_SET_CAM_TRIGG_DIST, (5.0, 0.0, 0.0))
    assert len(_triggers(cam, [_pose(0.0, 0.0)])) == 1
    cam.command(CMD_DO_SET_CAM_TRIGG_DIST, (0.0, 0.0, 1.0))  # QGC's transect exit: pause + "trigger once"
    cam.command(CMD_DO_DIGICAM_CONTROL, (0, 0, 0, 0, 1))
    assert _triggers(cam, [_pose(1.0, 1.0), _pose(2.0, 20.0)]) == []
    # v2 capture is not the trigger driver's: it fires while the distance trigger is paused
    cam.command(CMD_IMAGE_START_CAPTURE, (0.0, 0.0, 1.0, 0.0))
    assert len(_triggers(cam, [_pose(3.0, 20.0)])) == 1
    # resumed: one shot at the entry, distance counted afresh from there
    cam.command(CMD_DO_SET_CAM_TRIGG_DIST, (5.0, 0.0, 1.0))
    got = _triggers(cam, [_pose(4.0, 30.0), _pose(5.0, 34.0), _pose(6.0, 35.0)])
    assert [e["time_usec"] for e in got] == [4_000_000, 6_000_000]


def test_digicam_single_shot_still_fires_when_not_paused():
    cam = CameraTrigger()
    cam.command(CMD_DO_DIGICAM_CONTROL, (0, 0, 0, 0, 1))
    got = _triggers(cam, [_pose(0.5, 0.0)])
    assert len(got) == 1 and math.isclose(got[0]["time_usec"], 500_000)
