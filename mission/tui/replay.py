"""A recorded run played back in the console: the same screens, fed from the run log.

``load_run_log`` reads the mission topics of an MCAP run log (``/plan``, ``/mission/state``,
``/mission/events``, through ``logs.reader``) into a ``Recording``: every message in log-time
order, still encoded (JSON), so an hour-long log costs its bytes, not its dicts.
``ReplayControl`` plays it into a ``ConsoleModel`` at ``speed`` times the recorded pace on
its own thread (pause, faster, slower), or step by step (``advance_to``) for tests.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from coralguide.planfile import PlanData, PlanFileError, parse_plan
from logs.topics import EVENTS_TOPIC, PLAN_TOPIC, STATE_TOPIC
from mission.tui.model import ConsoleModel

MIN_SPEED, MAX_SPEED = 0.125, 64.0


@dataclass
class Recording:
    """A run's mission messages: (log time [s, UNIX], topic, JSON payload), in time order."""

    source: str
    plan: PlanData | None
    items: list[tuple[float, str, bytes]]
    warnings: list[str] = field(default_factory=list)

    @property
    def start_s(self) -> float:
        return self.items[0][0] if self.items else 0.0

    @property
    def duration_s(self) -> float:
        return self.items[-1][0] - self.items[0][0] if self.items else 0.0


def _plan_of(payload: Any, source: str) -> tuple[PlanData, int] | None:
    if not isinstance(payload, dict) or not isinstance(payload.get("plan"), dict):
        return None
    try:
        return parse_plan(payload["plan"], source), int(payload.get("plan_id") or 0)
    except (PlanFileError, TypeError, ValueError):
        return None


def load_run_log(path: str | Path) -> Recording:
    """The mission topics of ``path`` (an MCAP run log, as ``coralguide run`` writes it)."""
    from logs.reader import LogReader

    reader = LogReader(path)
    try:
        items = [(m.log_time_ns / 1e9, m.topic, m.data) for m in reader.messages([PLAN_TOPIC, STATE_TOPIC, EVENTS_TOPIC])]
        warnings = list(reader.warnings)
    finally:
        reader.close()
    items.sort(key=lambda item: item[0])
    plan = None
    for _t, topic, data in items:
        if topic == PLAN_TOPIC:
            found = _plan_of(json.loads(data), f"{path} (/plan)")
            if found is not None:
                plan = found[0]
                break
    if not any(topic == STATE_TOPIC for _t, topic, _d in items):
        warnings.append(f"{path}: no /mission/state messages: the console shows the events only")
    return Recording(str(path), plan, items, warnings)


class ReplayControl:
    """Plays a ``Recording`` into a model; the console's replay keys call it."""

    live = False

    def __init__(self, recording: Recording, model: ConsoleModel, *, speed: float = 1.0,
                 wall_clock: Callable[[], float] = time.monotonic, max_sleep_s: float = 0.1,
                 on_change: Callable[[], None] | None = None) -> None:
        if not speed > 0:
            raise ValueError(f"--speed {speed:g}: must be positive (1 = as recorded)")
        self.recording = recording
        self.model = model
        self.speed = min(max(speed, MIN_SPEED), MAX_SPEED)
        self.on_change = on_change
        self._wall = wall_clock
        self._max_sleep_s = max_sleep_s
        self._next = 0
        self._position_s = 0.0  # recording seconds since its first message
        self._paused = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        for warning in recording.warnings:
            model.add_event({"log_time_s": recording.start_s, "kind": "info", "level": "warning", "vehicle": None,
                             "text": warning, "data": {}})

    # ------------------------------------------------------------------ state

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def finished(self) -> bool:
        return self._next >= len(self.recording.items)

    @property
    def position_s(self) -> float:
        return self._position_s

    def describe(self) -> str:
        what = "ended" if self.finished else ("paused" if self._paused else f"x{self.speed:g}")
        return f"replay {what} {self._position_s:.1f}/{self.recording.duration_s:.1f} s"

    # ------------------------------------------------------------------ feeding

    def advance_to(self, position_s: float) -> int:
        """Feed every message up to ``position_s`` recording seconds; how many were fed."""
        fed = 0
        with self._lock:
            end = self.recording.start_s + position_s
            items = self.recording.items
            while self._next < len(items) and items[self._next][0] <= end + 1e-9:
                t, topic, data = items[self._next]
                self._next += 1
                fed += 1
                self._feed(topic, data)
            self._position_s = max(self._position_s, min(position_s, self.recording.duration_s))
        return fed

    def _feed(self, topic: str, data: bytes) -> None:
        try:
            payload = json.loads(data)
        except (ValueError, UnicodeDecodeError):
            return
        if topic == STATE_TOPIC:
            self.model.add_snapshot(payload)
        elif topic == EVENTS_TOPIC:
            self.model.add_event(payload)
        elif topic == PLAN_TOPIC:
            found = _plan_of(payload, f"{self.recording.source} (/plan)")
            if found is not None:
                self.model.set_plan(*found)

    # ------------------------------------------------------------------ the player thread and keys

    def start(self) -> "ReplayControl":
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="tui-replay", daemon=True)
            self._thread.start()
        return self

    def _run(self) -> None:
        last = self._wall()
        while not self._stop.is_set() and not self.finished:
            now = self._wall()
            if not self._paused:
                fed = self.advance_to(self._position_s + (now - last) * self.speed)
                if fed and self.on_change is not None:
                    self.on_change()
            last = now
            self._stop.wait(self._max_sleep_s)

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def toggle_pause(self) -> None:
        self._paused = not self._paused

    def faster(self) -> None:
        self.speed = min(MAX_SPEED, self.speed * 2)

    def slower(self) -> None:
        self.speed = max(MIN_SPEED, self.speed / 2)
