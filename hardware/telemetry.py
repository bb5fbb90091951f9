"""Telemetry decoded into typed, frame-tagged snapshots of one vehicle (``VehicleState``).

``TelemetryDecoder`` subscribes to a link and keeps the latest of each message it
understands, on the link's thread; ``snapshot()`` gives a frozen ``VehicleState`` at any
time from any thread. Positions in the state are in the **plan frame** (NED metres from
the plan's origin) once the decoder knows how to map them: LOCAL_POSITION_NED through the
vehicle's ``FrameMap`` (``position_source="local"``, the ROV) or GLOBAL_POSITION_INT
through geodesy (``"global"``, the boat). The vehicle's own clock (``time_boot_ms`` and
SYSTEM_TIME) is kept beside the wall-clock receive time of every part.

SIM_STATE (a simulator's ground truth) is not decoded here: the executor never steers by
it; the run log records it and the analysis uses it.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.frames import FrameMap, GeodeticLike, GeoPoint, geodetic_to_plan
from hardware.link import AUTOPILOT_COMPONENT_ID, MavlinkLink

EKF_FLAGS = {entry.name.removeprefix("EKF_"): value for value, entry in mavlink2.enums["EKF_STATUS_FLAGS"].items() if value}
EKF_POS_HORIZ_ABS = mavlink2.EKF_POS_HORIZ_ABS
EKF_PRED_POS_HORIZ_ABS = mavlink2.EKF_PRED_POS_HORIZ_ABS
EKF_CONST_POS_MODE = mavlink2.EKF_CONST_POS_MODE
EKF_UNINITIALIZED = mavlink2.EKF_UNINITIALIZED
ARMED_FLAG = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
_UNKNOWN_U16 = 65535

_TYPES = (
    "HEARTBEAT", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS", "BATTERY_STATUS",
    "GPS_RAW_INT", "EKF_STATUS_REPORT", "GPS_GLOBAL_ORIGIN", "HOME_POSITION", "SYSTEM_TIME", "VFR_HUD",
    "STATUSTEXT", "DISTANCE_SENSOR",
)


@dataclass(frozen=True)
class Ekf:
    """EKF_STATUS_REPORT: the flags and the variances as the autopilot reports them."""

    flags: int
    velocity_variance: float
    pos_horiz_variance: float
    pos_vert_variance: float
    compass_variance: float

    @property
    def has_absolute_position(self) -> bool:
        """ArduPilot's position_ok() while disarmed: an absolute horizontal position, predicted or current."""
        return bool(self.flags & (EKF_POS_HORIZ_ABS | EKF_PRED_POS_HORIZ_ABS)) and not self.flags & EKF_UNINITIALIZED

    @property
    def healthy(self) -> bool:
        """An absolute position, not in constant-position mode, variances below ArduPilot's 0.8 threshold."""
        return (
            bool(self.flags & EKF_POS_HORIZ_ABS)
            and not self.flags & (EKF_CONST_POS_MODE | EKF_UNINITIALIZED)
            and max(self.velocity_variance, self.pos_horiz_variance, self.compass_variance) < 0.8
        )

    def flag_names(self) -> list[str]:
        return [name for name, bit in EKF_FLAGS.items() if self.flags & bit]


@dataclass(frozen=True)
class VehicleState:
    """What one vehicle reports, at one moment.

    Frames: ``*_plan_ned`` in the plan frame (NED m); ``local_*`` in the vehicle's own EKF
    frame (LOCAL_POSITION_NED). Yaw radians, 0 north, clockwise positive. ``depth_m`` positive
    down from the sea surface (altitude 0 m AMSL). ``vehicle_time_s``: the vehicle's clock
    (time_boot_ms / 1000) of the newest timestamped message; ``rx_wall_s``: when it arrived.
    """

    system_id: int | None = None
    mav_type: int | None = None
    mode: int | None = None
    mode_name: str = ""
    armed: bool = False
    system_status: int | None = None
    vehicle_time_s: float | None = None
    rx_wall_s: float | None = None
    unix_time_us: int | None = None
    local_position_ned: np.ndarray | None = None
    local_velocity_ned: np.ndarray | None = None
    local_time_s: float | None = None
    global_position: GeoPoint | None = None
    global_velocity_ned: np.ndarray | None = None
    global_time_s: float | None = None
    position_plan_ned: np.ndarray | None = None
    velocity_plan_ned: np.ndarray | None = None
    position_time_s: float | None = None
    roll_rad: float | None = None
    pitch_rad: float | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    attitude_time_s: float | None = None
    depth_m: float | None = None
    altitude_above_seabed_m: float | None = None
    battery_voltage_v: float | None = None
    battery_remaining_pct: float | None = None
    battery_current_a: float | None = None
    gps_fix_type: int | None = None
    gps_satellites: int | None = None
    gps_eph_m: float | None = None  # GPS_RAW_INT.eph / 100: ArduPilot puts HDOP x 100 there (unitless); the built-in simulator, metres
    gps_h_acc_m: float | None = None  # GPS_RAW_INT.h_acc (MAVLink2 extension): the receiver's horizontal accuracy, m; None: not said
    gps_position: GeoPoint | None = None  # the receiver's own fix (GPS_RAW_INT), not the EKF's
    gps_speed_m_s: float | None = None
    gps_course_rad: float | None = None
    gps_time_s: float | None = None
    ekf: Ekf | None = None
    ekf_origin: GeoPoint | None = None
    home: GeoPoint | None = None
    sensors_unhealthy: int = 0
    frame_map: FrameMap | None = None

    @property
    def gps_accuracy_m(self) -> float | None:
        """The receiver's horizontal 1-sigma, m: its ``h_acc`` when it says, else ``eph`` read as
        metres (what the built-in simulator sends; on ArduPilot that is HDOP, a rough stand-in)."""
        return self.gps_h_acc_m if self.gps_h_acc_m is not None else self.gps_eph_m

    @property
    def has_position(self) -> bool:
        return self.position_plan_ned is not None


class TelemetryDecoder:
    """Keeps one vehicle's latest telemetry and hands out ``VehicleState`` snapshots."""

    def __init__(self, link: MavlinkLink, *, mode_names: dict[int, str], plan_origin: GeodeticLike | None = None,
                 position_source: str = "local", on_statustext: Callable[[int, str, float], None] | None = None) -> None:
        if position_source not in ("local", "global"):
            raise ValueError("position_source must be 'local' or 'global'")
        self._link = link
        self._mode_names = mode_names
        self._plan_origin = plan_origin
        self._position_source = position_source
        self._on_statustext = on_statustext
        self._frame_map: FrameMap | None = None
        self._state: dict = {}
        self._lock = threading.Lock()
        self._listeners: list[Callable[[str], None]] = []
        self._sub = link.subscribe(_TYPES, callback=self._on_message, maxlen=0)

    def close(self) -> None:
        self._link.unsubscribe(self._sub)

    def on_update(self, listener: Callable[[str], None]) -> None:
        """``listener(msg_type)`` after every message taken in (on the link's thread)."""
        self._listeners.append(listener)

    @property
    def frame_map(self) -> FrameMap | None:
        return self._frame_map

    def set_frame_map(self, frame_map: FrameMap | None) -> None:
        """How LOCAL_POSITION_NED maps to the plan frame (set by registration)."""
        with self._lock:
            self._frame_map = frame_map
            self._remap()

    def snapshot(self) -> VehicleState:
        """A frozen copy of the latest telemetry."""
        with self._lock:
            return VehicleState(system_id=self._link.system_id, frame_map=self._frame_map, **self._state)

    # ------------------------------------------------------------------ decoding

    def _vehicle_time(self, msg: mavlink2.MAVLink_message) -> float | None:
        boot_ms = getattr(msg, "time_boot_ms", None)
        return None if boot_ms is None else boot_ms / 1000.0

    def _on_message(self, msg: mavlink2.MAVLink_message, wall_s: float) -> None:
        msg_type = msg.get_type()
        if msg_type == "STATUSTEXT":
            self._statustext(msg, wall_s)
            return
        if msg.get_srcComponent() != AUTOPILOT_COMPONENT_ID:
            return  # a camera, mavlink2rest or a companion sharing the system id
        handler = getattr(self, f"_on_{msg_type.lower()}", None)
        if handler is None:
            return
        with self._lock:
            s = self._state
            t = self._vehicle_time(msg)
            if t is not None:
                s["vehicle_time_s"] = t
            s["rx_wall_s"] = wall_s
            handler(msg, s, t)
        for listener in self._listeners:
            listener(msg_type)

    def _on_heartbeat(self, msg, s: dict, _t) -> None:
        s["mav_type"] = msg.type
        s["mode"] = msg.custom_mode
        s["mode_name"] = self._mode_names.get(msg.custom_mode, f"MODE{msg.custom_mode}")
        s["armed"] = bool(msg.base_mode & ARMED_FLAG)
        s["system_status"] = msg.system_status

    def _on_local_position_ned(self, msg, s: dict, t) -> None:
        s["local_position_ned"] = np.array([msg.x, msg.y, msg.z])
        s["local_velocity_ned"] = np.array([msg.vx, msg.vy, msg.vz])
        s["local_time_s"] = t
        if self._position_source == "local":
            self._remap()

    def _on_global_position_int(self, msg, s: dict, t) -> None:
        s["global_position"] = GeoPoint.from_e7(msg.lat, msg.lon, msg.alt)
        s["global_velocity_ned"] = np.array([msg.vx, msg.vy, msg.vz]) / 100.0
        s["global_time_s"] = t
        s["depth_m"] = -msg.alt / 1000.0
        if msg.hdg != _UNKNOWN_U16 and s.get("yaw_rad") is None:
            s["yaw_rad"] = math.radians(msg.hdg / 100.0)
        if self._position_source == "global":
            self._remap()

    def _remap(self) -> None:
        """Recompute the plan-frame position from the latest local or global fix."""
        s = self._state
        if self._position_source == "local":
            local, fmap = s.get("local_position_ned"), self._frame_map
            if local is None or fmap is None:
                return
            s["position_plan_ned"] = fmap.to_plan(local)
            s["velocity_plan_ned"] = s["local_velocity_ned"]
            s["position_time_s"] = s.get("local_time_s")
        else:
            where, origin = s.get("global_position"), self._plan_origin
            if where is None or origin is None:
                return
            s["position_plan_ned"] = geodetic_to_plan(where, origin)
            s["velocity_plan_ned"] = s["global_velocity_ned"]
            s["position_time_s"] = s.get("global_time_s")

    def _on_attitude(self, msg, s: dict, t) -> None:
        s["roll_rad"], s["pitch_rad"], s["yaw_rad"] = float(msg.roll), float(msg.pitch), float(msg.yaw)
        s["yaw_rate_rad_s"] = float(msg.yawspeed)
        s["attitude_time_s"] = t

    def _on_sys_status(self, msg, s: dict, _t) -> None:
        if msg.voltage_battery not in (0, _UNKNOWN_U16):
            s["battery_voltage_v"] = msg.voltage_battery / 1000.0
        if msg.battery_remaining >= 0:
            s["battery_remaining_pct"] = float(msg.battery_remaining)
        if msg.current_battery >= 0:
            s["battery_current_a"] = msg.current_battery / 100.0
        s["sensors_unhealthy"] = int(msg.onboard_control_sensors_enabled & ~msg.onboard_control_sensors_health)

    def _on_battery_status(self, msg, s: dict, _t) -> None:
        if msg.battery_remaining >= 0:
            s["battery_remaining_pct"] = float(msg.battery_remaining)

    def _on_gps_raw_int(self, msg, s: dict, _t) -> None:
        s["gps_fix_type"] = int(msg.fix_type)
        s["gps_satellites"] = int(msg.satellites_visible)
        s["gps_eph_m"] = None if msg.eph == _UNKNOWN_U16 else msg.eph / 100.0
        h_acc = getattr(msg, "h_acc", 0) or 0  # 0: the receiver does not say (or a MAVLink1 frame without extensions)
        s["gps_h_acc_m"] = h_acc / 1000.0 if h_acc > 0 else None
        if msg.fix_type >= 2:
            s["gps_position"] = GeoPoint.from_e7(msg.lat, msg.lon, msg.alt)
            s["gps_speed_m_s"] = None if msg.vel == _UNKNOWN_U16 else msg.vel / 100.0
            s["gps_course_rad"] = None if msg.cog == _UNKNOWN_U16 else math.radians(msg.cog / 100.0)
            s["gps_time_s"] = s.get("vehicle_time_s")

    def _on_ekf_status_report(self, msg, s: dict, _t) -> None:
        s["ekf"] = Ekf(int(msg.flags), float(msg.velocity_variance), float(msg.pos_horiz_variance),
                       float(msg.pos_vert_variance), float(msg.compass_variance))

    def _on_gps_global_origin(self, msg, s: dict, _t) -> None:
        s["ekf_origin"] = GeoPoint.from_e7(msg.latitude, msg.longitude, msg.altitude)

    def _on_home_position(self, msg, s: dict, _t) -> None:
        s["home"] = GeoPoint.from_e7(msg.latitude, msg.longitude, msg.altitude)

    def _on_system_time(self, msg, s: dict, _t) -> None:
        s["unix_time_us"] = int(msg.time_unix_usec) or None

    def _on_vfr_hud(self, msg, s: dict, _t) -> None:
        if s.get("depth_m") is None:
            s["depth_m"] = -float(msg.alt)

    def _on_distance_sensor(self, msg, s: dict, _t) -> None:
        if msg.orientation == mavlink2.MAV_SENSOR_ROTATION_PITCH_270:
            s["altitude_above_seabed_m"] = msg.current_distance / 100.0

    def _statustext(self, msg, wall_s: float) -> None:
        if self._on_statustext is not None:
            text = msg.text.decode("utf-8", errors="replace") if isinstance(msg.text, bytes) else str(msg.text)
            self._on_statustext(int(msg.severity), text.rstrip("\x00"), wall_s)
