"""ArduPilot telemetry stream groups (SRn_*) and per-channel message scheduling.

Each MAVLink channel sends a message at the rate of its stream group (parameter
``SR<n>_<GROUP>`` in Hz, read live so REQUEST_DATA_STREAM and PARAM_SET act at once)
unless MAV_CMD_SET_MESSAGE_INTERVAL overrode it for that channel. All times are
simulation seconds.
"""

from __future__ import annotations

from enum import Enum
from typing import Callable, Iterable


class StreamGroup(Enum):
    """ArduPilot stream groups, valued by their parameter suffix."""

    RAW_SENS = "RAW_SENS"
    EXT_STAT = "EXT_STAT"
    RC_CHAN = "RC_CHAN"
    RAW_CTRL = "RAW_CTRL"
    POSITION = "POSITION"
    EXTRA1 = "EXTRA1"
    EXTRA2 = "EXTRA2"
    EXTRA3 = "EXTRA3"
    PARAMS = "PARAMS"
    ADSB = "ADSB"


# MAV_DATA_STREAM ids of REQUEST_DATA_STREAM -> groups (MAV_DATA_STREAM_ALL = 0 handled apart).
DATA_STREAM_GROUPS: dict[int, StreamGroup] = {
    1: StreamGroup.RAW_SENS,
    2: StreamGroup.EXT_STAT,
    3: StreamGroup.RC_CHAN,
    4: StreamGroup.RAW_CTRL,
    6: StreamGroup.POSITION,
    10: StreamGroup.EXTRA1,
    11: StreamGroup.EXTRA2,
    12: StreamGroup.EXTRA3,
}

# Groups touched by MAV_DATA_STREAM_ALL (everything but PARAMS and ADSB).
ALL_STREAM_GROUPS: tuple[StreamGroup, ...] = tuple(DATA_STREAM_GROUPS.values())

# Message id -> group, as in GCS_MAVLink_Parameters.cpp (only messages this simulator builds).
MESSAGE_GROUPS: dict[int, StreamGroup] = {
    27: StreamGroup.RAW_SENS,  # RAW_IMU
    116: StreamGroup.RAW_SENS,  # SCALED_IMU2
    29: StreamGroup.RAW_SENS,  # SCALED_PRESSURE
    137: StreamGroup.RAW_SENS,  # SCALED_PRESSURE2
    1: StreamGroup.EXT_STAT,  # SYS_STATUS
    42: StreamGroup.EXT_STAT,  # MISSION_CURRENT
    24: StreamGroup.EXT_STAT,  # GPS_RAW_INT
    87: StreamGroup.EXT_STAT,  # POSITION_TARGET_GLOBAL_INT
    33: StreamGroup.POSITION,  # GLOBAL_POSITION_INT
    32: StreamGroup.POSITION,  # LOCAL_POSITION_NED
    30: StreamGroup.EXTRA1,  # ATTITUDE
    164: StreamGroup.EXTRA1,  # SIMSTATE
    108: StreamGroup.EXTRA1,  # SIM_STATE
    74: StreamGroup.EXTRA2,  # VFR_HUD
    2: StreamGroup.EXTRA3,  # SYSTEM_TIME
    147: StreamGroup.EXTRA3,  # BATTERY_STATUS
    193: StreamGroup.EXTRA3,  # EKF_STATUS_REPORT
}

HEARTBEAT_INTERVAL_S = 1.0
_MIN_INTERVAL_S = 0.001
_MAX_INTERVAL_S = 60.0


def stream_param_name(channel_index: int, group: StreamGroup) -> str:
    """Parameter holding the rate (Hz) of ``group`` on channel ``channel_index``."""
    return f"SR{channel_index}_{group.value}"


class MessageScheduler:
    """Decides which periodic messages are due on one channel.

    ``rate_hz(group)`` gives the live stream rate; ``default_interval_s`` lists messages
    that have a fixed default outside any stream (HEARTBEAT) or none at all (0.0: only
    sent when an interval is set, e.g. POSITION_TARGET_LOCAL_NED).
    """

    def __init__(self, rate_hz: Callable[[StreamGroup], float], default_interval_s: dict[int, float]) -> None:
        self._rate_hz = rate_hz
        self._defaults = dict(default_interval_s)
        self._overrides_s: dict[int, float] = {}  # msg id -> interval, -1.0 = stopped
        self._next_due_s: dict[int, float] = {}

    def known(self, msg_id: int) -> bool:
        """True if this channel can schedule ``msg_id``."""
        return msg_id in MESSAGE_GROUPS or msg_id in self._defaults

    def interval_s(self, msg_id: int) -> float | None:
        """Current interval of ``msg_id``; None when it is not being sent."""
        override = self._overrides_s.get(msg_id)
        if override is not None:
            return None if override < 0 else override
        if msg_id in self._defaults:
            default = self._defaults[msg_id]
            return default if default > 0 else None
        group = MESSAGE_GROUPS.get(msg_id)
        if group is None:
            return None
        rate = self._rate_hz(group)
        if not rate > 0:
            return None
        return min(max(1.0 / rate, _MIN_INTERVAL_S), _MAX_INTERVAL_S)

    def set_interval(self, msg_id: int, interval_us: float) -> None:
        """Apply MAV_CMD_SET_MESSAGE_INTERVAL: 0 = default, -1 (any negative) = stop."""
        if interval_us == 0:
            self._overrides_s.pop(msg_id, None)
        elif interval_us < 0:
            self._overrides_s[msg_id] = -1.0
        else:
            self._overrides_s[msg_id] = min(max(interval_us * 1e-6, _MIN_INTERVAL_S), _MAX_INTERVAL_S)
        self._next_due_s.pop(msg_id, None)

    def reset_timing(self) -> None:
        """Forget next-due times, e.g. after stream rates changed, so new rates apply at once."""
        self._next_due_s.clear()

    def due(self, now_s: float, candidates: Iterable[int]) -> list[int]:
        """Messages among ``candidates`` due at ``now_s``; their next due time is advanced.

        The interval is looked up only when a message falls due, so a rate change made
        through the parameters takes effect after at most one old interval (or at once
        after ``reset_timing``).
        """
        out: list[int] = []
        next_due_s = self._next_due_s
        for msg_id in candidates:
            pending = next_due_s.get(msg_id)
            if pending is not None and now_s < pending:
                continue
            interval = self.interval_s(msg_id)
            if interval is None:
                self._next_due_s.pop(msg_id, None)
                continue
            next_due = self._next_due_s.get(msg_id)
            if next_due is None or now_s >= next_due:
                out.append(msg_id)
                base = now_s if next_due is None or now_s - next_due > interval else next_due
                self._next_due_s[msg_id] = base + interval
        return out
