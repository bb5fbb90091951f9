"""The executor's state/event stream: typed snapshots and events, and the bus that carries them.

Everything outside the executor (the run log, the TUI, the progress bar, tests) learns
about a mission only from here. ``MissionSnapshot`` is the whole picture at one cycle;
``MissionEvent`` is one thing that happened. Both turn into the JSON dicts of the run
log's ``/mission/state`` and ``/mission/events`` topics (``to_dict``; documented in
docs/formats.md). Positions are plan-frame NED metres.

``EventBus`` hands each subscriber its own bounded queue and thread: a slow subscriber
loses its oldest items (counted in ``dropped``), it never slows the setpoint stream.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any, Callable

import numpy as np

from hardware.timebase import WALL, Timebase

log = logging.getLogger(__name__)


class MissionState(str, Enum):
    """Where the mission is. ``HOLDING`` is the vehicles in their own hold modes after a
    failsafe or a hold command; ``PAUSED`` is the plan clock stopped with both in GUIDED."""

    PREFLIGHT = "preflight"
    READY = "ready"
    ARMING = "arming"
    APPROACH = "approach"
    RUNNING = "running"
    PAUSED = "paused"
    HOLDING = "holding"
    DONE = "done"
    ABORTED = "aborted"
    FAILED = "failed"

    @property
    def finished(self) -> bool:
        return self in (MissionState.DONE, MissionState.ABORTED, MissionState.FAILED)


def _vec(value: Any) -> list[float] | None:
    if value is None:
        return None
    return [round(float(x), 4) for x in np.asarray(value, dtype=float)]


@dataclass(frozen=True)
class Kinematics:
    """A position NED [m], velocity NED [m/s] and yaw [rad] (any may be None)."""

    position_ned: np.ndarray | None = None
    velocity_ned: np.ndarray | None = None
    yaw_rad: float | None = None
    position_std_m: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"position_ned": _vec(self.position_ned), "velocity_ned": _vec(self.velocity_ned),
                               "yaw_rad": None if self.yaw_rad is None else round(float(self.yaw_rad), 4)}
        if self.position_std_m is not None:
            out["position_std_m"] = _vec(self.position_std_m)
        return out


@dataclass(frozen=True)
class LinkHealth:
    connected: bool = False
    heartbeat_age_s: float | None = None
    loss_pct: float = 0.0
    rtt_ms: float | None = None
    rx_bytes: int = 0
    tx_bytes: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class VehicleSnapshot:
    """One vehicle in a mission snapshot (the keys of the run log's ``vehicles.<v>``)."""

    estimate: Kinematics | None = None
    autopilot: Kinematics | None = None
    setpoint: Kinematics | None = None
    plan: Kinematics | None = None
    deviation_ned_m: np.ndarray | None = None
    progress_s: float | None = None
    link: LinkHealth = field(default_factory=LinkHealth)
    mode: str = ""
    armed: bool = False
    battery_pct: float | None = None
    battery_v: float | None = None
    gps_fix: int | None = None
    dvl_lock: bool | None = None
    depth_m: float | None = None
    ekf_ok: bool = False
    check: dict[str, Any] | None = None  # the independent filter beside the autopilot (mission.executor.estimation)

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimate": self.estimate.to_dict() if self.estimate else None,
            "autopilot": self.autopilot.to_dict() if self.autopilot else None,
            "setpoint": self.setpoint.to_dict() if self.setpoint else None,
            "plan": self.plan.to_dict() if self.plan else None,
            "deviation_ned_m": _vec(self.deviation_ned_m),
            "progress_s": self.progress_s,
            "link": self.link.to_dict(),
            "mode": self.mode,
            "armed": self.armed,
            "battery_pct": self.battery_pct,
            "battery_v": self.battery_v,
            "gps_fix": self.gps_fix,
            "dvl_lock": self.dvl_lock,
            "depth_m": None if self.depth_m is None else round(float(self.depth_m), 3),
            "ekf_ok": self.ekf_ok,
            "check": self.check,
        }


@dataclass(frozen=True)
class TetherSnapshot:
    distance_m: float
    length_m: float
    ratio: float
    slack_m: float
    clearance_m: float | None
    points_ned: np.ndarray | None = None
    level: str = "ok"  # ok | near | limit | over

    def to_dict(self) -> dict[str, Any]:
        points = None if self.points_ned is None else np.round(np.asarray(self.points_ned, dtype=float), 3).tolist()
        return {"distance_m": round(self.distance_m, 4), "length_m": self.length_m, "ratio": round(self.ratio, 4),
                "slack_m": round(self.slack_m, 4), "clearance_m": None if self.clearance_m is None else round(self.clearance_m, 4),
                "points_ned": points, "level": self.level}


@dataclass(frozen=True)
class MissionSnapshot:
    """The whole mission at one executor cycle."""

    log_time_s: float
    vehicle_time_s: float | None
    plan_id: int
    plan_time_s: float
    plan_duration_s: float
    clock_rate: float
    state: MissionState
    reason: str
    waypoint_index: int
    waypoint_count: int
    skew_s: float | None
    replans: int
    vehicles: dict[str, VehicleSnapshot]
    tether: TetherSnapshot | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "log_time_s": self.log_time_s,
            "vehicle_time_s": self.vehicle_time_s,
            "plan_id": self.plan_id,
            "plan_time_s": round(self.plan_time_s, 4),
            "plan_duration_s": self.plan_duration_s,
            "clock_rate": round(self.clock_rate, 4),
            "state": self.state.value,
            "reason": self.reason,
            "waypoint_index": self.waypoint_index,
            "waypoint_count": self.waypoint_count,
            "skew_s": None if self.skew_s is None else round(self.skew_s, 4),
            "replans": self.replans,
            "vehicles": {v: s.to_dict() for v, s in self.vehicles.items()},
            "tether": self.tether.to_dict() if self.tether else None,
        }


@dataclass(frozen=True)
class MissionEvent:
    """One thing that happened. ``kind``: state, preflight, arming, failsafe, command,
    statustext, replan, link, sync, tether, info; ``level``: debug ... critical."""

    log_time_s: float
    kind: str
    text: str
    level: str = "info"
    vehicle: str | None = None
    vehicle_time_s: float | None = None
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"log_time_s": self.log_time_s, "vehicle_time_s": self.vehicle_time_s, "kind": self.kind, "level": self.level,
                "vehicle": self.vehicle, "text": self.text, "data": self.data}

    def __str__(self) -> str:
        who = f"[{self.vehicle}] " if self.vehicle else ""
        return f"{self.level.upper():8s} {self.kind:10s} {who}{self.text}"


@dataclass(frozen=True)
class MavlinkFrame:
    """One MAVLink frame in or out of a vehicle's link (for the run log)."""

    vehicle: str
    direction: str  # "rx" | "tx"
    raw: bytes
    msg: Any
    log_time_ns: int


class Subscriber:
    """One consumer of the bus, with its own bounded queue (oldest dropped and counted) and thread."""

    def __init__(self, name: str, maxlen: int, on_snapshot: Callable[[MissionSnapshot], None] | None,
                 on_event: Callable[[MissionEvent], None] | None, on_frame: Callable[[MavlinkFrame], None] | None,
                 on_close: Callable[[], None] | None, *, timebase: Timebase = WALL) -> None:
        self.name = name
        self.on_snapshot, self.on_event, self.on_frame, self.on_close = on_snapshot, on_event, on_frame, on_close
        self._queue: deque[object] = deque()
        self._maxlen = max(1, maxlen)
        self._cond = timebase.Condition()
        self.dropped = 0
        self.failures = 0
        self._closing = object()
        self._thread = timebase.Thread(self._run, f"bus-{name}")
        self._thread.start()

    def offer(self, item: object) -> None:
        with self._cond:
            if len(self._queue) >= self._maxlen and item is not self._closing:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append(item)
            self._cond.notify()

    def _next(self) -> object:
        with self._cond:
            while not self._queue:
                self._cond.wait(1.0)
            return self._queue.popleft()

    def _run(self) -> None:
        while True:
            item = self._next()
            if item is self._closing:
                break
            try:
                if isinstance(item, MissionSnapshot) and self.on_snapshot:
                    self.on_snapshot(item)
                elif isinstance(item, MissionEvent) and self.on_event:
                    self.on_event(item)
                elif isinstance(item, MavlinkFrame) and self.on_frame:
                    self.on_frame(item)
            except Exception:  # noqa: BLE001 - a failing subscriber must not take the others down
                self.failures += 1
                log.exception("bus subscriber %s failed", self.name)
        if self.on_close is not None:
            try:
                self.on_close()
            except Exception:  # noqa: BLE001
                log.exception("bus subscriber %s failed to close", self.name)

    def close(self, timeout_s: float = 5.0) -> None:
        """Deliver what is queued, then stop (bounded)."""
        self.offer(self._closing)
        self._thread.join(timeout=timeout_s)


class EventBus:
    """Publishes snapshots, events and MAVLink frames to every subscriber, never blocking.
    ``timebase``: the flight's (``hardware.timebase``), on which each subscriber's thread runs."""

    def __init__(self, *, timebase: Timebase = WALL) -> None:
        self.timebase = timebase
        self._subscribers: list[Subscriber] = []
        self._lock = threading.Lock()
        self.last_snapshot: MissionSnapshot | None = None

    def subscribe(self, name: str, *, on_snapshot: Callable[[MissionSnapshot], None] | None = None,
                  on_event: Callable[[MissionEvent], None] | None = None, on_frame: Callable[[MavlinkFrame], None] | None = None,
                  on_close: Callable[[], None] | None = None, maxlen: int = 10_000) -> Subscriber:
        sub = Subscriber(name, maxlen, on_snapshot, on_event, on_frame, on_close, timebase=self.timebase)
        with self._lock:
            self._subscribers.append(sub)
        return sub

    def _offer(self, item: object, wants: Callable[[Subscriber], bool]) -> None:
        with self._lock:
            subscribers = [s for s in self._subscribers if wants(s)]
        for sub in subscribers:
            sub.offer(item)

    def publish_snapshot(self, snapshot: MissionSnapshot) -> None:
        self.last_snapshot = snapshot
        self._offer(snapshot, lambda s: s.on_snapshot is not None)

    def publish_event(self, event: MissionEvent) -> None:
        self._offer(event, lambda s: s.on_event is not None)

    def publish_frame(self, frame: MavlinkFrame) -> None:
        self._offer(frame, lambda s: s.on_frame is not None)

    @property
    def wants_frames(self) -> bool:
        with self._lock:
            return any(s.on_frame is not None for s in self._subscribers)

    def close(self, timeout_s: float = 30.0) -> None:
        """Drain and stop every subscriber (each given up to ``timeout_s`` to finish its queue)."""
        with self._lock:
            subscribers, self._subscribers = self._subscribers, []
        for sub in subscribers:
            sub.close(timeout_s)
