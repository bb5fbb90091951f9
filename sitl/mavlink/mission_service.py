"""The MAVLink mission protocol (upload, download, clear) on top of ``mission.MissionUpload``.

Message handling only: the ``MissionService`` turns MISSION_* messages into replies
(returned to the caller, who sends them on the channel the request came from) and
keeps the stored mission. Only the plain mission type (0) is stored; fence and rally
uploads are answered MAV_MISSION_UNSUPPORTED. What AUTO does with the items is the
autopilot's business.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.mission import MissionItem, MissionResult, MissionUpload, UploadReply

MISSION_TYPE_MISSION = 0


def _item_from_int(msg: Any) -> MissionItem:
    return MissionItem(
        int(msg.seq), int(msg.frame), int(msg.command),
        float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
        int(msg.x), int(msg.y), float(msg.z), int(msg.autocontinue),
    )  # fmt: skip


def _item_from_float(msg: Any) -> MissionItem:
    x = msg.x * 1e7 if math.isfinite(msg.x) else 0.0
    y = msg.y * 1e7 if math.isfinite(msg.y) else 0.0
    clamp = 2**31 - 1
    return MissionItem(
        int(msg.seq), int(msg.frame), int(msg.command),
        float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
        int(max(-clamp, min(clamp, x))), int(max(-clamp, min(clamp, y))), float(msg.z), int(msg.autocontinue),
    )  # fmt: skip


class MissionService:
    """Mission storage and protocol of one vehicle (times are simulation seconds)."""

    def __init__(self, capacity: int = 700) -> None:
        self.upload = MissionUpload(capacity)
        self.changed = False  # set whenever a new mission was stored or cleared
        self.home_written = True  # the home item counts in MISSION_COUNT (see handle)

    @property
    def items(self) -> list[MissionItem]:
        """The stored mission, item 0 (home) first."""
        return self.upload.items

    def handle(self, msg: Any, now_s: float, home: MissionItem | None) -> list[mavlink2.MAVLink_message]:
        """Replies to one MISSION_* message (empty for messages that need none)."""
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = int(getattr(msg, "mission_type", 0) or 0)
        name = msg.get_type()
        if mission_type != MISSION_TYPE_MISSION and name != "MISSION_ACK":
            return [self._ack(sender, MissionResult.UNSUPPORTED, mission_type)]
        if name == "MISSION_COUNT":
            return self._reply(self.upload.start(sender, int(msg.count), now_s), stored_before=self.items)
        if name == "MISSION_ITEM_INT":
            return self._reply(self.upload.receive(sender, _item_from_int(msg), now_s), stored_before=self.items)
        if name == "MISSION_ITEM":
            return self._reply(self.upload.receive(sender, _item_from_float(msg), now_s), stored_before=self.items)
        if name == "MISSION_REQUEST_LIST":
            # AP_Mission::num_commands: the home item is counted once it is written (at boot,
            # and whenever home is set); MISSION_CLEAR_ALL removes it too
            count = len(self.items) or (1 if self.home_written else 0)
            return [mavlink2.MAVLink_mission_count_message(sender[0], sender[1], count, MISSION_TYPE_MISSION)]
        if name in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._download(sender, int(msg.seq), home, as_int=name == "MISSION_REQUEST_INT")
        if name == "MISSION_CLEAR_ALL":
            result = self.upload.clear()
            self.changed = self.changed or result == MissionResult.ACCEPTED
            if result == MissionResult.ACCEPTED:
                self.home_written = False
            return [self._ack(sender, result)]
        return []

    def poll(self, now_s: float) -> list[mavlink2.MAVLink_message]:
        """Resent requests and the upload timeout (to go to the uploader's channel)."""
        return self._reply(self.upload.poll(now_s), stored_before=self.items)

    def _reply(self, reply: UploadReply, *, stored_before: list[MissionItem]) -> list[mavlink2.MAVLink_message]:
        out: list[mavlink2.MAVLink_message] = []
        sysid, compid = reply.to
        if reply.request_seq is not None:
            # Real ArduPilot (MissionItemProtocol::queued_request_send) asks with the old
            # MISSION_REQUEST; this simulator asks with MISSION_REQUEST_INT, on purpose: MAVSDK's
            # mission_raw (coralguide upload) cancels the second vehicle's upload when asked with
            # MISSION_REQUEST (tests/mission/test_upload.py). Listed in the differential suite's
            # differences.toml (mission-request-int); both item messages are taken in reply.
            out.append(mavlink2.MAVLink_mission_request_int_message(sysid, compid, reply.request_seq, MISSION_TYPE_MISSION))
        if reply.ack is not None:
            out.append(self._ack(reply.to, reply.ack))
            if reply.ack == MissionResult.ACCEPTED and self.items is not stored_before:
                self.changed = True
        return out

    def _download(self, sender: tuple[int, int], seq: int, home: MissionItem | None, *, as_int: bool) -> list[mavlink2.MAVLink_message]:
        item = self.upload.item(seq, home)
        if item is None:
            return [self._ack(sender, MissionResult.INVALID_SEQUENCE)]
        if as_int:
            return [mavlink2.MAVLink_mission_item_int_message(
                sender[0], sender[1], item.seq, item.frame, item.command, 0, item.autocontinue,
                item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z, MISSION_TYPE_MISSION,
            )]  # fmt: skip
        return [mavlink2.MAVLink_mission_item_message(
            sender[0], sender[1], item.seq, item.frame, item.command, 0, item.autocontinue,
            item.param1, item.param2, item.param3, item.param4, item.x * 1e-7, item.y * 1e-7, item.z, MISSION_TYPE_MISSION,
        )]  # fmt: skip

    @staticmethod
    def _ack(to: tuple[int, int], result: MissionResult, mission_type: int = MISSION_TYPE_MISSION) -> mavlink2.MAVLink_message:
        return mavlink2.MAVLink_mission_ack_message(to[0], to[1], int(result), mission_type & 0xFF)
