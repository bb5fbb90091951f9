"""COMMAND_LONG / COMMAND_INT as ArduPilot's GCS_Common.cpp handles them (the shared part).

``CommandMixin`` decodes both messages into one ``Command``, runs the commands every
ArduPilot vehicle knows (mode, arming, message intervals, REQUEST_MESSAGE, home,
pre-arm checks, reboot) and hands the rest to the firmware's ``_firmware_command``;
every command gets its COMMAND_ACK on the channel it came from, to its sender.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint
from sitl.mavlink import telemetry as tm
from sitl.mavlink.channel import Channel
from sitl.mavlink.frames import valid_lat_lon
from sitl.mavlink.navigation import ORIGIN_MAX_DISTANCE_M
from sitl.mavlink.streams import MESSAGE_GROUPS
from sitl.mavlink.telemetry_builder import DEFAULT_INTERVALS_S

# MAV_RESULT and MAV_CMD values, from pymavlink's enums
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = (
    mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED, mavlink2.MAV_RESULT_DENIED,
    mavlink2.MAV_RESULT_UNSUPPORTED, mavlink2.MAV_RESULT_FAILED,
)
CMD_NAV_LOITER_UNLIM = mavlink2.MAV_CMD_NAV_LOITER_UNLIM
CMD_NAV_RETURN_TO_LAUNCH = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
CMD_NAV_LAND = mavlink2.MAV_CMD_NAV_LAND
CMD_CONDITION_YAW = mavlink2.MAV_CMD_CONDITION_YAW
CMD_DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
CMD_DO_CHANGE_SPEED = mavlink2.MAV_CMD_DO_CHANGE_SPEED
CMD_DO_SET_HOME = mavlink2.MAV_CMD_DO_SET_HOME
CMD_DO_FLIGHTTERMINATION = mavlink2.MAV_CMD_DO_FLIGHTTERMINATION
CMD_DO_REPOSITION = mavlink2.MAV_CMD_DO_REPOSITION
CMD_PREFLIGHT_REBOOT_SHUTDOWN = mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
CMD_MISSION_START = mavlink2.MAV_CMD_MISSION_START
CMD_COMPONENT_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
CMD_RUN_PREARM_CHECKS = mavlink2.MAV_CMD_RUN_PREARM_CHECKS
CMD_GET_HOME_POSITION = mavlink2.MAV_CMD_GET_HOME_POSITION
CMD_GET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL
CMD_SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
CMD_REQUEST_MESSAGE = mavlink2.MAV_CMD_REQUEST_MESSAGE
CMD_REQUEST_AUTOPILOT_CAPABILITIES = mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES


@dataclass
class Command:
    """A COMMAND_LONG or COMMAND_INT, as ArduPilot handles both (params 5/6 kept as given)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None
    is_int: bool
    sender: tuple[int, int]

    def location(self) -> tuple[float, float, float] | None:
        """(lat, lon, alt) from params 5-7 (degrees for COMMAND_LONG, 1e7 ints for COMMAND_INT)."""
        x, y, z = self.params[4], self.params[5], self.params[6]
        if not all(math.isfinite(v) for v in (x, y, z)):
            return None
        lat, lon = (x * 1e-7, y * 1e-7) if self.is_int else (x, y)
        return (lat, lon, z) if valid_lat_lon(lat, lon) else None


class CommandMixin:
    """The command layer of ``SimAutopilot`` (see the module docstring)."""

    _reboot_pending = False

    def _on_command(self, channel: Channel, msg: Any) -> None:
        is_int = msg.get_msgId() == mavlink2.MAVLINK_MSG_ID_COMMAND_INT
        params = (
            msg.param1, msg.param2, msg.param3, msg.param4,
            float(msg.x) if is_int else msg.param5, float(msg.y) if is_int else msg.param6,
            msg.z if is_int else msg.param7,
        )  # fmt: skip
        cmd = Command(int(msg.command), tuple(float(p) for p in params), getattr(msg, "frame", None), is_int,
                      (msg.get_srcSystem(), msg.get_srcComponent()))  # fmt: skip
        result = self._command(cmd, channel)
        self._ack(channel, cmd.command, result, cmd.sender)
        if self._reboot_pending:
            self._reboot_pending = False
            self._reboot_requested = True

    def _command(self, cmd: Command, channel: Channel) -> int:
        """Execute one command and return its MAV_RESULT."""
        p = cmd.params
        c = cmd.command
        if c == CMD_DO_SET_MODE:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])):
                return DENIED
            return self._set_mode_common(int(p[0]) & 0xFF, int(p[1]) & 0xFFFFFFFF)
        if c == CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0], p[1])
        if c == CMD_SET_MESSAGE_INTERVAL:
            return self._set_message_interval(channel, p[0], p[1])
        if c == CMD_GET_MESSAGE_INTERVAL:
            return self._get_message_interval(channel, p[0])
        if c == CMD_REQUEST_MESSAGE:
            return self._request_message(channel, p[0])
        if c == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            channel.send(tm.autopilot_version(self.CAPABILITIES, self.VERSION, self.GIT_HASH))
            return ACCEPTED
        if c == CMD_GET_HOME_POSITION:
            msg = self._home_position()
            if msg is None:
                return FAILED
            channel.send(msg)
            return ACCEPTED
        if c == CMD_DO_SET_HOME:
            return self._do_set_home(cmd)
        if c == CMD_RUN_PREARM_CHECKS:
            if self._armed:
                return DENIED
            for bit, text in self._prearm_failures():
                self._report_check(bit, text, prefix="PreArm")
            return ACCEPTED
        if c == CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            if not math.isfinite(p[0]):
                return DENIED
            if int(p[0]) not in (1, 3):
                return UNSUPPORTED
            if self._armed:
                return FAILED
            self._reboot_pending = True
            return ACCEPTED
        result = self._firmware_command(cmd)
        return UNSUPPORTED if result is None else result

    def _set_message_interval(self, channel: Channel, msg_id_f: float, interval_f: float) -> int:
        """GCS_MAVLINK::set_message_interval: 0 default, -1 stop, < 1 ms -> 1 ms, > 60 s -> 60 s."""
        if not (math.isfinite(msg_id_f) and math.isfinite(interval_f)) or not 0 <= msg_id_f < 2**24:
            return FAILED
        msg_id, interval_us = int(msg_id_f), int(interval_f)
        if not channel.scheduler.known(msg_id):
            return FAILED
        if interval_us == 0:
            if msg_id not in MESSAGE_GROUPS and DEFAULT_INTERVALS_S.get(msg_id, 0.0) <= 0.0:
                return FAILED  # no default rate to go back to
            channel.scheduler.set_interval(msg_id, 0)
        elif interval_us == -1:
            channel.scheduler.set_interval(msg_id, -1)
        else:
            channel.scheduler.set_interval(msg_id, min(max(interval_us, 1000), 60_000_000))
        return ACCEPTED

    def _get_message_interval(self, channel: Channel, msg_id_f: float) -> int:
        if not math.isfinite(msg_id_f) or not 0 <= msg_id_f < 2**16:
            return FAILED
        msg_id = int(msg_id_f)
        if not channel.scheduler.known(msg_id):
            channel.send(mavlink2.MAVLink_message_interval_message(msg_id, 0))
            return FAILED
        interval = channel.scheduler.interval_s(msg_id)
        interval_us = -1 if interval is None else int(round(interval * 1e6))
        channel.send(mavlink2.MAVLink_message_interval_message(msg_id, interval_us))
        return ACCEPTED

    def _request_message(self, channel: Channel, msg_id_f: float) -> int:
        """MAV_CMD_REQUEST_MESSAGE: one copy now (ACCEPTED even if there is nothing to send yet)."""
        if not math.isfinite(msg_id_f) or not 0 <= msg_id_f < 2**24:
            return FAILED
        msg_id = int(msg_id_f)
        if msg_id not in self._buildable_ids() and not channel.scheduler.known(msg_id):
            return FAILED
        msg = self._build_safely(msg_id)
        if msg is not None:
            channel.send(msg)
        return ACCEPTED

    def _do_set_home(self, cmd: Command) -> int:
        if cmd.params[0] == 1.0:
            where = self.nav.location(self._state.position_ned) if self.nav.position_ok() else None
            if where is None:
                return FAILED
            self._set_home(where)
            self._home_locked = True  # set_home(..., lock=true): Rover's update_home leaves it
            return ACCEPTED
        location = cmd.location()
        if location is None or self.nav.ekf is None:
            return FAILED
        home = GeoPoint(*location)
        if np.hypot(*self.nav.ekf.geodetic_to_sim(home)[:2] - self.nav.ekf.to_sim(np.zeros(3))[:2]) > ORIGIN_MAX_DISTANCE_M:
            return FAILED
        self._set_home(home)
        self._home_locked = True
        return ACCEPTED

