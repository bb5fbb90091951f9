"""A small ground station that flies a plan on both vehicles and judges them by SIM_STATE truth.

Not the project's executor (that is being written in ``mission/``): just enough of one to
fly a plan honestly against any simulator that speaks ArduSub / ArduRover MAVLink (the
built-in one, or real SITL with either physics), with pymavlink only:

1. per vehicle, a heartbeat (and for the ROV neutral pilot input) every 0.1 s of the
   vehicle's own clock, so that the firmware's GCS and pilot-input failsafes stay quiet at
   any speed-up; the ROV is given the plan's origin as its EKF origin (it has no GPS);
2. GUIDED requested until accepted, then arming requested until armed, each bounded;
3. the approach: from where the vehicle says it is (GLOBAL_POSITION_INT) to the plan's
   start along a straight line at ``approach_speed_m_s``, streamed as position + velocity;
   a ROV booted on the surface dives to its start here;
4. once both are within ``start_tolerance_m`` of their starts (by their own reports), the
   plan is streamed at 10 Hz of each vehicle's clock, position + velocity
   (SET_POSITION_TARGET_GLOBAL_INT, relative-altitude frame, the ROV's altitude taken
   against its HOME_POSITION), then the goal is held for ``settle_s``.

Judging uses only SIM_STATE (msg 108, the simulator's ground truth), turned into the plan
frame with pymap3d and the plan's origin. Every wait is bounded in wall time.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pymap3d
from pymavlink import mavutil

GCS_SYSID = 255
GCS_COMPID = 190
SUB_GUIDED = 4
ROVER_GUIDED = 15
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
POS_VEL_MASK = 0x0DC0  # position and velocity; ignore acceleration, yaw, yaw rate
MSG_SIM_STATE = 108
MSG_HOME_POSITION = 242
SETPOINT_PERIOD_S = 0.1  # of the vehicle's clock
RETRY_PERIOD_S = 2.0  # of the vehicle's clock, for mode and arming requests
GUIDED_HOLD_S = 3.0  # of the vehicle's clock: GUIDED counts once it has lasted this long
STREAMS_HZ = {MSG_SIM_STATE: 25.0, 30: 25.0, 33: 10.0}  # SIM_STATE, ATTITUDE, GLOBAL_POSITION_INT


class FlightError(AssertionError):
    """A flight that could not be flown: which vehicle, which phase, what was seen."""


@dataclass(frozen=True)
class PlanTrack:
    """One vehicle's timed plan: ``t_s`` (n,), ``position_ned`` and ``velocity_ned`` (n, 3),
    plan frame (NED metres from ``origin`` = (lat_deg, lon_deg, alt_m))."""

    t_s: np.ndarray
    position_ned: np.ndarray
    velocity_ned: np.ndarray
    origin: tuple[float, float, float]

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at plan time ``t_s`` (held at the ends)."""
        t = min(max(t_s, float(self.t_s[0])), self.duration_s)
        pos = np.array([np.interp(t, self.t_s, self.position_ned[:, k]) for k in range(3)])
        vel = np.array([np.interp(t, self.t_s, self.velocity_ned[:, k]) for k in range(3)])
        if t_s >= self.duration_s:
            vel = np.zeros(3)
        return pos, vel


@dataclass
class VehicleFlight:
    """What one vehicle did: the judged samples (plan time, truth and plan positions) and
    the times each phase ended (the vehicle's clock, s since boot)."""

    name: str
    t_s: list[float] = field(default_factory=list)
    truth_ned: list[np.ndarray] = field(default_factory=list)
    plan_ned: list[np.ndarray] = field(default_factory=list)
    phase_end_s: dict[str, float] = field(default_factory=dict)
    events: list[tuple[float, str]] = field(default_factory=list)  # (vehicle time, mode/arming change or STATUSTEXT)
    # (vehicle time, position the autopilot reports in GLOBAL_POSITION_INT, truth from the latest
    # SIM_STATE), both plan frame, for every report from the first with a position to the end
    reported_vs_truth: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    end_truth_ned: np.ndarray | None = None
    goal_ned: np.ndarray | None = None

    def mean_abs_deviation_ned_m(self) -> np.ndarray:
        """Mean of |truth - plan| per axis (N, E, D) over the plan's duration."""
        if not self.t_s:
            raise FlightError(f"{self.name}: no SIM_STATE sample was judged during the plan")
        return np.mean(np.abs(np.array(self.truth_ned) - np.array(self.plan_ned)), axis=0)

    def end_distance_m(self) -> float:
        """Distance from the truth at the end of the settle to the plan's goal."""
        assert self.end_truth_ned is not None and self.goal_ned is not None
        return float(np.linalg.norm(self.end_truth_ned - self.goal_ned))


class _Vehicle:
    """One vehicle's link and phases, run on its own thread."""

    def __init__(self, name: str, url: str, sysid: int, track: PlanTrack, flier: "PlanFlier") -> None:
        self.name = name
        self.is_sub = name == "auv"
        self.sysid = sysid
        self.track = track
        self.flier = flier
        self.flight = VehicleFlight(name, goal_ned=track.position_ned[-1].copy())
        self.conn = mavutil.mavlink_connection(url, source_system=GCS_SYSID, source_component=GCS_COMPID,
                                               autoreconnect=False)
        self.time_s = -1.0  # the vehicle's clock: latest time_boot_ms seen
        self.mode: int | None = None
        self.armed = False
        self.home_alt_m: float | None = None
        self.reported_ned: np.ndarray | None = None  # from GLOBAL_POSITION_INT
        self.truth_ned: np.ndarray | None = None
        self.ready = threading.Event()  # at the start, waiting for the other vehicle
        self.error: BaseException | None = None
        self.phase = "connect"
        self.last_texts: list[str] = []

    # ------------------------------------------------------------------ geodesy

    def _to_plan(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        lat0, lon0, alt0 = self.track.origin
        return np.array(pymap3d.geodetic2ned(lat_deg, lon_deg, alt_m, lat0, lon0, alt0), dtype=float)

    def _to_geodetic(self, ned: np.ndarray) -> tuple[float, float, float]:
        lat0, lon0, alt0 = self.track.origin
        lat, lon, alt = pymap3d.ned2geodetic(float(ned[0]), float(ned[1]), float(ned[2]), lat0, lon0, alt0)
        return float(lat), float(lon), float(alt)

    # ------------------------------------------------------------------ link

    def _pump(self, timeout_s: float = 0.02) -> None:
        """Read everything waiting; update clock, mode, position, truth, home."""
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        while msg is not None:
            self._take(msg)
            msg = self.conn.recv_match(blocking=False)

    def _take(self, msg) -> None:  # type: ignore[no-untyped-def]
        kind = msg.get_type()
        if msg.get_srcSystem() != self.sysid:
            return
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            self.time_s = max(self.time_s, boot_ms / 1000.0)
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if (msg.custom_mode, armed) != (self.mode, self.armed):
                self.flight.events.append((self.time_s, f"mode {msg.custom_mode}, {'armed' if armed else 'disarmed'}"))
            self.mode, self.armed = msg.custom_mode, armed
        elif kind == "GLOBAL_POSITION_INT" and (msg.lat or msg.lon):
            self.reported_ned = self._to_plan(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt / 1000.0)
            if self.truth_ned is not None:
                self.flight.reported_vs_truth.append((self.time_s, self.reported_ned, self.truth_ned.copy()))
        elif kind == "HOME_POSITION":
            self.home_alt_m = msg.altitude / 1000.0
        elif kind == "STATUSTEXT":
            self.last_texts = (self.last_texts + [msg.text])[-5:]
            self.flight.events.append((self.time_s, msg.text))
        elif kind == "SIM_STATE":
            lat = msg.lat_int * 1e-7 if getattr(msg, "lat_int", 0) else msg.lat
            lon = msg.lon_int * 1e-7 if getattr(msg, "lon_int", 0) else msg.lon
            self.truth_ned = self._to_plan(lat, lon, msg.alt)
            self.flier._judge(self)

    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, 1, command, 0, *p)

    def _keepalive(self) -> None:
        self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if self.is_sub:
            self.conn.mav.manual_control_send(self.sysid, 0, 0, 500, 0, 0)

    def _send_target(self, ned: np.ndarray, vel: np.ndarray) -> None:
        lat, lon, alt = self._to_geodetic(ned)
        rel_alt = alt - self.home_alt_m if (self.is_sub and self.home_alt_m is not None) else 0.0
        vd = float(vel[2]) if self.is_sub else 0.0
        self.conn.mav.set_position_target_global_int_send(
            0, self.sysid, 1, FRAME_GLOBAL_RELATIVE_ALT_INT, POS_VEL_MASK,
            int(round(lat * 1e7)), int(round(lon * 1e7)), rel_alt, float(vel[0]), float(vel[1]), vd,
            0.0, 0.0, 0.0, 0.0, 0.0,
        )

    # ------------------------------------------------------------------ phases

    def _held(self, condition, for_s: float):  # type: ignore[no-untyped-def]
        """A probe true once ``condition()`` has held for ``for_s`` of vehicle time."""
        since: list[float] = []

        def probe() -> bool:
            if not condition():
                since.clear()
                return False
            if not since:
                since.append(self.time_s)
            return self.time_s - since[0] >= for_s

        return probe

    def _until(self, phase: str, done, every_s: float, action, timeout_s: float) -> None:  # type: ignore[no-untyped-def]
        """Repeat: pump, keep alive each 0.1 s of vehicle time, ``action`` each ``every_s``
        of vehicle time, until ``done()``; FlightError after ``timeout_s`` of wall time."""
        self.phase = phase
        deadline = time.monotonic() + timeout_s
        last_keep, last_action = -1e9, -1e9
        while not done():
            if self.flier.stop.is_set():
                raise FlightError(f"{self.name}: stopped in phase {phase} (the other vehicle failed)")
            if time.monotonic() > deadline:
                raise FlightError(
                    f"{self.name}: phase {phase} not done within {timeout_s:g} s wall (vehicle time "
                    f"{self.time_s:.1f} s, mode {self.mode}, armed {self.armed}); last texts {self.last_texts}"
                )
            self._pump()
            if self.flying and (self.mode != self.guided_mode or not self.armed):
                raise FlightError(f"{self.name}: left GUIDED or disarmed in phase {phase} (mode {self.mode}, "
                                  f"armed {self.armed}); last texts {self.last_texts}")
            if self.time_s < 0:
                continue
            if self.time_s - last_keep >= SETPOINT_PERIOD_S:
                last_keep = self.time_s
                self._keepalive()
                if action is not None and self.time_s - last_action >= every_s:
                    last_action = self.time_s
                    action()
        self.flight.phase_end_s[phase] = self.time_s

    def run(self) -> None:
        try:
            self._fly()
        except BaseException as err:  # reported by PlanFlier.fly
            self.error = err
            self.flier.stop.set()
        finally:
            self.ready.set()

    def _fly(self) -> None:
        f = self.flier
        self._until("heartbeat", lambda: self.mode is not None and self.time_s >= 0, 1.0, None, f.connect_timeout_s)
        for msg_id, hz in STREAMS_HZ.items():
            self._command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
        if self.is_sub:
            lat0, lon0, alt0 = self.track.origin
            self.conn.mav.set_gps_global_origin_send(self.sysid, int(round(lat0 * 1e7)), int(round(lon0 * 1e7)),
                                                     int(round(alt0 * 1000)))
        guided = self.guided_mode = SUB_GUIDED if self.is_sub else ROVER_GUIDED
        held = self._held(lambda: self.mode == guided, GUIDED_HOLD_S)  # ArduRover takes GUIDED and drops it again
        self._until("guided", held, RETRY_PERIOD_S,
                    lambda: self._command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, guided), f.boot_timeout_s)
        self._until("arm", lambda: self.armed, RETRY_PERIOD_S,
                    lambda: self._command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1), f.arm_timeout_s)
        self.flying = True  # from now on, leaving GUIDED or disarming fails the flight
        if self.is_sub:
            self._until("home", lambda: self.home_alt_m is not None, 1.0,
                        lambda: self._command(mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, MSG_HOME_POSITION), 30.0)
        self._until("position", lambda: self.reported_ned is not None, 1.0, None, 30.0)
        self._approach()
        self.ready.set()
        self._until("wait_other", f.go.is_set, 1.0, self._hold_start, f.approach_timeout_s)
        self._stream_plan()

    def _hold_start(self) -> None:
        pos, _ = self.track.at(0.0)
        self._send_target(pos, np.zeros(3))

    def _approach(self) -> None:
        """Straight line from the reported position to the start, then hold until within tolerance."""
        assert self.reported_ned is not None
        start_pos, _ = self.track.at(0.0)
        begin = self.reported_ned.copy()
        gap = start_pos - begin
        length = float(np.linalg.norm(gap))
        speed = self.flier.approach_speed_m_s
        t0 = self.time_s
        duration = length / speed

        def target() -> None:
            s = min(max(self.time_s - t0, 0.0), duration)
            unit = gap / length if length > 1e-6 else np.zeros(3)
            moving = s < duration
            self._send_target(begin + unit * speed * s, unit * speed if moving else np.zeros(3))

        def arrived() -> bool:
            if self.time_s - t0 < duration or self.reported_ned is None:
                return False
            return float(np.linalg.norm(self.reported_ned - start_pos)) <= self.flier.start_tolerance_m[self.name]

        self._until("approach", arrived, SETPOINT_PERIOD_S, target, self.flier.approach_timeout_s)

    def _stream_plan(self) -> None:
        track = self.track
        self.plan_t0_s = self.time_s
        self.judging = True

        def target() -> None:
            pos, vel = track.at(self.time_s - self.plan_t0_s)
            self._send_target(pos, vel)

        end = track.duration_s + self.flier.settle_s
        wall = (end / max(self.flier.min_speedup, 1e-3)) + 60.0
        self._until("plan", lambda: self.time_s - self.plan_t0_s >= track.duration_s, SETPOINT_PERIOD_S, target, wall)
        self.judging = False
        self._until("settle", lambda: self.time_s - self.plan_t0_s >= end, SETPOINT_PERIOD_S, target, wall)
        self.flight.end_truth_ned = None if self.truth_ned is None else self.truth_ned.copy()

    judging = False
    flying = False
    guided_mode = -1
    plan_t0_s = 0.0

    def close(self) -> None:
        self.conn.close()


class PlanFlier:
    """Fly ``tracks`` (vehicle name "asv"/"auv" -> PlanTrack) on the vehicles at ``urls``
    (system ids ``sysids``), both at once, with the phases in the module docstring.

    ``min_speedup`` only sizes the wall-clock bound of the plan phase (the simulator's
    slowest expected speed-up, in simulated seconds per wall second).
    """

    def __init__(self, urls: dict[str, str], tracks: dict[str, PlanTrack], *, sysids: dict[str, int] | None = None,
                 approach_speed_m_s: float = 0.3, start_tolerance_m: dict[str, float] | None = None, settle_s: float = 5.0,
                 connect_timeout_s: float = 30.0, boot_timeout_s: float = 120.0, arm_timeout_s: float = 60.0,
                 approach_timeout_s: float = 120.0, min_speedup: float = 1.0) -> None:
        self.sysids = sysids or {"auv": 1, "asv": 2}
        self.approach_speed_m_s = approach_speed_m_s
        # the boat's own report is a GPS fix (decimetres of noise on the built-in simulator)
        self.start_tolerance_m = start_tolerance_m or {"auv": 0.3, "asv": 1.0}
        self.settle_s = settle_s
        self.connect_timeout_s = connect_timeout_s
        self.boot_timeout_s = boot_timeout_s
        self.arm_timeout_s = arm_timeout_s
        self.approach_timeout_s = approach_timeout_s
        self.min_speedup = min_speedup
        self.go = threading.Event()
        self.stop = threading.Event()
        self._lock = threading.Lock()
        self.vehicles = {name: _Vehicle(name, urls[name], self.sysids[name], tracks[name], self) for name in tracks}

    def _judge(self, vehicle: _Vehicle) -> None:
        if not vehicle.judging or vehicle.truth_ned is None:
            return
        t = vehicle.time_s - vehicle.plan_t0_s
        if 0.0 <= t <= vehicle.track.duration_s:
            pos, _ = vehicle.track.at(t)
            vehicle.flight.t_s.append(t)
            vehicle.flight.truth_ned.append(vehicle.truth_ned.copy())
            vehicle.flight.plan_ned.append(pos)

    def fly(self, timeout_s: float = 600.0) -> dict[str, VehicleFlight]:
        """Fly; the flights by vehicle, or FlightError naming the vehicle and the phase."""
        threads = [threading.Thread(target=v.run, name=f"flier-{v.name}", daemon=True) for v in self.vehicles.values()]
        try:
            for thread in threads:
                thread.start()
            deadline = time.monotonic() + timeout_s
            while not all(v.ready.is_set() for v in self.vehicles.values()):
                if time.monotonic() > deadline:
                    self.stop.set()
                    break
                time.sleep(0.05)
            self.go.set()
            for thread in threads:
                thread.join(max(1.0, deadline - time.monotonic()))
            if any(thread.is_alive() for thread in threads):
                self.stop.set()
                for thread in threads:
                    thread.join(5.0)
            errors = [v.error for v in self.vehicles.values() if v.error is not None]
            if errors:
                raise FlightError("; ".join(str(e) for e in errors))
            stuck = [v.name + " in " + v.phase for v in self.vehicles.values() if v.flight.end_truth_ned is None]
            if stuck:
                raise FlightError(f"not finished within {timeout_s:g} s wall: {', '.join(stuck)}")
            return {name: v.flight for name, v in self.vehicles.items()}
        finally:
            self.stop.set()
            for v in self.vehicles.values():
                v.close()


def tracks_from_plan(plan, vehicles: Sequence[str] = ("asv", "auv")) -> dict[str, PlanTrack]:  # type: ignore[no-untyped-def]
    """PlanTracks from a ``coralguide.planfile.PlanData``."""
    o = plan.origin
    origin = (float(o["lat_deg"]), float(o["lon_deg"]), float(o["alt_m"]))
    return {v: PlanTrack(np.asarray(plan.t_s, float), np.asarray(plan.position[v], float),
                         np.asarray(plan.velocity[v], float), origin) for v in vehicles}
