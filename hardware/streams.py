"""Asking a vehicle for the telemetry a mission needs, at the rates it needs.

Each message is asked for with MAV_CMD_SET_MESSAGE_INTERVAL (the interval in
microseconds of *vehicle* time). A firmware that does not know the command (it answers
UNSUPPORTED, or nothing at all) gets the old REQUEST_DATA_STREAM for all streams at the
highest rate asked instead. A message the firmware does not have (FAILED: e.g. SIM_STATE
on a real vehicle) is simply not there. The requests are sent again after every
reconnection and reboot (an ArduPilot forgets intervals at boot), without waiting on the
link's thread: the outcomes arrive through the command client's callbacks; at most one round a
second (``min_round_s``), the last one deferred rather than dropped, so a stranger whose packets
make the vehicle's clock jump back and forth cannot turn each into a dozen commands.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.commands import CommandClient, CommandOutcome
from hardware.link import AUTOPILOT_COMPONENT_ID, MavlinkLink

MSG = mavlink2  # message ids: mavlink2.MAVLINK_MSG_ID_*

# Rates [Hz of vehicle time] a mission asks of every vehicle; adapters add their own.
COMMON_RATES_HZ: dict[int, float] = {
    MSG.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    MSG.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    MSG.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    MSG.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    MSG.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    MSG.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 2.0,
    MSG.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    MSG.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    MSG.MAVLINK_MSG_ID_SIM_STATE: 10.0,  # a simulator's ground truth, for the run log; refused by real vehicles
}


@dataclass
class StreamReport:
    """What the last round of requests got: per message id, its MAV_RESULT name."""

    results: dict[int, str]
    fallback_used: bool = False


class StreamRequester:
    """Requests and re-requests one vehicle's message intervals."""

    def __init__(self, link: MavlinkLink, commands: CommandClient, rates_hz: Mapping[int, float], *, min_round_s: float = 1.0) -> None:
        self._link = link
        self._commands = commands
        self._rates_hz = dict(rates_hz)
        self._lock = threading.Lock()
        self.report = StreamReport({})
        self.rounds = 0
        self.min_round_s = min_round_s  # wall
        self._last_round_wall = -1e9
        self._deferred = False
        link.on_reconnect(self._on_reconnect)
        link.add_ticker(self._tick)

    def _on_reconnect(self) -> None:
        if self._link.wall_clock() - self._last_round_wall >= self.min_round_s:
            self.request()
        else:
            self._deferred = True

    def _tick(self, wall_s: float) -> None:
        if self._deferred and wall_s - self._last_round_wall >= self.min_round_s:
            self._deferred = False
            self.request()

    @property
    def rates_hz(self) -> dict[int, float]:
        return dict(self._rates_hz)

    def set_rate(self, msg_id: int, rate_hz: float) -> None:
        """Change one message's rate (0 stops it) and ask for it now."""
        with self._lock:
            self._rates_hz[msg_id] = rate_hz
        self._ask(msg_id, rate_hz)

    def scale_rates(self, factor: float) -> None:
        """Multiply every rate by ``factor`` (e.g. 0.5 to fit a slow radio) and ask again."""
        with self._lock:
            self._rates_hz = {k: v * factor for k, v in self._rates_hz.items()}
        self.request()

    def request(self) -> None:
        """Send every request now (non-blocking; safe on the link's thread)."""
        self.rounds += 1
        self._last_round_wall = self._link.wall_clock()
        with self._lock:
            rates = dict(self._rates_hz)
        self.report = StreamReport({})
        for msg_id, rate in rates.items():
            self._ask(msg_id, rate)

    def _ask(self, msg_id: int, rate_hz: float) -> None:
        interval_us = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
        pending = self._commands.send(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), interval_us, timeout_s=1.0, retries=1)
        pending.add_done_callback(lambda outcome, m=msg_id: self._done(m, outcome))

    def _done(self, msg_id: int, outcome: CommandOutcome) -> None:
        self.report.results[msg_id] = outcome.result_name
        if outcome.result in (None, mavlink2.MAV_RESULT_UNSUPPORTED) and not self.report.fallback_used:
            self.report.fallback_used = True
            self._fallback()

    def _fallback(self) -> None:
        target = self._link.system_id
        if target is None:
            return
        with self._lock:
            rate = max(self._rates_hz.values(), default=4.0)
        self._link.send(mavlink2.MAVLink_request_data_stream_message(target, AUTOPILOT_COMPONENT_ID, mavlink2.MAV_DATA_STREAM_ALL, int(round(rate)), 1))
