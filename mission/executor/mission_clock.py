"""The mission's vehicle time: one continuous clock across both vehicles' clocks.

Each autopilot stamps its telemetry with its own time since boot (``hardware.clock``); the
two boots differ, and either link may fall silent. ``MissionClock.now_s`` follows the ROV's
clock (the boat's when the ROV is not heard, the wall clock at the last rate when neither is)
by *advancing* with it, so the mission's time never jumps or goes back when the reference
changes: what the plan clock, the setpoint schedule and the run log's ``vehicle_time_s`` need.
"""

from __future__ import annotations

import threading
from typing import Callable

from coralguide.vehicles import ROV_FIRST
from hardware.vehicle import VehicleAdapter



class MissionClock:
    """Continuous vehicle seconds for a mission; safe to read from any thread."""

    def __init__(self, adapters: dict[str, VehicleAdapter], wall_clock: Callable[[], float]) -> None:
        self._adapters = adapters
        self._wall = wall_clock
        self._lock = threading.Lock()
        self._now: float | None = None
        self._ref: str | None = None
        self._reading: float | None = None
        self._rate = 1.0
        self._wall_at = 0.0

    @property
    def rate(self) -> float:
        """Vehicle seconds per wall second of the clock followed last."""
        return self._rate

    def now_s(self) -> float | None:
        """The mission's vehicle time now; None until a vehicle's clock is known."""
        with self._lock:
            wall = self._wall()
            readings = {}
            for vehicle in ROV_FIRST:
                link = self._adapters[vehicle].link
                readings[vehicle] = link.clock.now_s() if link.connected and link.clock.known else None
            ref = next((v for v in ROV_FIRST if readings[v] is not None), None)
            if self._now is None:
                if ref is None:
                    return None
                self._now = readings[ref]
            elif ref is not None and ref == self._ref and self._reading is not None:
                self._now += max(0.0, readings[ref] - self._reading)
            else:  # switching clocks, or none heard: carry on at the last rate
                self._now += max(0.0, (wall - self._wall_at) * self._rate)
            self._ref = ref
            self._reading = readings[ref] if ref is not None else None
            if ref is not None:
                self._rate = self._adapters[ref].link.clock.rate
            self._wall_at = wall
            return self._now
