"""What the console knows, fed from any thread, read by the app as one immutable view.

Feeds (the bus subscriber, the idle-vehicle poller, the replay player) hand the model the
run log's dicts: snapshots of ``/mission/state`` and events of ``/mission/events``
(docs/formats.md), and plans (``coralguide.planfile.PlanData``). The model
keeps the latest snapshot, each vehicle's latest status, the flown tracks (plan-frame NED,
thinned by distance), the event log, the preflight checklist, the question the executor is
waiting on, and derives the alarms: a lost link, an acting failsafe, a tether at its limit,
an executor gone quiet. ``view()`` returns all of it as a frozen ``ConsoleView``; ``version``
says whether anything changed since the last look. Unknown keys are ignored and any field
may be missing or ``None``.

Two alarms latch until the operator acknowledges them (``acknowledge``): a contact or tether
snag a vehicle reported after arming (``contact`` events; a new one raises it again), and a
mission that ended ``failed``. The latest ``registration`` event (how the ROV's frame was tied
to the plan's, and its 1-sigma) is kept for the ROV's panel.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from coralguide.planfile import PlanData, PlanFileError, parse_plan
from coralguide.vehicles import VEHICLES

LEVELS = ("debug", "info", "warning", "error", "critical")
FLYING_STATES = frozenset({"approach", "running"})
ACTIVE_STATES = frozenset({"preflight", "ready", "arming", "approach", "running", "paused", "holding"})
FINISHED_STATES = frozenset({"done", "aborted", "failed"})


def level_rank(level: str | None) -> int:
    """0 (debug) ... 4 (critical); unknown levels count as info."""
    try:
        return LEVELS.index(str(level))
    except ValueError:
        return 1


@dataclass(frozen=True)
class ChecklistItem:
    """One preflight item as the executor reported it."""

    name: str
    vehicle: str | None
    passed: bool
    blocking: bool
    reason: str

    @property
    def mark(self) -> str:
        """``pass``, ``fail`` (blocking) or ``warn``."""
        return "pass" if self.passed else ("fail" if self.blocking else "warn")


@dataclass(frozen=True)
class Prompt:
    """The executor waits on the operator at ``gate`` (arm, start, rearm, disarm)."""

    gate: str
    question: str


@dataclass(frozen=True)
class Alarm:
    """Something the operator must see at once, on any screen. ``level``: warning or critical;
    ``latched``: it stays until the operator acknowledges it (``ConsoleModel.acknowledge``)."""

    key: str
    level: str
    text: str
    latched: bool = False


@dataclass(frozen=True)
class Registration:
    """How the ROV's frame was tied to the plan's (the latest ``registration`` event).

    ``how``: start, origin, "N,E" (given by hand), ugps or keep; ``sigma_m``: its 1-sigma
    horizontal uncertainty [m] (None: not known); ``offset_ned_m``: the ROV's frame in the
    plan's, NED [m]; ``shift_m``: how far this registration moved it [m]; ``level``: info, or
    warning when the executor doubts it."""

    how: str
    sigma_m: float | None
    offset_ned_m: tuple[float, float, float] | None
    shift_m: float | None
    level: str
    text: str


@dataclass(frozen=True)
class ConsoleView:
    """Everything the screens draw, at one ``version`` of the model."""

    version: int
    plan: PlanData | None
    plan_id: int
    snapshot: dict[str, Any] | None
    vehicles: dict[str, dict[str, Any]]
    tracks: dict[str, np.ndarray]
    events: tuple[dict[str, Any], ...]  # newest first; each has a "seq"
    checklist: tuple[ChecklistItem, ...]
    prompt: Prompt | None
    alarms: tuple[Alarm, ...]
    state: str  # the snapshot's state, or "idle" before the executor said anything
    reason: str
    t0_log_s: float | None  # the first log time seen: event times are shown from it
    elapsed_s: float | None  # vehicle seconds since the approach began (pauses and holds included)
    tether_length_m: float | None = None
    registration: Registration | None = None
    contacts: int = 0  # contacts and tether snags reported after arming, acknowledged or not

    @property
    def finished(self) -> bool:
        return self.state in FINISHED_STATES


@dataclass
class _Track:
    points: list[tuple[float, float, float]] = field(default_factory=list)


def _floats(value: Any, size: int = 3) -> tuple[float, ...] | None:
    if not isinstance(value, (list, tuple)) or len(value) != size:
        return None
    try:
        out = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        return None
    return out if all(math.isfinite(x) for x in out) else None


def vehicle_position(vehicle: dict[str, Any] | None) -> tuple[float, float, float] | None:
    """The best plan-frame NED position [m] of a snapshot's vehicle: estimate, else autopilot."""
    if not isinstance(vehicle, dict):
        return None
    for key in ("estimate", "autopilot"):
        part = vehicle.get(key)
        if isinstance(part, dict):
            p = _floats(part.get("position_ned"))
            if p is not None:
                return p  # type: ignore[return-value]
    return None


def _registration(event: dict[str, Any], data: dict[str, Any]) -> Registration:
    sigma, shift = data.get("sigma_m"), data.get("shift_m")

    def finite(x: Any) -> float | None:
        return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None
    return Registration(str(data.get("how") or "?"), finite(sigma), _floats(data.get("offset_ned")),  # type: ignore[arg-type]
                        finite(shift), str(event.get("level") or "info"), str(event.get("text") or ""))


class ConsoleModel:
    """Thread-safe store of the console's knowledge (see the module docstring).

    ``link_alarm_s``: a heartbeat older than this (wall seconds, as the link reports it) is
    a lost link. ``stale_s``: the executor's picture of a vehicle older than this (wall) gives
    way to the idle poller's. ``quiet_alarm_s``: while the mission flies, no snapshot for this
    long (wall) is an alarm; None turns that off (replay). ``clock``: wall seconds, monotonic.
    """

    def __init__(self, plan: PlanData | None = None, *, max_events: int = 2000, track_step_m: float = 0.05,
                 max_track_points: int = 4000, link_alarm_s: float = 2.0, stale_s: float = 1.0,
                 quiet_alarm_s: float | None = 3.0, clock: Callable[[], float] = time.monotonic) -> None:
        self._lock = threading.Lock()
        self._clock = clock
        self._plan = plan
        self._plan_id = 0
        self._version = 0
        self._snapshot: dict[str, Any] | None = None
        self._snapshot_at: float | None = None
        self._vehicles: dict[str, dict[str, Any]] = {}
        self._vehicle_from_executor_at: dict[str, float] = {}
        self._tracks = {v: _Track() for v in VEHICLES}
        self._events: deque[dict[str, Any]] = deque(maxlen=max_events)
        self._seq = 0
        self._checklist: dict[tuple[str, str | None], ChecklistItem] = {}
        self._prompt: Prompt | None = None
        self._failsafes: dict[tuple[str, str | None], Alarm] = {}
        self._state = "idle"
        self._reason = ""
        self._t0_log_s: float | None = None
        self._elapsed_from_v: float | None = None
        self._elapsed_s: float | None = None
        self._contacts: list[tuple[int, str | None, str]] = []  # (seq, vehicle, the vehicle's report)
        self._contacts_acked_seq = 0
        self._failed_acked = False
        self._registration: Registration | None = None
        self.track_step_m = track_step_m
        self.max_track_points = max_track_points
        self.link_alarm_s = link_alarm_s
        self.stale_s = stale_s
        self.quiet_alarm_s = quiet_alarm_s

    # ------------------------------------------------------------------ feeding (any thread)

    @property
    def version(self) -> int:
        return self._version

    def set_plan(self, plan: PlanData, plan_id: int = 0) -> None:
        """The plan being flown (again after a replan, with its id)."""
        with self._lock:
            self._plan, self._plan_id = plan, int(plan_id)
            self._version += 1

    def add_snapshot(self, snapshot: dict[str, Any]) -> None:
        """One executor snapshot (``/mission/state``)."""
        if not isinstance(snapshot, dict):
            return
        now = self._clock()
        with self._lock:
            self._snapshot, self._snapshot_at = snapshot, now
            self._note_log_time(snapshot.get("log_time_s"))
            state = snapshot.get("state")
            if isinstance(state, str):
                self._enter_state(state, str(snapshot.get("reason") or ""))
            self._note_elapsed(snapshot)
            vehicles = snapshot.get("vehicles")
            if isinstance(vehicles, dict):
                for v in VEHICLES:
                    if isinstance(vehicles.get(v), dict):
                        self._vehicles[v] = vehicles[v]
                        self._vehicle_from_executor_at[v] = now
                        self._add_track_point(v, vehicle_position(vehicles[v]))
            plan_id = snapshot.get("plan_id")
            if isinstance(plan_id, int) and plan_id != self._plan_id and self._plan is None:
                self._plan_id = plan_id
            self._version += 1

    def add_standby(self, vehicles: dict[str, dict[str, Any]]) -> None:
        """Vehicles as their links and adapters report them while the executor's picture is
        stale (before preflight, during it, at a confirmation gate)."""
        now = self._clock()
        with self._lock:
            changed = False
            for v, status in vehicles.items():
                if v not in VEHICLES or not isinstance(status, dict):
                    continue
                since = self._vehicle_from_executor_at.get(v)
                if since is not None and now - since < self.stale_s:
                    continue
                self._vehicles[v] = status  # not a track point: before preflight registers the ROV its frame is not the plan's
                changed = True
            if changed:
                self._version += 1

    def add_event(self, event: dict[str, Any]) -> None:
        """One executor event (``/mission/events``)."""
        if not isinstance(event, dict):
            return
        with self._lock:
            self._seq += 1
            stored = dict(event)
            stored["seq"] = self._seq
            self._events.append(stored)
            self._note_log_time(event.get("log_time_s"))
            kind = event.get("kind")
            data = event.get("data") if isinstance(event.get("data"), dict) else {}
            vehicle = event.get("vehicle") if isinstance(event.get("vehicle"), str) else None
            if kind == "state" and isinstance(data.get("state"), str):
                self._enter_state(data["state"], str(data.get("reason") or ""))
            elif kind == "preflight" and "item" in data:
                item = ChecklistItem(str(data["item"]), vehicle, bool(data.get("passed")), bool(data.get("blocking", True)),
                                     str(data.get("reason") or ""))
                self._checklist[(item.name, vehicle)] = item
            elif kind == "command" and "gate" in data:
                if "answer" in data:
                    self._prompt = None
                elif "question" in data:
                    self._prompt = Prompt(str(data["gate"]), str(data["question"]))
            elif kind == "failsafe":
                self._note_failsafe(event, data, vehicle)
            elif kind == "contact":
                report = data.get("report")
                self._contacts.append((self._seq, vehicle, str(report if isinstance(report, str) and report else event.get("text") or "contact")))
            elif kind == "registration":
                self._registration = _registration(event, data)
            elif kind == "replan" and isinstance(data.get("plan"), dict):
                try:
                    self._plan = parse_plan(data["plan"], f"replan {data.get('plan_id')}")
                    self._plan_id = int(data.get("plan_id") or self._plan_id + 1)
                except (PlanFileError, TypeError, ValueError):
                    pass
            self._version += 1

    def add_events(self, events: Iterable[dict[str, Any]]) -> None:
        for event in events:
            self.add_event(event)

    def add_note(self, text: str, level: str = "info") -> None:
        """One of the console's own notices, kept in the event log (kind ``console``) at the
        latest log time seen, so that the log holds what the notice line showed."""
        with self._lock:
            latest = self._events[-1].get("log_time_s") if self._events else None
            if not isinstance(latest, (int, float)) and isinstance(self._snapshot, dict):
                latest = self._snapshot.get("log_time_s")
        self.add_event({"log_time_s": latest, "kind": "console", "level": level, "vehicle": None, "text": text, "data": {}})

    def acknowledge(self) -> int:
        """The operator saw the latched alarms (contacts, a failed mission): they go until a new
        contact comes; how many alarms this acknowledged."""
        with self._lock:
            acked = sum(1 for a in self._alarms() if a.latched)
            if self._contacts:
                self._contacts_acked_seq = self._contacts[-1][0]
            if self._state == "failed":
                self._failed_acked = True
            self._version += 1
            return acked

    # ------------------------------------------------------------------ inside the lock

    def _note_log_time(self, value: Any) -> None:
        if self._t0_log_s is None and isinstance(value, (int, float)) and math.isfinite(value):
            self._t0_log_s = float(value)

    def _enter_state(self, state: str, reason: str) -> None:
        if state != self._state:
            if state == "preflight":
                self._checklist.clear()
                self._contacts.clear()
                self._failed_acked = False
            if state in FLYING_STATES and self._state not in ("paused",):
                self._failsafes = {k: a for k, a in self._failsafes.items() if a.level != "critical"}
            if state in FINISHED_STATES:
                self._prompt = None
        self._state, self._reason = state, reason

    def _note_elapsed(self, snapshot: dict[str, Any]) -> None:
        now_v = snapshot.get("vehicle_time_s")
        if not isinstance(now_v, (int, float)):
            return
        if self._elapsed_from_v is None and self._state in FLYING_STATES:
            self._elapsed_from_v = float(now_v)
        if self._elapsed_from_v is not None and self._state not in FINISHED_STATES:
            self._elapsed_s = max(0.0, float(now_v) - self._elapsed_from_v)

    def _note_failsafe(self, event: dict[str, Any], data: dict[str, Any], vehicle: str | None) -> None:
        kind = str(data.get("failsafe") or "failsafe")
        key = (kind, vehicle)
        if data.get("cleared"):
            self._failsafes.pop(key, None)
            return
        level = "critical" if level_rank(event.get("level")) >= level_rank("error") else "warning"
        who = f"{vehicle}: " if vehicle else ""
        self._failsafes[key] = Alarm(f"failsafe:{kind}:{vehicle}", level, f"FAILSAFE {who}{event.get('text', kind)}")

    def _add_track_point(self, vehicle: str, point: tuple[float, float, float] | None) -> None:
        if point is None:
            return
        points = self._tracks[vehicle].points
        if points:
            last = points[-1]
            if math.dist(last, point) < self.track_step_m:
                return
        points.append(point)
        if len(points) > self.max_track_points:
            del points[1:-1:2]  # thin the older track evenly, keep both ends

    # ------------------------------------------------------------------ reading

    def view(self) -> ConsoleView:
        """Everything, frozen, with the alarms as of now."""
        with self._lock:
            tracks = {v: np.asarray(t.points, dtype=float).reshape(-1, 3) for v, t in self._tracks.items()}
            snapshot = self._snapshot
            return ConsoleView(
                version=self._version, plan=self._plan, plan_id=self._plan_id, snapshot=snapshot,
                vehicles=dict(self._vehicles), tracks=tracks, events=tuple(reversed(self._events)),
                checklist=tuple(self._checklist.values()), prompt=self._prompt, alarms=tuple(self._alarms()),
                state=self._state, reason=self._reason, t0_log_s=self._t0_log_s, elapsed_s=self._elapsed_s,
                tether_length_m=None if self._plan is None else float(self._plan.tether_length_m),
                registration=self._registration, contacts=len(self._contacts),
            )

    def alarms(self) -> tuple[Alarm, ...]:
        """The alarms as of now (some depend on the time since the last snapshot)."""
        with self._lock:
            return tuple(self._alarms())

    def _alarms(self) -> list[Alarm]:
        alarms: list[Alarm] = []
        for v in VEHICLES:
            status = self._vehicles.get(v)
            if not isinstance(status, dict):
                continue
            link = status.get("link") if isinstance(status.get("link"), dict) else {}
            age = link.get("heartbeat_age_s")
            if not link.get("connected"):
                heard = isinstance(age, (int, float))
                alarms.append(Alarm(f"link:{v}", "critical" if heard else "warning",
                                    f"LINK LOST {v}" + (f": nothing for {age:.1f} s" if heard else ": not heard yet")))
            elif isinstance(age, (int, float)) and age > self.link_alarm_s:
                alarms.append(Alarm(f"link:{v}", "critical", f"LINK LOST {v}: no heartbeat for {age:.1f} s"))
        alarms.extend(self._failsafes.values())
        tether = self._snapshot.get("tether") if isinstance(self._snapshot, dict) else None
        if isinstance(tether, dict) and tether.get("level") in ("limit", "over"):
            ratio = tether.get("ratio")
            alarms.append(Alarm("tether", "critical", f"TETHER {tether['level'].upper()}" + (f" {100 * ratio:.0f}%" if isinstance(ratio, (int, float)) else "")))
        if (self.quiet_alarm_s is not None and self._state in FLYING_STATES | {"paused", "holding"}
                and self._snapshot_at is not None and self._clock() - self._snapshot_at > self.quiet_alarm_s):
            alarms.append(Alarm("quiet", "critical", f"NO WORD from the executor for {self._clock() - self._snapshot_at:.1f} s"))
        fresh = [c for c in self._contacts if c[0] > self._contacts_acked_seq]
        if fresh:
            _seq, vehicle, report = fresh[-1]
            more = f" (+{len(fresh) - 1} more)" if len(fresh) > 1 else ""
            alarms.append(Alarm("contact", "critical", f"CONTACT {vehicle + ': ' if vehicle else ''}{report}{more}", latched=True))
        if self._state == "failed" and not self._failed_acked:
            alarms.append(Alarm("failed", "critical", "MISSION FAILED (why: the top line)", latched=True))  # the status line says why
        alarms.sort(key=lambda a: 0 if a.level == "critical" else 1)
        return alarms
