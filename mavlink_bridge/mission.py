"""The mission protocol (docs/references.md P4): upload, download, clear, set current.

Upload (GCS -> vehicle)::

    GCS  MISSION_COUNT(n, type)  ->  vehicle MISSION_REQUEST_INT(0)  <- GCS MISSION_ITEM_INT(0)
         ... MISSION_REQUEST_INT(n-1) <- MISSION_ITEM_INT(n-1)  ->  MISSION_ACK(result, type)

* requests are always `_INT` first (MAVSDK refuses the float MISSION_REQUEST from non-ArduPilot
  vehicles); a GCS that answers MISSION_ACK(UNSUPPORTED) is served with legacy MISSION_REQUEST
  instead (PX4's `_int_mode` toggle); legacy MISSION_ITEM replies are accepted either way and
  converted to the INT form (`MissionItem`: degE7 for global frames, metres x 1e4 for local);
* a request unanswered for `retry_s` of app time is re-sent, up to `max_retries` times, then
  the upload is abandoned with STATUSTEXT (MAVSDK resends MISSION_COUNT, which restarts it);
* after the last item the mission is validated with `MissionPort.check_mission`; a refusal is
  the MISSION_ACK error it returns (e.g. MAV_MISSION_UNSUPPORTED) plus a STATUSTEXT reason, and
  the old mission is kept. Accepted -> `set_mission`, ACK ACCEPTED, MISSION_CURRENT(0,
  NOT_STARTED) so MAVSDK's progress resets;
* count 0 clears the mission and ACKs at once;
* a repeat of the last item after the ACK (the GCS lost our ACK) gets the same ACK again.

Download is stateless (MAVProxy keeps up to 5 requests in flight and re-requests after 2 s):
MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT; legacy
MISSION_REQUEST(seq) -> MISSION_ITEM, as PX4 does. Fence (1) and rally (2) are empty: count 0,
an empty upload / clear is ACCEPTED, a non-empty one is MAV_MISSION_UNSUPPORTED.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import GLOBAL_FRAMES, MissionCheck, MissionItem, MissionPort
from mavlink_bridge.mavtypes import MAVLinkMessage

M = mavlink
MISSION, FENCE, RALLY = M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY
MAX_ITEMS = 10_000
NOT_STARTED = 2  # MISSION_STATE_NOT_STARTED

# Frames whose x/y are local metres (INT form carries metres x 1e4).
LOCAL_FRAMES = frozenset(
    {
        M.MAV_FRAME_LOCAL_NED,
        M.MAV_FRAME_LOCAL_ENU,
        M.MAV_FRAME_LOCAL_OFFSET_NED,
        M.MAV_FRAME_BODY_NED,
        M.MAV_FRAME_BODY_OFFSET_NED,
        M.MAV_FRAME_BODY_FRD,
        M.MAV_FRAME_LOCAL_FRD,
        M.MAV_FRAME_LOCAL_FLU,
    }
)


def _xy_to_int(v: float, frame: int) -> int:
    if not math.isfinite(v):
        return 0
    scale = 1e7 if frame in GLOBAL_FRAMES else (1e4 if frame in LOCAL_FRAMES else 1.0)
    return max(-(2**31), min(2**31 - 1, int(round(v * scale))))


def _xy_to_float(v: int, frame: int) -> float:
    scale = 1e7 if frame in GLOBAL_FRAMES else (1e4 if frame in LOCAL_FRAMES else 1.0)
    return v / scale


def item_from_message(msg: MAVLinkMessage) -> MissionItem:
    """MissionItem from a MISSION_ITEM_INT (as is) or legacy MISSION_ITEM (x/y converted)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        x, y = int(msg.x), int(msg.y)
    else:
        x, y = _xy_to_int(msg.x, msg.frame), _xy_to_int(msg.y, msg.frame)
    return MissionItem(
        seq=msg.seq,
        frame=msg.frame,
        command=msg.command,
        current=msg.current,
        autocontinue=msg.autocontinue,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        x=x,
        y=y,
        z=msg.z,
        mission_type=msg.mission_type,
    )


def legacy_xy_problem(msg: MAVLinkMessage) -> MissionCheck | None:
    """Why a legacy MISSION_ITEM's float x/y cannot become a MissionItem, or None.

    In a global or local frame x/y are coordinates: an infinite one, or one NaN beside a number
    (a NaN latitude would otherwise become latitude 0 deg, issue 16 #5), is refused with
    MAV_MISSION_INVALID_PARAM5_X / _PARAM6_Y (MAVLink MAV_MISSION_RESULT). NaN in both means
    "not given", the INT form's 0/0. Other frames (MAV_FRAME_MISSION) do not use x/y."""
    if msg.get_type() != "MISSION_ITEM" or (msg.frame not in GLOBAL_FRAMES and msg.frame not in LOCAL_FRAMES):
        return None
    x, y = float(msg.x), float(msg.y)
    if math.isnan(x) and math.isnan(y):
        return None
    what = "latitude" if msg.frame in GLOBAL_FRAMES else "x"
    if not math.isfinite(x):
        return MissionCheck(M.MAV_MISSION_INVALID_PARAM5_X, f"item {msg.seq}: {what} {x} is not a number")
    if not math.isfinite(y):
        return MissionCheck(
            M.MAV_MISSION_INVALID_PARAM6_Y,
            f"item {msg.seq}: {'longitude' if what == 'latitude' else 'y'} {y} is not a number",
        )
    return None


def item_int_message(item: MissionItem, seq: int, target: tuple[int, int]) -> MAVLinkMessage:
    return M.MAVLink_mission_item_int_message(
        target[0],
        target[1],
        seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        item.mission_type,
    )


def item_float_message(item: MissionItem, seq: int, target: tuple[int, int]) -> MAVLinkMessage:
    return M.MAVLink_mission_item_message(
        target[0],
        target[1],
        seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        _xy_to_float(item.x, item.frame),
        _xy_to_float(item.y, item.frame),
        item.z,
        item.mission_type,
    )


@dataclass
class _Upload:
    source: tuple[int, int]
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    int_mode: bool = True
    last_request_s: float = 0.0
    retries: int = 0
    received_any: bool = False


@dataclass
class _Finished:
    source: tuple[int, int]
    mission_type: int
    count: int
    result: int


@dataclass
class MissionCounters:
    uploads_accepted: int = 0
    uploads_refused: int = 0
    uploads_timed_out: int = 0
    items_received: int = 0
    items_sent: int = 0
    request_retries: int = 0


class MissionProtocol:
    def __init__(
        self,
        backend: MissionPort,
        send: Callable[[Any, MAVLinkMessage], None],
        statustext: Callable[[str, int], None],
        on_current: Callable[[int, int | None], None],
        retry_s: float = 1.0,
        max_retries: int = 5,
    ) -> None:
        """`send(link, msg)`; `on_current(seq, mission_state_or_None)` announces MISSION_CURRENT."""
        self.backend = backend
        self._send = send
        self._statustext = statustext
        self._on_current = on_current
        self.retry_s = retry_s
        self.max_retries = max_retries
        self._uploads: dict[object, _Upload] = {}
        self._finished: dict[object, _Finished] = {}
        self.counters = MissionCounters()

    HANDLED = frozenset(
        {
            "MISSION_COUNT",
            "MISSION_ITEM_INT",
            "MISSION_ITEM",
            "MISSION_REQUEST_LIST",
            "MISSION_REQUEST_INT",
            "MISSION_REQUEST",
            "MISSION_ACK",
            "MISSION_CLEAR_ALL",
            "MISSION_SET_CURRENT",
        }
    )

    def handle(self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float) -> bool:
        t = msg.get_type()
        if t not in self.HANDLED:
            return False
        getattr(self, "_on_" + t.lower())(link, msg, src, now_s)
        return True

    # --- helpers -------------------------------------------------------------------------------
    def _ack(self, link: object, src: tuple[int, int], result: int, mission_type: int) -> None:
        self._send(link, M.MAVLink_mission_ack_message(src[0], src[1], result, mission_type))

    def _request(self, link: object, up: _Upload, now_s: float) -> None:
        seq = len(up.items)
        cls = M.MAVLink_mission_request_int_message if up.int_mode else M.MAVLink_mission_request_message
        self._send(link, cls(up.source[0], up.source[1], seq, up.mission_type))
        up.last_request_s = now_s

    def _mission(self) -> list[MissionItem]:
        try:
            return list(self.backend.mission())
        except Exception:
            return []

    # --- upload --------------------------------------------------------------------------------
    def _on_mission_count(
        self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float
    ) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        count = int(msg.count)
        up = self._uploads.get(link)
        if (
            up is not None
            and up.source == src
            and up.mission_type == mtype
            and up.count == count
            and not up.received_any
        ):
            self._request(link, up, now_s)  # a resent MISSION_COUNT: just ask again
            return
        if up is not None and up.source != src:
            self._refuse_busy(link, src, mtype, up)
            return
        self._uploads.pop(link, None)
        self._finished.pop(link, None)
        if mtype in (FENCE, RALLY):
            self._ack(link, src, M.MAV_MISSION_ACCEPTED if count == 0 else M.MAV_MISSION_UNSUPPORTED, mtype)
            if count:
                self._statustext(
                    f"{'geofence' if mtype == FENCE else 'rally'} upload unsupported", M.MAV_SEVERITY_WARNING
                )
            return
        if mtype != MISSION:
            self._ack(link, src, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if count > MAX_ITEMS:
            self._ack(link, src, M.MAV_MISSION_NO_SPACE, mtype)
            self._statustext(f"mission of {count} items: more than {MAX_ITEMS}", M.MAV_SEVERITY_WARNING)
            return
        if count == 0:
            self._call_clear()
            self._finished[link] = _Finished(src, mtype, 0, M.MAV_MISSION_ACCEPTED)
            self._ack(link, src, M.MAV_MISSION_ACCEPTED, mtype)
            self._on_current(0, None)
            return
        up = _Upload(src, mtype, count)
        self._uploads[link] = up
        self._request(link, up, now_s)

    def _refuse_busy(self, link: object, src: tuple[int, int], mtype: int, up: _Upload) -> None:
        """A second uploader on a link that is receiving a mission (issue 16 #8): PX4 answers
        MISSION_ACK MAV_MISSION_ERROR ("WPM: REJ. CMD: Busy", `mavlink_mission.cpp
        handle_mission_count`) and carries on with the transfer in progress, so both uploaders get
        a definite answer. The newcomer may retry once the first upload ends (or times out)."""
        self._ack(link, src, M.MAV_MISSION_ERROR, mtype)
        self._statustext(
            f"Mission upload busy: receiving item {len(up.items)}/{up.count} from "
            f"{up.source[0]}/{up.source[1]}, refused {src[0]}/{src[1]}",
            M.MAV_SEVERITY_WARNING,
        )

    def _on_mission_item_int(
        self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float
    ) -> None:
        self._on_item(link, msg, src, now_s)

    def _on_mission_item(self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float) -> None:
        self._on_item(link, msg, src, now_s)

    def _on_item(self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float) -> None:
        up = self._uploads.get(link)
        mtype = getattr(msg, "mission_type", MISSION)
        if up is None or up.source != src or up.mission_type != mtype:
            done = self._finished.get(link)
            if (
                done is not None
                and done.source == src
                and done.mission_type == mtype
                and msg.seq == done.count - 1
            ):
                self._ack(link, src, done.result, mtype)  # our ACK was lost: say it again
            return
        expected = len(up.items)
        if msg.seq != expected:
            # An old duplicate (seq < expected) or a skip: ask for the one we need.
            self._request(link, up, now_s)
            return
        self.counters.items_received += 1
        up.received_any = True
        up.retries = 0
        problem = legacy_xy_problem(msg)
        if problem is not None:
            del self._uploads[link]
            self._answer(link, up, problem)
            return
        up.items.append(item_from_message(msg))
        if len(up.items) < up.count:
            self._request(link, up, now_s)
            return
        del self._uploads[link]
        self._finish(link, up)

    def _finish(self, link: object, up: _Upload) -> None:
        try:
            check = self.backend.check_mission(tuple(up.items))
        except Exception as exc:
            check = MissionCheck(M.MAV_MISSION_ERROR, f"mission check failed: {type(exc).__name__}: {exc}")
        result = check.result if isinstance(check, MissionCheck) else M.MAV_MISSION_ERROR
        if result == M.MAV_MISSION_ACCEPTED:
            try:
                self.backend.set_mission(tuple(up.items))
            except Exception as exc:
                result = M.MAV_MISSION_ERROR
                check = MissionCheck(result, f"storing mission failed: {exc}")
        self._answer(link, up, MissionCheck(result, check.reason if isinstance(check, MissionCheck) else ""))

    def _answer(self, link: object, up: _Upload, check: MissionCheck) -> None:
        """End an upload with one MISSION_ACK (the mission protocol's definite answer)."""
        result = check.result
        if result == M.MAV_MISSION_ACCEPTED:
            self.counters.uploads_accepted += 1
        else:
            self.counters.uploads_refused += 1
            self._statustext(
                f"mission refused: {check.reason or 'result ' + str(result)}"[:150], M.MAV_SEVERITY_WARNING
            )
        self._finished[link] = _Finished(up.source, up.mission_type, up.count, result)
        self._ack(link, up.source, result, up.mission_type)
        if result == M.MAV_MISSION_ACCEPTED:
            self._on_current(0, NOT_STARTED)

    def _on_mission_ack(self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float) -> None:
        up = self._uploads.get(link)
        if up is None or up.source != src:
            return  # end of a download, nothing to do
        if msg.type == M.MAV_MISSION_UNSUPPORTED and up.int_mode:
            up.int_mode = False  # an old GCS without MISSION_ITEM_INT (PX4 _int_mode toggle)
            self._request(link, up, now_s)
            return
        del self._uploads[link]  # the GCS cancelled
        self._statustext(f"mission upload cancelled by GCS (ack {msg.type})", M.MAV_SEVERITY_INFO)

    def poll(self, now_s: float) -> None:
        for link, up in list(self._uploads.items()):
            if now_s - up.last_request_s < self.retry_s:
                continue
            if up.retries >= self.max_retries:
                del self._uploads[link]
                self.counters.uploads_timed_out += 1
                self._statustext(
                    f"mission upload timed out waiting for item {len(up.items)}", M.MAV_SEVERITY_WARNING
                )
                continue
            up.retries += 1
            self.counters.request_retries += 1
            self._request(link, up, now_s)

    @property
    def uploading(self) -> bool:
        return bool(self._uploads)

    # --- download --------------------------------------------------------------------------------
    def _on_mission_request_list(
        self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float
    ) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype in (FENCE, RALLY):
            count = 0
        elif mtype == MISSION:
            count = len(self._mission())
        else:
            self._ack(link, src, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        self._send(link, M.MAVLink_mission_count_message(src[0], src[1], count, mtype))

    def _serve(self, link: object, msg: MAVLinkMessage, src: tuple[int, int], as_int: bool) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        items = self._mission() if mtype == MISSION else []
        if not 0 <= msg.seq < len(items):
            self._ack(link, src, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        item = items[msg.seq]
        build = item_int_message if as_int else item_float_message
        self._send(link, build(item, msg.seq, src))
        self.counters.items_sent += 1

    def _on_mission_request_int(
        self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float
    ) -> None:
        self._serve(link, msg, src, True)

    def _on_mission_request(
        self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float
    ) -> None:
        self._serve(link, msg, src, False)

    # --- clear / set current ----------------------------------------------------------------------
    def _call_clear(self) -> None:
        try:
            self.backend.clear_mission()
        except Exception as exc:
            self._statustext(f"clear mission failed: {exc}"[:150], M.MAV_SEVERITY_ERROR)

    def _on_mission_clear_all(
        self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float
    ) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype in (MISSION, M.MAV_MISSION_TYPE_ALL):
            self._call_clear()
            self._on_current(0, None)
        elif mtype not in (FENCE, RALLY):
            self._ack(link, src, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        self._ack(link, src, M.MAV_MISSION_ACCEPTED, mtype)

    def _on_mission_set_current(
        self, link: object, msg: MAVLinkMessage, src: tuple[int, int], now_s: float
    ) -> None:
        try:
            res = self.backend.set_mission_current(int(msg.seq))
        except Exception as exc:
            self._statustext(f"set current failed: {exc}"[:150], M.MAV_SEVERITY_ERROR)
            return
        if res.result == M.MAV_RESULT_ACCEPTED:
            self._on_current(int(msg.seq), None)
        else:
            self._statustext(
                res.reason or f"mission item {msg.seq} cannot be made current", M.MAV_SEVERITY_WARNING
            )
