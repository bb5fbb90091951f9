"""Mission storage and the MAVLink mission upload protocol (AUTO's walk through the items is ``mission_run``).

Upload follows ``libraries/GCS_MAVLink/MissionItemProtocol.cpp``: MISSION_COUNT ->
MISSION_REQUEST_INT for each item in order (resent every second) -> MISSION_ITEM_INT
-> MISSION_ACK. Item 0 is home. Only the plain mission type is stored; fence and
rally uploads are refused with MAV_MISSION_UNSUPPORTED. Times are simulation seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import IntEnum


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT codes."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_RETURN_TO_LAUNCH = 20
# Frames a waypoint may use: GLOBAL, GLOBAL_RELATIVE_ALT, GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT
GLOBAL_FRAMES = {0, 5}
RELATIVE_ALT_FRAMES = {3, 6}
_FRAMES_ACCEPTED = GLOBAL_FRAMES | RELATIVE_ALT_FRAMES | {2}  # 2 = MAV_FRAME_MISSION (DO_ commands)

RESEND_INTERVAL_S = 1.0
UPLOAD_TIMEOUT_S = 8.0


@dataclass(frozen=True)
class MissionItem:
    """One stored item in MISSION_ITEM_INT terms (x, y = lat, lon * 1e7; z metres)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1


@dataclass
class UploadReply:
    """What the protocol wants sent: a MISSION_REQUEST_INT for ``request_seq`` and/or a MISSION_ACK."""

    request_seq: int | None = None
    ack: MissionResult | None = None
    to: tuple[int, int] = (0, 0)  # (sysid, compid) of the uploader


class MissionUpload:
    """State machine of one vehicle's mission upload; owns the stored mission."""

    def __init__(self, capacity: int = 700) -> None:
        self.capacity = capacity
        self.items: list[MissionItem] = []
        self._incoming: list[MissionItem] | None = None
        self._count = 0
        self._uploader: tuple[int, int] = (0, 0)
        self._last_rx_s = 0.0
        self._last_request_s = 0.0

    @property
    def uploading(self) -> bool:
        """True while an upload is in progress."""
        return self._incoming is not None

    def start(self, sender: tuple[int, int], count: int, now_s: float) -> UploadReply:
        """Handle MISSION_COUNT from ``sender``."""
        if self._incoming is not None and sender != self._uploader:
            return UploadReply(ack=MissionResult.DENIED, to=sender)
        if count == 0:
            self._incoming = None
            self.items = []
            return UploadReply(ack=MissionResult.ACCEPTED, to=sender)
        if count > self.capacity:
            return UploadReply(ack=MissionResult.NO_SPACE, to=sender)
        self._incoming, self._count, self._uploader = [], count, sender
        self._last_rx_s = self._last_request_s = now_s
        return UploadReply(request_seq=0, to=sender)

    def receive(self, sender: tuple[int, int], item: MissionItem, now_s: float) -> UploadReply:
        """Handle MISSION_ITEM_INT / MISSION_ITEM during an upload."""
        if self._incoming is None:
            # MissionItemProtocol::handle_mission_item: not receiving -> MAV_MISSION_ERROR
            return UploadReply(ack=MissionResult.ERROR, to=sender)
        if sender != self._uploader:
            return UploadReply(ack=MissionResult.DENIED, to=sender)
        expected = len(self._incoming)
        if item.seq != expected:
            return UploadReply(ack=MissionResult.INVALID_SEQUENCE, to=sender)
        if item.frame not in _FRAMES_ACCEPTED and item.seq != 0:
            self._incoming = None
            return UploadReply(ack=MissionResult.UNSUPPORTED_FRAME, to=sender)
        self._incoming.append(item)
        self._last_rx_s = self._last_request_s = now_s
        if len(self._incoming) < self._count:
            return UploadReply(request_seq=len(self._incoming), to=sender)
        self.items, self._incoming = self._incoming, None
        return UploadReply(ack=MissionResult.ACCEPTED, to=sender)

    def poll(self, now_s: float) -> UploadReply:
        """Resend the pending request each second; cancel after UPLOAD_TIMEOUT_S of silence."""
        if self._incoming is None:
            return UploadReply()
        if now_s - self._last_rx_s > UPLOAD_TIMEOUT_S:
            self._incoming = None
            return UploadReply(ack=MissionResult.OPERATION_CANCELLED, to=self._uploader)
        if now_s - self._last_request_s >= RESEND_INTERVAL_S:
            self._last_request_s = now_s
            return UploadReply(request_seq=len(self._incoming), to=self._uploader)
        return UploadReply()

    def clear(self) -> MissionResult:
        """MISSION_CLEAR_ALL: ERROR while an upload is in progress."""
        if self._incoming is not None:
            return MissionResult.ERROR
        self.items = []
        return MissionResult.ACCEPTED

    def item(self, seq: int, home: MissionItem | None) -> MissionItem | None:
        """Stored item ``seq`` for download; item 0 is always home (zeros before it is known,
        as AP_Mission::read_cmd_from_storage serves it)."""
        if seq == 0:
            return replace(home, seq=0) if home is not None else MissionItem(0, 0, NAV_WAYPOINT)
        if 0 <= seq < len(self.items):
            return self.items[seq]
        return None
