"""One vehicle's MAVLink link as the differential harness's ground station sees it.

``ProbeLink`` connects as a GCS (system 255, component 190), reads in its own thread and
records everything a step may ask about on the **vehicle's clock** (the latest
``time_boot_ms`` seen): mode and arming (HEARTBEAT), every STATUSTEXT and COMMAND_ACK,
arrival times per message type (for rates), PARAM_VALUE, MISSION_* replies, and the
simulator's ground truth (SIM_STATE) in the plan frame (NED metres from ``origin``, coralguide.geodesy).
A second thread keeps the firmware's failsafes quiet: a GCS heartbeat (and, while
``pilot`` is set, pilot input) every 0.1 s of the vehicle's clock at the link's nominal
speed-up, unless a step silences it. Waits are bounded in wall time and judged in vehicle
time (``wait_vehicle_s``, ``wait_for``).
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from pymavlink import mavutil

from coralguide.geodesy import GeoPoint, geodetic_to_plan_exact, plan_to_geodetic_exact

GCS_SYSID = 255
GCS_COMPID = 190
KEEPALIVE_PERIOD_S = 0.1  # of the vehicle's clock
RC_IGNORE = 65535
MAV_COMP_ID_AUTOPILOT1 = 1
NEUTRAL_SUB_PILOT = (0, 0, 500, 0)  # MANUAL_CONTROL x, y, z (500 = neutral throttle), r
EKF_POS_HORIZ_ABS = 16  # EKF_STATUS_FLAGS
EKF_CONST_POS_MODE = 128


class LinkTimeout(AssertionError):
    """A wait that did not end within its wall-clock bound: what it waited for and what was seen."""


@dataclass(frozen=True)
class Text:
    """A STATUSTEXT: vehicle time (s) it arrived at, severity, text."""

    time_s: float
    severity: int
    text: str


@dataclass(frozen=True)
class Ack:
    """A COMMAND_ACK: vehicle time, command, result."""

    time_s: float
    command: int
    result: int


@dataclass
class _Record:
    texts: list[Text] = field(default_factory=list)
    acks: list[Ack] = field(default_factory=list)
    arrivals: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    params: dict[str, list[tuple[float, float, int]]] = field(default_factory=lambda: defaultdict(list))
    truth: list[tuple[float, np.ndarray, float]] = field(default_factory=list)  # (time, NED, yaw)
    modes: list[tuple[float, int, bool]] = field(default_factory=list)  # (time, custom_mode, armed) changes
    mission: list[tuple[float, Any]] = field(default_factory=list)  # MISSION_REQUEST(_INT) / ITEM_INT / COUNT / ACK
    latest: dict[str, Any] = field(default_factory=dict)


class ProbeLink:
    """A ground station's link to the vehicle with system id ``sysid`` at ``url``.

    ``speedup``: the simulator's nominal speed-up, only to pace the keepalive thread in
    wall time; ``sub``: True for ArduSub (pilot input is MANUAL_CONTROL), False for ArduRover.
    """

    MISSION_TYPES = ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ITEM_INT", "MISSION_COUNT", "MISSION_ACK")

    def __init__(self, url: str, sysid: int, origin: tuple[float, float, float], *, sub: bool,
                 speedup: float, connect_timeout_s: float = 60.0) -> None:
        self.url = url
        self.sysid = sysid
        self.origin = origin
        self.sub = sub
        self.speedup = max(speedup, 1.0)
        self.connect_timeout_s = connect_timeout_s
        self.heartbeat = True  # send GCS heartbeats
        self.resume_after_silence: tuple[bool, Any] | None = None  # (heartbeat, pilot) for the next step
        self.pilot: tuple[int, int, int, int] | dict[int, int] | None = NEUTRAL_SUB_PILOT if sub else None
        self.time_s = -1.0
        self.mode: int | None = None
        self.armed = False
        self.mav_type: int | None = None
        self.autopilot: int | None = None
        self.rec = _Record()
        self._lock = threading.RLock()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._connected = threading.Event()
        self.conn: Any = None
        self._threads: list[threading.Thread] = []
        self.reader_errors: list[str] = []
        self.keepalive_times: list[float] = []  # vehicle times of the heartbeats sent
        self._last_keepalive_s = -1.0
        self.keepalive_walls: list[float] = []  # wall-clock times of the same heartbeats
        self.step_wall_start_s = time.monotonic()  # set by diff_steps.play
        self.ekf_position_since_s: float | None = None  # since when EKF_STATUS_REPORT says it has a position
        self._sync_ts1 = -1
        self._sync_reply_s: float | None = None

    # ------------------------------------------------------------------ life cycle

    def open(self) -> None:
        """Connect and start the reader and keepalive threads."""
        self._stop.clear()
        self.conn = self._connect()
        self._connected.set()
        self._threads = [threading.Thread(target=self._read_loop, daemon=True, name=f"probe-read-{self.sysid}"),
                         threading.Thread(target=self._keepalive_loop, daemon=True, name=f"probe-keep-{self.sysid}")]
        for thread in self._threads:
            thread.start()

    def _connect(self) -> Any:
        deadline = time.monotonic() + self.connect_timeout_s
        last: Exception | None = None
        while time.monotonic() < deadline:
            try:
                return mavutil.mavlink_connection(self.url, source_system=GCS_SYSID, source_component=GCS_COMPID,
                                                  autoreconnect=False, dialect="ardupilotmega")
            except OSError as exc:  # the simulator not listening yet, or just closed
                last = exc
                time.sleep(0.2)
        raise LinkTimeout(f"could not connect to {self.url} within {self.connect_timeout_s:g} s: {last!r}")

    def close(self) -> None:
        """Stop both threads and close the connection (idempotent)."""
        self._stop.set()
        self._connected.clear()
        for thread in self._threads:
            thread.join(timeout=5.0)
        self._threads = []
        if self.conn is not None:
            try:
                self.conn.close()
            except OSError:
                pass
            self.conn = None

    def reconnect(self) -> None:
        """Close and connect again (the vehicle's clock and records carry on)."""
        self.close()
        self.open()

    # ------------------------------------------------------------------ receiving

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError) as exc:  # socket closed under us
                if not self._stop.is_set():
                    self.reader_errors.append(repr(exc))
                    time.sleep(0.05)
                continue
            if msg is not None:
                try:
                    self._take(msg)
                except Exception as exc:  # noqa: BLE001 - a record must not kill the reader
                    self.reader_errors.append(f"{msg.get_type()}: {exc!r}")
                # the reader keeps the vehicle's clock: it also sends a keepalive that is due by
                # that clock, should the keepalive thread be held up
                if self._last_keepalive_s >= 0 and self.time_s - self._last_keepalive_s >= 2 * KEEPALIVE_PERIOD_S:
                    try:
                        self._keepalive()
                    except (OSError, LinkTimeout):
                        pass

    def _take(self, msg: Any) -> None:
        if msg.get_srcSystem() != self.sysid:
            return
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        with self._lock:
            boot_ms = getattr(msg, "time_boot_ms", None)
            if boot_ms is not None and msg.get_srcComponent() == MAV_COMP_ID_AUTOPILOT1:
                self.time_s = max(self.time_s, boot_ms / 1000.0)
            now = self.time_s
            rec = self.rec
            rec.arrivals[kind].append(now)
            rec.latest[kind] = msg
            if kind == "HEARTBEAT":
                if msg.get_srcComponent() != MAV_COMP_ID_AUTOPILOT1:
                    return
                armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if (msg.custom_mode, armed) != (self.mode, self.armed):
                    rec.modes.append((now, msg.custom_mode, armed))
                self.mode, self.armed = msg.custom_mode, armed
                self.mav_type, self.autopilot = msg.type, msg.autopilot
            elif kind == "STATUSTEXT":
                rec.texts.append(Text(now, msg.severity, msg.text))
            elif kind == "COMMAND_ACK":
                rec.acks.append(Ack(now, msg.command, msg.result))
            elif kind == "PARAM_VALUE":
                rec.params[msg.param_id].append((now, float(msg.param_value), int(msg.param_type)))
            elif kind in self.MISSION_TYPES:
                rec.mission.append((now, msg))
            elif kind == "EKF_STATUS_REPORT":
                has_position = msg.flags & EKF_POS_HORIZ_ABS and not msg.flags & EKF_CONST_POS_MODE
                if has_position and self.ekf_position_since_s is None:
                    self.ekf_position_since_s = now
                elif not has_position:
                    self.ekf_position_since_s = None
            elif kind == "TIMESYNC" and msg.tc1 != 0 and msg.ts1 == self._sync_ts1:
                self._sync_reply_s = msg.tc1 * 1e-9
                self.time_s = max(self.time_s, self._sync_reply_s)
            elif kind == "SIM_STATE":
                lat = msg.lat_int * 1e-7 if getattr(msg, "lat_int", 0) else msg.lat
                lon = msg.lon_int * 1e-7 if getattr(msg, "lon_int", 0) else msg.lon
                if lat or lon:
                    rec.truth.append((now, self.to_plan(lat, lon, msg.alt), float(msg.yaw)))

    # ------------------------------------------------------------------ geodesy

    def to_plan(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """Plan-frame NED metres of a geodetic point (altitude metres AMSL)."""
        return geodetic_to_plan_exact(lat_deg, lon_deg, alt_m, GeoPoint(*self.origin))[0]

    def to_geodetic(self, ned: np.ndarray) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) of a plan-frame NED point."""
        lat, lon, alt = plan_to_geodetic_exact(ned, GeoPoint(*self.origin))
        return float(lat[0]), float(lon[0]), float(alt[0])

    # ------------------------------------------------------------------ sending

    def send(self, build: Callable[[Any], None]) -> None:
        """``build(conn.mav)`` under the send lock (the keepalive thread sends too)."""
        with self._send_lock:
            if self.conn is None:
                raise LinkTimeout(f"system {self.sysid}: not connected")
            build(self.conn.mav)

    def command(self, command: int, *params: float) -> None:
        """COMMAND_LONG to the autopilot (missing params are 0)."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.send(lambda mav: mav.command_long_send(self.sysid, MAV_COMP_ID_AUTOPILOT1, command, 0, *p))

    def _keepalive(self) -> None:
        pilot = self.pilot

        def build(mav: Any) -> None:
            if self.heartbeat:
                mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if isinstance(pilot, tuple):
                mav.manual_control_send(self.sysid, *pilot, 0)
            elif isinstance(pilot, dict):
                mav.rc_channels_override_send(self.sysid, MAV_COMP_ID_AUTOPILOT1,
                                              *[pilot.get(ch, RC_IGNORE) for ch in range(1, 9)])

        self.send(build)
        self._last_keepalive_s = self.time_s
        if self.heartbeat:
            self.keepalive_times.append(self.time_s)
            self.keepalive_walls.append(time.monotonic())

    def keepalive_gap_s(self, t0_s: float, t1_s: float, wall0_s: float, wall1_s: float) -> float:
        """The longest stretch without a heartbeat from us during a step (vehicle seconds
        ``t0..t1``, wall seconds ``wall0..wall1``), in vehicle seconds: the longest wall-clock
        gap between our heartbeats times the speed the vehicle ran at meanwhile (the vehicle's
        clock as we see it stands still while this process waits for a core, so gaps in it
        alone would hide exactly that). The firmware's GCS and pilot failsafes act after 3-15 s."""
        walls = [w for w in self.keepalive_walls[-20000:] if wall0_s <= w <= wall1_s]
        edges = [wall0_s, *walls, wall1_s]
        gap_wall = max(b - a for a, b in zip(edges, edges[1:]))
        speed = (t1_s - t0_s) / max(wall1_s - wall0_s, 1e-3)
        return gap_wall * max(speed, 0.0)

    def _keepalive_loop(self) -> None:
        period_wall_s = KEEPALIVE_PERIOD_S / self.speedup
        while not self._stop.wait(period_wall_s):
            if not self._connected.is_set():
                continue
            try:
                self._keepalive()
            except (OSError, LinkTimeout):
                pass

    # ------------------------------------------------------------------ waiting

    def wait_for(self, what: str, probe: Callable[[], Any], timeout_s: float, poll_s: float = 0.01) -> Any:
        """Poll ``probe`` until it returns something not None/False; LinkTimeout after ``timeout_s`` wall."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                value = probe()
            if value is not None and value is not False:
                return value
            if time.monotonic() > deadline:
                raise LinkTimeout(
                    f"system {self.sysid}: {what} not seen within {timeout_s:g} s wall (vehicle time "
                    f"{self.time_s:.1f} s, mode {self.mode}, armed {self.armed}); "
                    f"last texts {[t.text for t in self.rec.texts[-4:]]}; reader errors {self.reader_errors[-2:]}"
                )
            time.sleep(poll_s)

    def sync(self, timeout_s: float) -> float:
        """Bring our view of the vehicle's clock up to date: a TIMESYNC request, answered in
        order after everything the vehicle sent before it, carries the vehicle's time when it
        was handled (this process may have fallen behind in reading; a step must not act on
        a stale clock). Returns that time."""
        with self._lock:
            self._sync_ts1 = (self._sync_ts1 + 7919) % (1 << 62) if self._sync_ts1 > 0 else time.monotonic_ns()
            self._sync_reply_s = None
            ts1 = self._sync_ts1
        self.send(lambda mav: mav.timesync_send(0, ts1))
        return self.wait_for("our TIMESYNC answered", lambda: self._sync_reply_s, timeout_s)

    def wait_vehicle_s(self, duration_s: float, timeout_s: float) -> float:
        """Wait until the vehicle's clock has advanced ``duration_s``; returns the time reached."""
        start = self.wait_for("the vehicle's clock", lambda: self.time_s if self.time_s >= 0 else None, timeout_s)
        end = start + duration_s
        return self.wait_for(f"vehicle time {end:.1f} s", lambda: self.time_s if self.time_s >= end else None,
                             timeout_s + duration_s / self.speedup * 4.0)

    # ------------------------------------------------------------------ reading records

    def texts_between(self, t0_s: float, t1_s: float) -> list[Text]:
        with self._lock:
            return [t for t in self.rec.texts if t0_s <= t.time_s <= t1_s]

    def acks_since(self, t0_s: float, command: int) -> list[Ack]:
        with self._lock:
            return [a for a in self.rec.acks if a.time_s >= t0_s and a.command == command]

    def count_between(self, kind: str, t0_s: float, t1_s: float) -> int:
        with self._lock:
            times = self.rec.arrivals.get(kind, [])
            return bisect.bisect_right(times, t1_s) - bisect.bisect_left(times, t0_s)

    def kinds_between(self, t0_s: float, t1_s: float) -> dict[str, int]:
        with self._lock:
            kinds = list(self.rec.arrivals)
        return {k: n for k in kinds if (n := self.count_between(k, t0_s, t1_s)) > 0}

    def truth_at(self, t_s: float) -> tuple[np.ndarray, float] | None:
        """The SIM_STATE truth (plan NED, yaw rad) nearest to vehicle time ``t_s`` (None if none)."""
        with self._lock:
            truth = self.rec.truth
            if not truth:
                return None
            times = [r[0] for r in truth[-4000:]]
            base = len(truth) - len(times)
            i = bisect.bisect_left(times, t_s)
            candidates = [j for j in (i - 1, i) if 0 <= j < len(times)]
            j = min(candidates, key=lambda k: abs(times[k] - t_s))
            _, ned, yaw = truth[base + j]
            return ned.copy(), yaw

    def latest_truth(self) -> tuple[np.ndarray, float] | None:
        with self._lock:
            if not self.rec.truth:
                return None
            _, ned, yaw = self.rec.truth[-1]
            return ned.copy(), yaw

    def state(self) -> tuple[int | None, bool]:
        with self._lock:
            return self.mode, self.armed


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` in (-pi, pi]."""
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))
