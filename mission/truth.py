"""The simulator's ground truth beside the plan: how far each vehicle really strayed.

A simulator (the built-in one, or ArduPilot SITL) sends ``SIM_STATE``: where the vehicle
really is. ``TruthJudge`` subscribes to the executor's bus, keeps each vehicle's true
positions (geodetic -> plan NED through the plan's origin, pymap3d) with their log times,
and the executor's plan clock from its snapshots; ``deviations`` then compares every true
sample taken while the mission ran with the plan at the plan time in force at that instant
(not the wall time: the plan clock slows and stops). It never looks at what the executor
believes about itself. ``coralguide analyze`` computes the same from a run log.
"""

from __future__ import annotations

import bisect
import threading
from dataclasses import dataclass

import numpy as np

from hardware.frames import GeoPoint, geodetic_to_plan
from mission.events import EventBus, MavlinkFrame, MissionSnapshot, MissionState
from mission.plan_track import PlanTrack

VEHICLES = ("asv", "auv")


@dataclass(frozen=True)
class AxisStats:
    mean_abs_m: np.ndarray  # (3,) north, east, down
    max_abs_m: np.ndarray
    samples: int


def sim_state_point(msg) -> GeoPoint:
    """SIM_STATE's position: the 1e7 integer fields when sent (a float32 of degrees is only
    good to ~0.5 m at these latitudes), else the float fields, which ArduPilot SITL fills with
    degrees times 1e7 and others with degrees."""
    lat_int, lon_int = getattr(msg, "lat_int", 0), getattr(msg, "lon_int", 0)
    if lat_int or lon_int:
        return GeoPoint(lat_int * 1e-7, lon_int * 1e-7, float(msg.alt))
    lat, lon = float(msg.lat), float(msg.lon)
    if abs(lat) > 90.0 or abs(lon) > 180.0:
        lat, lon = lat * 1e-7, lon * 1e-7
    return GeoPoint(lat, lon, float(msg.alt))


class TruthJudge:
    """Collects SIM_STATE truth and the plan clock from a running executor's bus."""

    def __init__(self, bus: EventBus, plan_origin: GeoPoint) -> None:
        self._origin = plan_origin
        self._lock = threading.Lock()
        self.truth: dict[str, list[tuple[float, np.ndarray]]] = {v: [] for v in VEHICLES}
        self._clock: list[tuple[float, int, float, str, float | None]] = []  # (log_time_s, plan_id, plan_time_s, state, vehicle_time_s)
        self._tracks: dict[int, PlanTrack] = {}
        bus.subscribe("truth", on_frame=self._on_frame, on_snapshot=self._on_snapshot)

    def add_track(self, track: PlanTrack) -> None:
        with self._lock:
            self._tracks[track.plan_id] = track

    def _on_frame(self, frame: MavlinkFrame) -> None:
        msg = frame.msg
        if frame.direction != "rx" or msg is None or msg.get_type() != "SIM_STATE":
            return
        where = geodetic_to_plan(sim_state_point(msg), self._origin)
        with self._lock:
            self.truth[frame.vehicle].append((frame.log_time_ns / 1e9, where))

    def _on_snapshot(self, snapshot: MissionSnapshot) -> None:
        with self._lock:
            self._clock.append((snapshot.log_time_s, snapshot.plan_id, snapshot.plan_time_s, snapshot.state.value, snapshot.vehicle_time_s))

    def deviations(self, vehicle: str, *, states: tuple[str, ...] = (MissionState.RUNNING.value,)) -> np.ndarray:
        """(M, 3) true position minus plan, for each truth sample taken in ``states``."""
        with self._lock:
            clock = list(self._clock)
            truth = list(self.truth[vehicle])
            tracks = dict(self._tracks)
        times = [c[0] for c in clock]
        out = []
        for log_time, position in truth:
            i = bisect.bisect_right(times, log_time) - 1
            if i < 0 or i + 1 >= len(clock):
                continue
            (t0, plan0, p0, state0, _), (t1, plan1, p1, _, _) = clock[i], clock[i + 1]
            if state0 not in states or plan0 != plan1 or plan0 not in tracks:
                continue
            plan_time = p0 + (p1 - p0) * (log_time - t0) / (t1 - t0) if t1 > t0 else p0
            out.append(position - tracks[plan0].at(vehicle, plan_time).position_ned)
        deviation = np.array(out).reshape(-1, 3)
        if vehicle == "asv":
            deviation[:, 2] = 0.0  # a boat's "down" is the GPS altitude's noise, not a tracking error
        return deviation

    def _running(self, plan_id: int) -> list[tuple[float, float, float]]:
        """(log_time_s, plan_time_s, vehicle_time_s) of the snapshots that ran plan ``plan_id``."""
        with self._lock:
            return [(c[0], c[2], c[4]) for c in self._clock if c[1] == plan_id and c[3] == MissionState.RUNNING.value and c[4] is not None]

    def arrival_skews(self, plan_id: int = 0) -> list[tuple[int, float]]:
        """Per synchronized waypoint k of plan ``plan_id``: |arrival time of the boat - of the
        ROV| in vehicle seconds, each arrival being when the vehicle's *true* position first
        reached that waypoint's place along its trajectory (the first waypoint, the start, is left out)."""
        with self._lock:
            track = self._tracks.get(plan_id)
        running = self._running(plan_id)
        if track is None or len(running) < 2:
            return []
        log_times = np.array([r[0] for r in running])
        plan_times = np.array([r[1] for r in running])
        vehicle_times = np.array([r[2] for r in running])
        arrivals: dict[str, np.ndarray] = {}
        for vehicle in VEHICLES:
            with self._lock:
                samples = [(t, p) for t, p in self.truth[vehicle] if log_times[0] <= t <= log_times[-1]]
            first = np.full(track.waypoint_count, np.nan)
            for t, position in samples:
                plan_now = float(np.interp(t, log_times, plan_times))
                reached = track.progress_s(vehicle, plan_now, position)
                v_time = float(np.interp(t, log_times, vehicle_times))
                for k in np.flatnonzero(np.isnan(first) & (track.waypoint_t_s <= reached + 1e-6)):
                    first[k] = v_time
            arrivals[vehicle] = first
        skews = []
        for k in range(1, track.waypoint_count):
            a, b = arrivals["asv"][k], arrivals["auv"][k]
            if np.isfinite(a) and np.isfinite(b):
                skews.append((k, abs(float(a - b))))
        return skews

    def stats(self, vehicle: str) -> AxisStats | None:
        deviation = self.deviations(vehicle)
        if len(deviation) == 0:
            return None
        return AxisStats(np.abs(deviation).mean(axis=0), np.abs(deviation).max(axis=0), len(deviation))

    def max_tether_ratio(self, length_m: float, asv_attach: np.ndarray, auv_attach: np.ndarray) -> float | None:
        """Largest true chord over the tether length (truth samples paired by time)."""
        with self._lock:
            asv = list(self.truth["asv"])
            auv = list(self.truth["auv"])
        if not asv or not auv:
            return None
        asv_t = [a[0] for a in asv]
        worst = 0.0
        for t, p_auv in auv:
            i = min(bisect.bisect_left(asv_t, t), len(asv) - 1)
            chord = np.linalg.norm((p_auv + auv_attach) - (asv[i][1] + asv_attach))
            worst = max(worst, float(chord) / length_m)
        return worst
