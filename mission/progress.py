"""A one-line progress display of a running mission, for the terminal.

On a terminal it redraws one line (elapsed / planned plan time, waypoint k/N, each vehicle's
deviation, the tether) a few times a second; elsewhere (CI logs, pipes) it prints a line
every ``log_period_s``. Events of warning level and above are printed as they come.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

import numpy as np

from coralguide.vehicles import VEHICLES
from mission.events import EventBus, MissionEvent, MissionSnapshot

_LEVELS = {"debug": 0, "info": 1, "warning": 2, "error": 3, "critical": 4}


def progress_line(s: MissionSnapshot) -> str:
    """``[running] 12.3/47.7 s  wp 5/26  asv 0.21 m  auv 0.08 m  tether 88%``."""
    parts = [f"[{s.state.value}] {s.plan_time_s:5.1f}/{s.plan_duration_s:.1f} s", f"wp {min(s.waypoint_index + 1, s.waypoint_count)}/{s.waypoint_count}"]
    for v in VEHICLES:
        dev = s.vehicles[v].deviation_ned_m if v in s.vehicles else None
        parts.append(f"{v} {float(np.linalg.norm(dev)):.2f} m" if dev is not None else f"{v} -")
    if s.tether is not None:
        parts.append(f"tether {100 * s.tether.ratio:.0f}%")
    if s.clock_rate < 0.99 and s.state.value == "running":
        parts.append(f"clock x{s.clock_rate:.2f}")
    return "  ".join(parts)


class ProgressDisplay:
    """Subscribes to a bus and draws the progress line and notable events."""

    def __init__(self, bus: EventBus, *, stream: TextIO = sys.stderr, min_level: str = "warning",
                 redraw_s: float = 0.25, log_period_s: float = 5.0, clock=time.monotonic) -> None:
        self._stream = stream
        self._tty = stream.isatty()
        self._min = _LEVELS[min_level]
        self._redraw_s = redraw_s if self._tty else log_period_s
        self._clock = clock
        self._last = -1e9
        self._width = 0
        bus.subscribe("progress", on_snapshot=self._on_snapshot, on_event=self._on_event, maxlen=1000)

    def _write_line(self, text: str) -> None:
        if self._tty:
            pad = max(0, self._width - len(text))
            self._stream.write("\r" + text + " " * pad)
            self._width = len(text)
        else:
            self._stream.write(text + "\n")
        self._stream.flush()

    def _on_snapshot(self, snapshot: MissionSnapshot) -> None:
        now = self._clock()
        if now - self._last < self._redraw_s:
            return
        self._last = now
        self._write_line(progress_line(snapshot))

    def _on_event(self, event: MissionEvent) -> None:
        if _LEVELS.get(event.level, 1) < self._min and event.kind not in ("state", "preflight"):
            return
        if self._tty and self._width:
            self._stream.write("\r" + " " * self._width + "\r")
            self._width = 0
        self._stream.write(str(event) + "\n")
        self._stream.flush()
