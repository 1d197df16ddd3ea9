"""Camera triggering: distance triggering, single shots, and timed capture sequences.

Semantics follow PX4's `camera_trigger` driver and the MAVLink camera protocol:
- DO_SET_CAM_TRIGG_DIST (206): param1 > 0 sets the distance (m) and enables distance triggering,
  0 pauses it, -1 (any negative) disables it; param3 > 0 takes one shot at once.
- DO_DIGICAM_CONTROL (203): param5 == 1 takes one shot.
- IMAGE_START_CAPTURE (2000): param2 = interval (s), param3 = total images (0 = until stopped
  when interval > 0); the first shot is taken at once.
- IMAGE_STOP_CAPTURE (2001): stops a timed sequence.
Distance is measured on the ground plane from the last shot, as PX4 does.
At most one shot per update (per position): PX4's driver schedules every shot of a cycle on one
shutter callout (`shoot_once` re-arms the same timer), so a distance trigger's first shot and a
"trigger once" in the same cycle (QGC's DO_SET_CAM_TRIGG_DIST [d, 0, 1] at each transect entry)
make one CAMERA_TRIGGER, not two at the same time_usec. A shot asked for while distance triggering
is paused (DO_SET_CAM_TRIGG_DIST [0, 0, 1], what QGC sends at each transect exit, or
DO_DIGICAM_CONTROL) is not taken, as PX4's `shoot_once` does nothing while paused; Camera
Protocol v2 captures (IMAGE_START_CAPTURE) do not go through that driver and are not gated.
Each shot becomes two events: `camera_trigger` (CAMERA_TRIGGER, autopilot) and
`camera_image_captured` (CAMERA_IMAGE_CAPTURED, from the camera component) with position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightcore.api.vehicle import CommandOutcome, CommandResult, VehicleEvent

CMD_DO_DIGICAM_CONTROL = 203
CMD_DO_SET_CAM_TRIGG_DIST = 206
CMD_IMAGE_START_CAPTURE = 2000
CMD_IMAGE_STOP_CAPTURE = 2001
CAMERA_COMMANDS = frozenset(
    {CMD_DO_DIGICAM_CONTROL, CMD_DO_SET_CAM_TRIGG_DIST, CMD_IMAGE_START_CAPTURE, CMD_IMAGE_STOP_CAPTURE}
)


@dataclass(frozen=True, slots=True)
class CapturePose:
    """Where the vehicle is when the shutter fires."""

    t_s: float
    x_m: float  # local ENU (for distance triggering)
    y_m: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    relative_alt_m: float
    quaternion_wxyz: tuple[float, float, float, float]  # NED/FRD, as CAMERA_IMAGE_CAPTURED wants


class CameraTrigger:
    def __init__(self) -> None:
        self.distance_m = 0.0  # > 0: distance triggering on
        self._paused = False  # DO_SET_CAM_TRIGG_DIST 0 pauses; > 0 resumes (PX4 `_trigger_paused`)
        self._last_xy: tuple[float, float] | None = None
        self._interval_s = 0.0
        self._remaining: int | None = None  # None = unlimited
        self._next_t: float | None = None
        self._pending_now = 0
        self.image_index = -1  # index of the last image (CAMERA_IMAGE_CAPTURED starts at 0)
        self.trigger_seq = -1

    @property
    def active(self) -> bool:
        return self.distance_m > 0.0 or self._next_t is not None

    @property
    def busy(self) -> bool:
        """Anything to do at the next `update` (a pending shot or an active trigger)."""
        return self.active or self._pending_now > 0

    def command(self, command: int, params: tuple[float, ...]) -> CommandResult:
        """Apply a camera command (from COMMAND_LONG or a mission item); never raises."""
        p = tuple(params) + (math.nan,) * 7
        fin = [isinstance(v, (int, float)) and math.isfinite(v) for v in p[:7]]
        if command == CMD_DO_SET_CAM_TRIGG_DIST:
            if not fin[0]:
                return CommandResult(CommandOutcome.DENIED, "DO_SET_CAM_TRIGG_DIST: distance is not a number")
            if p[0] > 0.0:
                self.distance_m = float(p[0])
                self._paused = False
                self._last_xy = None  # first shot when the next position comes in
            elif p[0] == 0.0:
                self.distance_m = 0.0  # pause
                self._paused = True
            else:
                self.distance_m = 0.0
                self._last_xy = None
            if fin[2] and p[2] > 0.0 and not self._paused:
                self._pending_now += 1
            return CommandResult(CommandOutcome.ACCEPTED)
        if command == CMD_DO_DIGICAM_CONTROL:
            if fin[4] and round(p[4]) == 1 and not self._paused:
                self._pending_now += 1
            return CommandResult(CommandOutcome.ACCEPTED)
        if command == CMD_IMAGE_START_CAPTURE:
            interval = p[1] if fin[1] else 0.0
            count = int(p[2]) if fin[2] else 1
            if interval < 0.0 or count < 0:
                return CommandResult(
                    CommandOutcome.DENIED, f"IMAGE_START_CAPTURE: bad interval {interval} or count {count}"
                )
            if interval <= 0.0 or count == 1:
                self._pending_now += 1
                self._next_t = None
            else:
                self._interval_s = interval
                self._remaining = None if count == 0 else count
                self._next_t = -math.inf  # first shot at once
            return CommandResult(CommandOutcome.ACCEPTED)
        if command == CMD_IMAGE_STOP_CAPTURE:
            self._next_t = None
            self._remaining = None
            return CommandResult(CommandOutcome.ACCEPTED)
        return CommandResult(CommandOutcome.UNSUPPORTED, f"camera command {command} not supported")

    def update(self, pose: CapturePose) -> list[VehicleEvent]:
        """Fire whatever is due at `pose`; returns the events for the shots taken."""
        shots = self._pending_now
        self._pending_now = 0
        if self.distance_m > 0.0:
            if (
                self._last_xy is None
                or math.hypot(pose.x_m - self._last_xy[0], pose.y_m - self._last_xy[1]) >= self.distance_m
            ):
                shots += 1
                self._last_xy = (pose.x_m, pose.y_m)
        if self._next_t is not None and pose.t_s >= self._next_t:
            shots += 1
            self._next_t = pose.t_s + self._interval_s
            if self._remaining is not None:
                self._remaining -= 1
                if self._remaining <= 0:
                    self._next_t = None
                    self._remaining = None
        events: list[VehicleEvent] = []
        for _ in range(min(shots, 1)):  # one shutter per position (see the module docstring)
            self.trigger_seq += 1
            self.image_index += 1
            usec = int(round(pose.t_s * 1e6))
            events.append(
                VehicleEvent(
                    "camera_trigger",
                    {
                        "seq": self.trigger_seq,
                        "time_usec": usec,
                        "lat_deg": pose.lat_deg,
                        "lon_deg": pose.lon_deg,
                        "alt_amsl_m": pose.alt_amsl_m,
                    },
                )
            )
            events.append(
                VehicleEvent(
                    "camera_image_captured",
                    {
                        "index": self.image_index,
                        "time_usec": usec,
                        "lat_deg": pose.lat_deg,
                        "lon_deg": pose.lon_deg,
                        "alt_amsl_m": pose.alt_amsl_m,
                        "relative_alt_m": pose.relative_alt_m,
                        "quaternion": pose.quaternion_wxyz,
                        "file_url": "",
                        "x_m": pose.x_m,
                        "y_m": pose.y_m,
                    },
                )
            )
        return events

    def reset(self) -> None:
        CameraTrigger.__init__(self)
