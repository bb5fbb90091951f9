"""Missions: the upload/download protocol, the old "guided" MISSION_ITEM, and flying AUTO.

``MissionMixin`` hands mission messages to ``MissionService`` (the protocol state
machine), treats a MISSION_ITEM with current 2 as a fly-here in GUIDED (current 3 as an
altitude change, acknowledged and ignored), and in AUTO advances ``MissionRun``,
reporting MISSION_ITEM_REACHED and the firmware's "Reached ..." text.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint
from sitl.mavlink.channel import Channel
from sitl.mavlink.commands import ACCEPTED, CMD_DO_REPOSITION, Command
from sitl.mavlink.failsafes import SEVERITY_INFO, SEVERITY_WARNING
from sitl.mavlink.frames import valid_lat_lon
from sitl.mavlink.mission import NAV_RETURN_TO_LAUNCH, NAV_WAYPOINT, MissionItem, MissionResult
from sitl.mavlink.mission_run import MissionRun, Reached


class MissionMixin:
    """Mission handling of ``SimAutopilot`` (see the module docstring)."""

    def _home_item(self) -> MissionItem | None:
        home = self.nav.home
        if home is None:
            return None
        lat_e7, lon_e7 = int(round(home.lat_deg * 1e7)), int(round(home.lon_deg * 1e7))
        return MissionItem(0, 0, NAV_WAYPOINT, x=lat_e7, y=lon_e7, z=home.alt_m)

    def _on_mission(self, channel: Channel, msg: Any) -> None:
        name = msg.get_type()
        if name in ("MISSION_ITEM", "MISSION_ITEM_INT") and int(getattr(msg, "mission_type", 0) or 0) == 0 and msg.current in (2, 3):
            channel.send(self._guided_request(msg))
            return
        if name == "MISSION_REQUEST":
            self._mission_warning("got MISSION_REQUEST; use MISSION_REQUEST_INT!")
        if name == "MISSION_ITEM":
            self._mission_warning("got MISSION_ITEM; GCS should send MISSION_ITEM_INT")
        if name == "MISSION_COUNT":
            self._mission_channel = channel
        replies = self.mission.handle(msg, self._now or 0.0, self._home_item())
        if name in ("MISSION_ITEM", "MISSION_ITEM_INT") and any(
                r.get_type() == "MISSION_ACK" and r.type == 0 for r in replies):
            self.send_text(SEVERITY_INFO, "Flight plan received")  # MissionItemProtocol_Waypoints::complete
        for reply in replies:
            channel.send(reply)
        if self.mission.changed:
            self.mission.changed = False
            self._mission_run = MissionRun()

    def _mission_warning(self, text: str) -> None:
        """MissionItemProtocol's warnings about the old float messages, once per boot."""
        if text not in self._mission_warnings_sent:
            self._mission_warnings_sent.add(text)
            self.send_text(SEVERITY_WARNING, text)

    def _guided_request(self, msg: Any) -> mavlink2.MAVLink_message:
        """GCS_MAVLINK::handle_mission_item with current 2 (fly here, the old "guided"
        of Mission Planner and MAVProxy) or 3 (change altitude: acknowledged, ignored).

        A fly-here waypoint is handled as DO_REPOSITION without the mode-change flag,
        so it needs the vehicle in GUIDED, as both firmwares' handle_guided_request do.
        """
        result = MissionResult.ACCEPTED
        if msg.current == 2:
            is_int = msg.get_type() == "MISSION_ITEM_INT"
            params = (-1.0, 0.0, 0.0, math.nan, float(msg.x), float(msg.y), float(msg.z))
            cmd = Command(CMD_DO_REPOSITION, params, int(msg.frame), is_int, (msg.get_srcSystem(), msg.get_srcComponent()))
            ok = int(msg.command) == NAV_WAYPOINT and self._firmware_command(cmd) == ACCEPTED
            result = MissionResult.ACCEPTED if ok else MissionResult.ERROR
        return mavlink2.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), int(result), 0)

    def _on_mission_set_current(self, _channel: Channel, msg: Any) -> None:
        if 0 < msg.seq < len(self.mission.items):
            self._mission_run = MissionRun(seq=int(msg.seq), started=self._mission_run.started)
            self._broadcast(self._mission_current())

    def _poll_mission(self) -> None:
        replies = self.mission.poll(self._now or 0.0)
        if replies and self._mission_channel is not None:
            for reply in replies:
                self._mission_channel.send(reply)

    def _mission_item_ned(self, item: MissionItem) -> np.ndarray | None:
        """Simulator-frame target of a NAV item (altitude frames per MAV_FRAME), None if unusable."""
        if self.nav.ekf is None:
            return None
        lat, lon = item.x * 1e-7, item.y * 1e-7
        if item.command == NAV_RETURN_TO_LAUNCH or (item.x == 0 and item.y == 0):
            home = self.nav.home
            if home is None:
                return None
            lat, lon = home.lat_deg, home.lon_deg
        if not valid_lat_lon(lat, lon) or not math.isfinite(item.z):
            return None
        if item.frame in (3, 6):  # relative to home
            alt = (self.nav.home.alt_m if self.nav.home else self.nav.ekf.origin.alt_m) + item.z
        else:
            alt = item.z
        return self.nav.ekf.geodetic_to_sim(GeoPoint(lat, lon, alt))

    def _update_mission(self) -> None:
        """AUTO: follow the mission (see ``mission_run``); report arrivals, end as the firmware does."""
        run = self._mission_run
        if not self._in_auto():
            run.target_ned, run.announced_seq = None, None  # AUTO again: the current item is said again
            return
        self._announce_mission_item(run)  # real ArduSub / ArduRover 4.7 say it disarmed too (step boat.mission.start_disarmed)
        if not self._mission_allowed_to_run():
            return
        events = run.advance(
            self.mission.items, self._now or 0.0, self._state.position_ned,
            radius_m=self._mission_reached_radius_m(), item_ned=self._mission_item_ned,
        )  # fmt: skip
        for event in events:
            if isinstance(event, Reached):
                self._broadcast(mavlink2.MAVLink_mission_item_reached_message(event.seq))
                self._mission_reached_text(event.seq, event.distance_m)
            else:
                self._mission_done()
        self._announce_mission_item(run)

    def _announce_mission_item(self, run: MissionRun) -> None:
        text = run.to_announce(self.mission.items, self._mission_item_ned)
        if text is not None:
            self.send_text(SEVERITY_INFO, text)

    def _mission_reached_text(self, seq: int, distance_m: float) -> None:
        self.send_text(SEVERITY_INFO, f"Reached command #{seq}")

