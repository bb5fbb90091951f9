"""One vehicle's MAVLink link as a small ground station sees it, for the real-SITL fidelity tests.

Reads the vehicle's clock (time_boot_ms), mode and arming, the position it reports
(GLOBAL_POSITION_INT) and the simulator's ground truth (SIM_STATE), all turned into the
plan frame (NED metres from ``origin``, coralguide.geodesy); keeps the firmware's failsafes quiet
with a heartbeat and pilot input every 0.1 s of the vehicle's clock (so at any speed-up);
and runs bounded phases (``until``). Used by ``plan_flier`` and ``manual_steps``.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from pymavlink import mavutil

from coralguide.geodesy import GeoPoint, geodetic_to_plan_exact, plan_to_geodetic_exact

GCS_SYSID = 255
GCS_COMPID = 190
MSG_SIM_STATE = 108
MSG_ATTITUDE = 30
MSG_GLOBAL_POSITION_INT = 33
MSG_HOME_POSITION = 242
KEEPALIVE_PERIOD_S = 0.1  # of the vehicle's clock
RETRY_PERIOD_S = 2.0  # of the vehicle's clock, for mode and arming requests
SUB_MODES = {"MANUAL": 19, "GUIDED": 4}
ROVER_MODES = {"MANUAL": 0, "GUIDED": 15}
RC_IGNORE = 65535  # RC_CHANNELS_OVERRIDE: leave this channel alone


class FlightError(AssertionError):
    """A flight that could not be flown: which vehicle, which phase, what was seen."""


@dataclass(frozen=True)
class Truth:
    """SIM_STATE in the plan frame: position and velocity NED, yaw (rad, 0 north, clockwise)
    and body yaw rate (rad/s, positive clockwise seen from above)."""

    position_ned: np.ndarray
    velocity_ned: np.ndarray
    yaw_rad: float
    yaw_rate_rad_s: float

    def body_velocity(self) -> tuple[float, float, float]:
        """(forward, right, down) m/s: the NED velocity turned by the yaw (roll, pitch ~ 0)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        vn, ve, vd = (float(v) for v in self.velocity_ned)
        return (c * vn + s * ve, -s * vn + c * ve, vd)


class GcsLink:
    """A ground station's link to vehicle ``name`` ("auv" = ArduSub, "asv" = ArduRover) at ``url``."""

    def __init__(self, name: str, url: str, sysid: int, origin: tuple[float, float, float],
                 stop: threading.Event | None = None) -> None:
        self.name = name
        self.is_sub = name == "auv"
        self.modes = SUB_MODES if self.is_sub else ROVER_MODES
        self.sysid = sysid
        self.origin = origin
        self.stop = stop or threading.Event()
        self.conn = mavutil.mavlink_connection(url, source_system=GCS_SYSID, source_component=GCS_COMPID,
                                               autoreconnect=False)
        self.time_s = -1.0  # the vehicle's clock: latest time_boot_ms seen
        self.mode: int | None = None
        self.armed = False
        self.home_alt_m: float | None = None
        self.reported_ned: np.ndarray | None = None
        self.reported_yaw_rad: float | None = None  # GLOBAL_POSITION_INT.hdg (None: unknown)
        self.truth: Truth | None = None
        self.events: list[tuple[float, str]] = []  # (vehicle time, mode/arming change or STATUSTEXT)
        self.last_texts: list[str] = []
        self.phase = "connect"
        self.on_truth: list[Callable[[Truth], None]] = []
        self.on_report: list[Callable[[np.ndarray], None]] = []
        # pilot input sent with every keepalive: (x, y, z, r) MANUAL_CONTROL for the sub,
        # {channel: pwm} RC_CHANNELS_OVERRIDE for the boat; None sends none
        self.pilot: tuple[int, int, int, int] | dict[int, int] | None = (0, 0, 500, 0) if self.is_sub else None
        self.must_hold: Callable[[], str | None] | None = None  # returns why the flight failed, checked each pump

    # ------------------------------------------------------------------ geodesy

    def to_plan(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        return geodetic_to_plan_exact(lat_deg, lon_deg, alt_m, GeoPoint(*self.origin))[0]

    def to_geodetic(self, ned: np.ndarray) -> tuple[float, float, float]:
        lat, lon, alt = plan_to_geodetic_exact(ned, GeoPoint(*self.origin))
        return float(lat[0]), float(lon[0]), float(alt[0])

    # ------------------------------------------------------------------ receiving

    def pump(self, timeout_s: float = 0.02) -> None:
        """Read everything waiting (waiting up to ``timeout_s`` for the first message)."""
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        while msg is not None:
            self._take(msg)
            msg = self.conn.recv_match(blocking=False)

    def _take(self, msg) -> None:  # type: ignore[no-untyped-def]
        if msg.get_srcSystem() != self.sysid:
            return
        kind = msg.get_type()
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            self.time_s = max(self.time_s, boot_ms / 1000.0)
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if (msg.custom_mode, armed) != (self.mode, self.armed):
                self.events.append((self.time_s, f"mode {msg.custom_mode}, {'armed' if armed else 'disarmed'}"))
            self.mode, self.armed = msg.custom_mode, armed
        elif kind == "GLOBAL_POSITION_INT" and (msg.lat or msg.lon):
            self.reported_ned = self.to_plan(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt / 1000.0)
            self.reported_yaw_rad = None if msg.hdg == 65535 else math.radians(msg.hdg / 100.0)
            for callback in self.on_report:
                callback(self.reported_ned)
        elif kind == "HOME_POSITION":
            self.home_alt_m = msg.altitude / 1000.0
        elif kind == "STATUSTEXT":
            self.last_texts = (self.last_texts + [msg.text])[-5:]
            self.events.append((self.time_s, msg.text))
        elif kind == "SIM_STATE":
            lat = msg.lat_int * 1e-7 if getattr(msg, "lat_int", 0) else msg.lat
            lon = msg.lon_int * 1e-7 if getattr(msg, "lon_int", 0) else msg.lon
            self.truth = Truth(self.to_plan(lat, lon, msg.alt), np.array([msg.vn, msg.ve, msg.vd], dtype=float),
                               float(msg.yaw), float(msg.zgyro))
            for callback in self.on_truth:
                callback(self.truth)

    # ------------------------------------------------------------------ sending

    def command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, 1, command, 0, *p)

    def request_streams(self, rates_hz: dict[int, float]) -> None:
        for msg_id, hz in rates_hz.items():
            self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def keepalive(self) -> None:
        """A GCS heartbeat and the current pilot input."""
        self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        pilot = self.pilot
        if isinstance(pilot, tuple):
            self.conn.mav.manual_control_send(self.sysid, *pilot, 0)
        elif isinstance(pilot, dict):
            channels = [pilot.get(ch, RC_IGNORE) for ch in range(1, 9)]
            self.conn.mav.rc_channels_override_send(self.sysid, 1, *channels)

    # ------------------------------------------------------------------ phases

    def held(self, condition: Callable[[], bool], for_s: float) -> Callable[[], bool]:
        """A probe true once ``condition()`` has held for ``for_s`` of the vehicle's clock."""
        since: list[float] = []

        def probe() -> bool:
            if not condition():
                since.clear()
                return False
            if not since:
                since.append(self.time_s)
            return self.time_s - since[0] >= for_s

        return probe

    def until(self, phase: str, done: Callable[[], bool], timeout_s: float, action: Callable[[], None] | None = None,
              every_s: float = KEEPALIVE_PERIOD_S) -> float:
        """Pump, keep alive every 0.1 s and run ``action`` every ``every_s`` of the vehicle's clock
        until ``done()``; FlightError after ``timeout_s`` of wall time, when ``stop`` is set, or
        when ``must_hold`` reports a failure. Returns the vehicle time it ended at."""
        self.phase = phase
        deadline = time.monotonic() + timeout_s
        last_keep, last_action = -1e9, -1e9
        while not done():
            if self.stop.is_set():
                raise FlightError(f"{self.name}: stopped in phase {phase} (the other vehicle failed)")
            if time.monotonic() > deadline:
                raise FlightError(
                    f"{self.name}: phase {phase} not done within {timeout_s:g} s wall (vehicle time "
                    f"{self.time_s:.1f} s, mode {self.mode}, armed {self.armed}); last texts {self.last_texts}"
                )
            self.pump()
            why = None if self.must_hold is None else self.must_hold()
            if why is not None:
                raise FlightError(f"{self.name}: {why} in phase {phase}; last texts {self.last_texts}")
            if self.time_s < 0:
                continue
            if self.time_s - last_keep >= KEEPALIVE_PERIOD_S:
                last_keep = self.time_s
                self.keepalive()
                if action is not None and self.time_s - last_action >= every_s:
                    last_action = self.time_s
                    action()
        return self.time_s

    def wait_for_clock(self, timeout_s: float) -> None:
        self.until("heartbeat", lambda: self.mode is not None and self.time_s >= 0, timeout_s)

    def set_mode(self, mode: str, timeout_s: float, hold_s: float = 3.0) -> float:
        """Request ``mode`` until it has held for ``hold_s`` (ArduRover takes GUIDED and drops it
        again while it has no position)."""
        number = self.modes[mode]
        return self.until(mode.lower(), self.held(lambda: self.mode == number, hold_s), timeout_s,
                          lambda: self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, number), RETRY_PERIOD_S)

    def arm(self, timeout_s: float) -> float:
        """Request arming until armed (ArduRover refuses while its pre-arm checks fail)."""
        return self.until("arm", lambda: self.armed, timeout_s,
                          lambda: self.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1), RETRY_PERIOD_S)

    def stay(self, mode: str) -> None:
        """From now on, leaving ``mode`` or disarming fails the flight."""
        number = self.modes[mode]
        self.must_hold = lambda: None if (self.mode == number and self.armed) else (
            f"left {mode} or disarmed (mode {self.mode}, armed {self.armed})")

    def close(self) -> None:
        self.conn.close()
