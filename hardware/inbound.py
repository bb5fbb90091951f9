"""What a link lets through to its subscribers: every parsed message is screened first.

``InboundScreen.check(msg, ...)`` returns why a message must be dropped, or None. Dropped are:

- ``unknown``: a message id the dialect does not know (pymavlink's ``UNKNOWN_<id>``);
- ``non_finite``: a NaN or infinite float in any field (the decoder and everything above it
  would carry it into estimates and setpoints), except the fields where MAVLink defines NaN as
  "unknown" and ArduPilot sends it (``NAN_MEANS_UNKNOWN``: HOME_POSITION's quaternion and its
  local x, y, z before the EKF has an origin; a gimbal's unknown rates), which nothing reads;
- ``implausible``: the vehicle's own position, velocity, attitude, origin or home outside what
  any vehicle can report (latitudes beyond ±90°, positions beyond 100 km, speeds over 100 m/s);
- ``conflict``: a HEARTBEAT of the vehicle's system id and autopilot component whose MAV_TYPE or
  autopilot differs from the vehicle's (a second vehicle claiming the same id).

It also notices, without dropping anything, a vehicle clock that keeps jumping back and forth
(``clock_conflicts``: two senders stamping one system id), which only MAVLink2 signing can sort
out. Counts are kept per reason (``counts``); ``due_report`` hands the link a line to report
when something new was dropped, at most every ``report_period_s`` wall seconds.

Nothing here reads a clock or a socket: the link passes the wall time in.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from functools import lru_cache
from operator import attrgetter
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_AUTOPILOT = mavlink2.MAV_COMP_ID_AUTOPILOT1
_NOT_A_VEHICLE = {mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_TYPE_CAMERA, mavlink2.MAV_TYPE_GIMBAL}
MAX_POSITION_M = 100_000.0
MAX_DEPTH_M = 11_000.0
MAX_SPEED_M_S = 100.0
_LAT_E7, _LON_E7 = 90 * 10**7, 180 * 10**7


# Float fields where the MAVLink definition makes NaN mean "unknown", as real ArduPilot 4.7 SITL
# sends them (seen on both vehicles); nothing of ours reads them.
NAN_MEANS_UNKNOWN: dict[str, frozenset[str]] = {
    "HOME_POSITION": frozenset({"q", "x", "y", "z", "approach_x", "approach_y", "approach_z"}),
    "GIMBAL_DEVICE_ATTITUDE_STATUS": frozenset({"angular_velocity_x", "angular_velocity_y", "angular_velocity_z",
                                                "delta_yaw", "delta_yaw_velocity"}),
    "ATTITUDE_QUATERNION": frozenset({"repr_offset_q"}),
}


@lru_cache(maxsize=None)
def _float_fields(msg_class: type) -> tuple[Callable[[object], tuple], bool, bool] | None:
    """(a getter of the class's float fields, whether one field alone, whether any is an array); None: no floats."""
    lengths = dict(zip(msg_class.ordered_fieldnames, msg_class.array_lengths))
    unknown_ok = NAN_MEANS_UNKNOWN.get(msg_class.msgname, frozenset())
    names = [n for n, t in zip(msg_class.fieldnames, msg_class.fieldtypes) if t in ("float", "double") and n not in unknown_ok]
    if not names:
        return None
    return attrgetter(*names), len(names) == 1, any(lengths.get(n, 0) for n in names)


def _finite(msg: mavlink2.MAVLink_message) -> bool:
    fields = _float_fields(type(msg))
    if fields is None:
        return True
    getter, single, arrays = fields
    values = (getter(msg),) if single else getter(msg)
    if arrays:
        values = [v for value in values for v in (value if isinstance(value, (list, tuple)) else (value,))]
    try:
        if math.isfinite(sum(values)):  # a NaN or an infinity anywhere makes the sum one
            return True
    except TypeError:
        pass
    return all(not isinstance(v, float) or math.isfinite(v) for v in values)  # huge finite doubles may sum to infinity


def _lat_lon_ok(lat_e7: int, lon_e7: int) -> bool:
    return abs(lat_e7) <= _LAT_E7 and abs(lon_e7) <= _LON_E7


def _implausible(msg: mavlink2.MAVLink_message, msg_type: str) -> bool:
    """True if ``msg`` (the vehicle's own) reports what no vehicle can be."""
    if msg_type == "LOCAL_POSITION_NED":
        return (max(abs(msg.x), abs(msg.y)) > MAX_POSITION_M or abs(msg.z) > MAX_POSITION_M
                or max(abs(msg.vx), abs(msg.vy), abs(msg.vz)) > MAX_SPEED_M_S)
    if msg_type == "GLOBAL_POSITION_INT":
        return (not _lat_lon_ok(msg.lat, msg.lon) or abs(msg.alt) > MAX_POSITION_M * 1000
                or max(abs(msg.vx), abs(msg.vy), abs(msg.vz)) > MAX_SPEED_M_S * 100)
    if msg_type == "ATTITUDE":
        return max(abs(msg.roll), abs(msg.pitch)) > math.pi + 1e-3 or abs(msg.yaw) > 2 * math.pi + 1e-3
    if msg_type == "GPS_RAW_INT":
        return msg.fix_type >= 2 and not _lat_lon_ok(msg.lat, msg.lon)
    if msg_type == "GPS_GLOBAL_ORIGIN":
        return not _lat_lon_ok(msg.latitude, msg.longitude) or abs(msg.altitude) > MAX_POSITION_M * 1000
    if msg_type == "HOME_POSITION":
        return not _lat_lon_ok(msg.latitude, msg.longitude) or abs(msg.altitude) > MAX_POSITION_M * 1000
    if msg_type == "EKF_STATUS_REPORT":
        return min(msg.velocity_variance, msg.pos_horiz_variance, msg.pos_vert_variance, msg.compass_variance) < 0
    if msg_type == "VFR_HUD":
        return abs(msg.alt) > MAX_POSITION_M or abs(msg.groundspeed) > MAX_SPEED_M_S
    return False


class InboundScreen:
    """Screens one link's messages (see the module docstring)."""

    def __init__(self, *, report_period_s: float = 5.0, clock_window_s: float = 10.0, clock_jumps: int = 3) -> None:
        self.counts: Counter[str] = Counter()
        self.clock_conflicts = 0
        self._report_period_s = report_period_s
        self._reported: Counter[str] = Counter()
        self._next_report_s = 0.0
        self._last_boot_ms: dict[int, int] = {}
        self._jumps: deque[float] = deque()
        self._clock_window_s = clock_window_s
        self._clock_jumps = clock_jumps
        self._clock_reported_s = -1e9
        self._clock_reported = 0
        self._vehicles: dict[int, tuple[int, int]] = {}  # system id -> (MAV_TYPE, MAV_AUTOPILOT) first heard

    @property
    def dropped(self) -> int:
        return sum(self.counts.values())

    def check(self, msg: mavlink2.MAVLink_message, msg_type: str, own_system_id: int | None, wall_s: float) -> str | None:
        """Why ``msg`` must not reach the subscribers, or None (and it is counted under that reason)."""
        reason = self._reason(msg, msg_type, own_system_id, wall_s)
        if reason is not None:
            self.counts[reason] += 1
        return reason

    def _reason(self, msg: mavlink2.MAVLink_message, msg_type: str, own: int | None, wall_s: float) -> str | None:
        if msg_type.startswith("UNKNOWN"):
            return "unknown"
        if not _finite(msg):
            return "non_finite"
        system, component = msg.get_srcSystem(), msg.get_srcComponent()
        if msg_type == "HEARTBEAT" and msg.type not in _NOT_A_VEHICLE and msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID:
            if component == _AUTOPILOT or msg.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA:
                identity = (int(msg.type), int(msg.autopilot))
                first = self._vehicles.setdefault(system, identity)  # the first autopilot heard with this id is the vehicle
                if identity != first:
                    return "conflict"
        if own is None or system != own:
            return None
        if component != _AUTOPILOT:
            return None
        if _implausible(msg, msg_type):
            return "implausible"
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None and msg_type != "TIMESYNC":
            last = self._last_boot_ms.get(component)
            if last is not None and boot_ms < last - 1000:
                self._jumps.append(wall_s)
            self._last_boot_ms[component] = boot_ms
            while self._jumps and self._jumps[0] < wall_s - self._clock_window_s:
                self._jumps.popleft()
            if len(self._jumps) >= self._clock_jumps:
                self.clock_conflicts += 1
                self._jumps.clear()
        return None

    def due_report(self, name: str, wall_s: float) -> str | None:
        """A line for the link to report if something new was dropped (or the clock conflicts) since
        the last one and ``report_period_s`` has passed; None otherwise."""
        if wall_s < self._next_report_s:
            return None
        new = self.counts - self._reported
        clock = self.clock_conflicts > self._clock_reported and wall_s - self._clock_reported_s > 60.0
        if not new and not clock:
            return None
        self._next_report_s = wall_s + self._report_period_s
        self._reported = Counter(self.counts)
        parts = []
        if new:
            what = ", ".join(f"{reason} {count}" for reason, count in sorted(new.items()))
            parts.append(f"{name}: dropped {sum(new.values())} inbound message(s) ({what}); {self.dropped} in all")
        if clock:
            self._clock_reported_s, self._clock_reported = wall_s, self.clock_conflicts
            parts.append(f"{name}: the vehicle's clock keeps jumping back and forth: a second sender claims its system id "
                         "(use MAVLink2 signing, --signing-key)")
        return "; ".join(parts)
