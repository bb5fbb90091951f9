"""A small ground station that flies a plan on both vehicles and judges them by SIM_STATE truth.

Not the project's executor (that is being written in ``mission/``): just enough of one to
fly a plan honestly against any simulator that speaks ArduSub / ArduRover MAVLink (the
built-in one, or real SITL with either physics), with pymavlink only:

1. per vehicle, a heartbeat (and for the ROV neutral pilot input) every 0.1 s of the
   vehicle's own clock (``gcs_link``), so that the firmware's GCS and pilot-input
   failsafes stay quiet at any speed-up; the ROV is given the plan's origin as its EKF
   origin (it has no GPS on the built-in simulator);
2. GUIDED requested until it holds, then arming requested until armed, each bounded;
   from then on leaving GUIDED or disarming fails the flight. The vehicles arm in
   ``sequence`` order (default the ROV, then the boat), each once the ones before it are at
   their starts, so that the boat sits disarmed at its start while the ROV dives instead of
   loitering around it;
3. the approach: from where the vehicle says it is (GLOBAL_POSITION_INT) to the plan's
   start along a straight line at ``approach_speed_m_s``, streamed as position + velocity
   (a ROV booted on the surface dives to its start here), until its report is within
   ``start_tolerance_m``;
4. once both are there, the plan is streamed at 10 Hz of each vehicle's clock, position +
   velocity (SET_POSITION_TARGET_GLOBAL_INT, relative-altitude frame, the ROV's altitude
   taken against its HOME_POSITION), then the goal is held for ``settle_s``.

Judging uses only SIM_STATE (msg 108, the simulator's ground truth). Every wait is bounded
in wall time.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from pymavlink import mavutil

from gcs_link import MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT, MSG_HOME_POSITION, MSG_SIM_STATE, FlightError, GcsLink, Truth

FRAME_GLOBAL_RELATIVE_ALT_INT = 6
POS_VEL_MASK = 0x0DC0  # position and velocity; ignore acceleration, yaw, yaw rate
SETPOINT_PERIOD_S = 0.1  # of the vehicle's clock
STREAMS_HZ = {MSG_SIM_STATE: 25.0, MSG_ATTITUDE: 25.0, MSG_GLOBAL_POSITION_INT: 10.0}

__all__ = ["FlightError", "PlanFlier", "PlanTrack", "Report", "SETPOINT_PERIOD_S", "VehicleFlight", "tracks_from_plan"]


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
        """Position and velocity at plan time ``t_s`` (held at the ends, velocity 0 after)."""
        t = min(max(t_s, float(self.t_s[0])), self.duration_s)
        pos = np.array([np.interp(t, self.t_s, self.position_ned[:, k]) for k in range(3)])
        vel = np.array([np.interp(t, self.t_s, self.velocity_ned[:, k]) for k in range(3)])
        return pos, (np.zeros(3) if t_s >= self.duration_s else vel)


@dataclass(frozen=True)
class Report:
    """One GLOBAL_POSITION_INT against the latest SIM_STATE: vehicle time, position (plan frame)
    and yaw (rad; None if the autopilot sent none) as reported and as they were."""

    time_s: float
    reported_ned: np.ndarray
    truth_ned: np.ndarray
    reported_yaw_rad: float | None
    truth_yaw_rad: float


@dataclass
class VehicleFlight:
    """What one vehicle did: the judged samples (plan time, truth and plan positions, plan
    frame), the vehicle time at which each phase ended, and the whole flight's record of what
    the autopilot reported against the truth."""

    name: str
    t_s: list[float] = field(default_factory=list)
    truth_ned: list[np.ndarray] = field(default_factory=list)
    plan_ned: list[np.ndarray] = field(default_factory=list)
    phase_end_s: dict[str, float] = field(default_factory=dict)
    events: list[tuple[float, str]] = field(default_factory=list)  # (vehicle time, mode/arming change or STATUSTEXT)
    # every report from the first one with a position to the end
    reported_vs_truth: list[Report] = field(default_factory=list)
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


class _Pilot:
    """One vehicle's flight, on its own thread."""

    def __init__(self, link: GcsLink, track: PlanTrack, flier: "PlanFlier") -> None:
        self.link = link
        self.track = track
        self.flier = flier
        self.flight = VehicleFlight(link.name, goal_ned=track.position_ned[-1].copy(), events=link.events)
        self.ready = threading.Event()  # at the start, waiting for the other vehicle
        self.error: BaseException | None = None
        self.plan_t0_s: float | None = None  # vehicle time the plan started at
        self.judging = False
        link.on_truth.append(self._judge)
        link.on_report.append(self._record)

    def _judge(self, truth: Truth) -> None:
        if not self.judging or self.plan_t0_s is None:
            return
        t = self.link.time_s - self.plan_t0_s
        if 0.0 <= t <= self.track.duration_s:
            self.flight.t_s.append(t)
            self.flight.truth_ned.append(truth.position_ned.copy())
            self.flight.plan_ned.append(self.track.at(t)[0])

    def _record(self, reported_ned: np.ndarray) -> None:
        truth = self.link.truth
        if truth is not None:
            self.flight.reported_vs_truth.append(Report(self.link.time_s, reported_ned, truth.position_ned.copy(),
                                                        self.link.reported_yaw_rad, truth.yaw_rad))

    def _send_target(self, ned: np.ndarray, vel: np.ndarray) -> None:
        link = self.link
        lat, lon, alt = link.to_geodetic(ned)
        rel_alt = alt - link.home_alt_m if (link.is_sub and link.home_alt_m is not None) else 0.0
        vd = float(vel[2]) if link.is_sub else 0.0
        link.conn.mav.set_position_target_global_int_send(
            0, link.sysid, 1, FRAME_GLOBAL_RELATIVE_ALT_INT, POS_VEL_MASK,
            int(round(lat * 1e7)), int(round(lon * 1e7)), rel_alt, float(vel[0]), float(vel[1]), vd,
            0.0, 0.0, 0.0, 0.0, 0.0,
        )

    def run(self) -> None:
        try:
            self._fly()
        except BaseException as err:  # reported by PlanFlier.fly
            self.error = err
            self.flier.stop.set()
        finally:
            self.ready.set()

    def _fly(self) -> None:
        link, f, ends = self.link, self.flier, self.flight.phase_end_s
        link.wait_for_clock(f.connect_timeout_s)
        link.request_streams(STREAMS_HZ)
        if link.is_sub:
            lat0, lon0, alt0 = self.track.origin
            link.conn.mav.set_gps_global_origin_send(link.sysid, int(round(lat0 * 1e7)), int(round(lon0 * 1e7)),
                                                     int(round(alt0 * 1000)))
        ends["guided"] = link.set_mode("GUIDED", f.boot_timeout_s)
        before = f.sequence[:f.sequence.index(link.name)] if link.name in f.sequence else ()
        ends["wait_turn"] = link.until("wait_turn", lambda: all(f.pilots[v].ready.is_set() for v in before),
                                       f.approach_timeout_s + f.boot_timeout_s)
        ends["arm"] = link.arm(f.arm_timeout_s)
        link.stay("GUIDED")
        if link.is_sub:
            ends["home"] = link.until("home", lambda: link.home_alt_m is not None, 30.0,
                                      lambda: link.command(mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, MSG_HOME_POSITION), 1.0)
        link.until("position", lambda: link.reported_ned is not None, 30.0)
        ends["approach"] = self._approach()
        self.ready.set()
        start_pos = self.track.at(0.0)[0]
        ends["wait_other"] = link.until("wait_other", f.go.is_set, f.approach_timeout_s,
                                        lambda: self._send_target(start_pos, np.zeros(3)), 1.0)
        self._stream_plan()

    def _approach(self) -> float:
        """Straight line from the reported position to the start, then hold until within tolerance."""
        link = self.link
        assert link.reported_ned is not None
        start_pos = self.track.at(0.0)[0]
        begin = link.reported_ned.copy()
        gap = start_pos - begin
        length = float(np.linalg.norm(gap))
        unit = gap / length if length > 1e-6 else np.zeros(3)
        speed = self.flier.approach_speed_m_s
        duration = length / speed
        t0 = link.time_s
        tolerance = self.flier.start_tolerance_m[link.name]

        def target() -> None:
            s = min(max(link.time_s - t0, 0.0), duration)
            self._send_target(begin + unit * speed * s, unit * speed if s < duration else np.zeros(3))

        def arrived() -> bool:
            if link.time_s - t0 < duration or link.reported_ned is None:
                return False
            return float(np.linalg.norm(link.reported_ned - start_pos)) <= tolerance

        return link.until("approach", arrived, self.flier.approach_timeout_s, target, SETPOINT_PERIOD_S)

    def _stream_plan(self) -> None:
        link, track = self.link, self.track
        t0 = self.plan_t0_s = link.time_s

        def target() -> None:
            pos, vel = track.at(link.time_s - t0)
            self._send_target(pos, vel)

        end = track.duration_s + self.flier.settle_s
        wall_s = end / self.flier.min_speedup + 60.0
        self.judging = True
        self.flight.phase_end_s["plan"] = link.until("plan", lambda: link.time_s - t0 >= track.duration_s, wall_s,
                                                     target, SETPOINT_PERIOD_S)
        self.judging = False
        self.flight.phase_end_s["settle"] = link.until("settle", lambda: link.time_s - t0 >= end, wall_s,
                                                       target, SETPOINT_PERIOD_S)
        self.flight.end_truth_ned = None if link.truth is None else link.truth.position_ned.copy()


class PlanFlier:
    """Fly ``tracks`` (vehicle name "asv"/"auv" -> PlanTrack) on the vehicles at ``urls``
    (system ids ``sysids``), both at once, with the phases in the module docstring.

    ``start_tolerance_m`` per vehicle (default ROV 0.3 m, boat 1 m: its own report is a GPS
    fix, with decimetres of noise on the built-in simulator). ``sequence``: the arming order. ``min_speedup`` only sizes the
    wall-clock bound of the plan phase (the slowest expected speed-up).
    """

    def __init__(self, urls: dict[str, str], tracks: dict[str, PlanTrack], *, sysids: dict[str, int] | None = None,
                 approach_speed_m_s: float = 0.3, start_tolerance_m: dict[str, float] | None = None,
                 settle_s: float = 5.0, connect_timeout_s: float = 30.0, boot_timeout_s: float = 120.0,
                 arm_timeout_s: float = 60.0, approach_timeout_s: float = 120.0, min_speedup: float = 1.0,
                 sequence: Sequence[str] = ("auv", "asv")) -> None:
        sysids = sysids or {"auv": 1, "asv": 2}
        self.sequence = tuple(sequence)
        self.approach_speed_m_s = approach_speed_m_s
        self.start_tolerance_m = start_tolerance_m or {"auv": 0.3, "asv": 1.0}
        self.settle_s = settle_s
        self.connect_timeout_s = connect_timeout_s
        self.boot_timeout_s = boot_timeout_s
        self.arm_timeout_s = arm_timeout_s
        self.approach_timeout_s = approach_timeout_s
        self.min_speedup = min_speedup
        self.go = threading.Event()
        self.stop = threading.Event()
        self.pilots = {
            name: _Pilot(GcsLink(name, urls[name], sysids[name], track.origin, self.stop), track, self)
            for name, track in tracks.items()
        }

    def fly(self, timeout_s: float = 600.0) -> dict[str, VehicleFlight]:
        """Fly; the flights by vehicle, or FlightError naming the vehicle and the phase."""
        threads = [threading.Thread(target=p.run, name=f"flier-{name}", daemon=True) for name, p in self.pilots.items()]
        try:
            for thread in threads:
                thread.start()
            deadline = time.monotonic() + timeout_s
            while not all(p.ready.is_set() for p in self.pilots.values()) and time.monotonic() < deadline:
                time.sleep(0.05)
            self.go.set()
            for thread in threads:
                thread.join(max(1.0, deadline - time.monotonic()))
            self.stop.set()
            for thread in threads:
                thread.join(5.0)
            errors = [p.error for p in self.pilots.values() if p.error is not None]
            if errors:
                raise FlightError("; ".join(str(e) for e in errors))
            stuck = [f"{name} in {p.link.phase}" for name, p in self.pilots.items() if p.flight.end_truth_ned is None]
            if stuck:
                raise FlightError(f"not finished within {timeout_s:g} s wall: {', '.join(stuck)}")
            return {name: p.flight for name, p in self.pilots.items()}
        finally:
            self.stop.set()
            for p in self.pilots.values():
                p.link.close()


def tracks_from_plan(plan, vehicles: Sequence[str] = ("asv", "auv")) -> dict[str, PlanTrack]:  # type: ignore[no-untyped-def]
    """PlanTracks from a ``coralguide.planfile.PlanData``."""
    o = plan.origin
    origin = (o.lat_deg, o.lon_deg, o.alt_m)
    return {v: PlanTrack(np.asarray(plan.t_s, float), np.asarray(plan.position[v], float),
                         np.asarray(plan.velocity[v], float), origin) for v in vehicles}
