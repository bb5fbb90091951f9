"""The vehicle's clock, as seen from the ground: its time since boot, estimated now.

Autopilots stamp their telemetry with ``time_boot_ms``. A simulator at ``--speedup K``
(ArduPilot SITL or the built-in one) runs that clock K times faster than the wall; a
real vehicle runs it at 1. ``VehicleClock`` fits ``vehicle_s = offset + rate * wall_s``
to the recent samples: the rate by least squares over a sliding window, the offset from
the least-delayed sample (the lower envelope of the transport latency). Everything that
must happen "every second" for the vehicle (GCS heartbeats, pilot input, the plan's
clock) is scheduled on it. A timestamp that goes back by more than ``reboot_jump_s``
is a reboot: the fit restarts and ``reboots`` counts it.

The wall clock is injected; nothing here reads a global clock.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Callable

import numpy as np

_MIN_RATE, _MAX_RATE = 0.01, 1000.0
_REFIT_EVERY = 16  # timestamps between least-squares fits of the rate (a fit per message costs more than the parse)
_EAGER_SAMPLES = 64  # ... but every timestamp is fitted at first, so the rate is known quickly after connecting


class VehicleClock:
    """Estimates a vehicle's boot time [s] at any wall time, from its timestamped telemetry."""

    def __init__(
        self,
        wall_clock: Callable[[], float],
        *,
        window_s: float = 3.0,
        max_samples: int = 200,
        reboot_jump_s: float = 1.0,
        rate_hint: float = 1.0,
    ) -> None:
        self._wall = wall_clock
        self._window_s = window_s
        self._reboot_jump_s = reboot_jump_s
        self._samples: deque[tuple[float, float]] = deque(maxlen=max_samples)
        self._rate = float(rate_hint)
        self._rate_hint = float(rate_hint)
        self._offset: float | None = None
        self._last_vehicle_s: float | None = None
        self._lock = threading.Lock()
        self._since_fit = 0
        self._seen = 0
        self.reboots = 0

    @property
    def known(self) -> bool:
        """True once at least one timestamp has been seen."""
        return self._offset is not None

    @property
    def rate(self) -> float:
        """Vehicle seconds per wall second (the simulator's speed-up; 1 on real hardware)."""
        return self._rate

    @property
    def last_vehicle_s(self) -> float | None:
        """The newest timestamp received [s since boot]."""
        return self._last_vehicle_s

    def observe(self, vehicle_s: float, wall_s: float | None = None) -> bool:
        """Take one timestamp (``wall_s``: when it was received). True if it marks a reboot."""
        wall_s = self._wall() if wall_s is None else wall_s
        with self._lock:
            rebooted = self._last_vehicle_s is not None and vehicle_s < self._last_vehicle_s - self._reboot_jump_s
            if rebooted:
                self.reboots += 1
                self._samples.clear()
                self._offset = None
                self._rate = self._rate_hint
                self._seen = 0
            if self._last_vehicle_s is not None and not rebooted and vehicle_s < self._last_vehicle_s:
                return False  # a reordered old sample: it says nothing new
            self._last_vehicle_s = vehicle_s
            self._samples.append((wall_s, vehicle_s))
            while self._samples and self._samples[0][0] < wall_s - self._window_s:
                self._samples.popleft()
            self._since_fit += 1
            self._seen += 1
            if self._offset is None or self._since_fit >= (_REFIT_EVERY if self._seen > _EAGER_SAMPLES else 1):
                self._refit()
                self._since_fit = 0
            else:  # between fits, only the offset's lower envelope moves (cheap)
                self._offset = max(self._offset, vehicle_s - self._rate * wall_s)
            return rebooted

    def _refit(self) -> None:
        samples = self._samples
        if len(samples) >= 3:
            wall = np.fromiter((s[0] for s in samples), float, len(samples))
            veh = np.fromiter((s[1] for s in samples), float, len(samples))
            span = wall[-1] - wall[0]
            if span > 0.2:
                slope = float(np.polyfit(wall - wall[0], veh, 1)[0])
                if np.isfinite(slope):
                    self._rate = min(_MAX_RATE, max(_MIN_RATE, slope))
            self._offset = float(np.max(veh - self._rate * wall))
        else:
            w, v = samples[-1]
            self._offset = v - self._rate * w

    def now_s(self, wall_s: float | None = None) -> float | None:
        """The vehicle's time since boot now (or at ``wall_s``); None before any timestamp."""
        with self._lock:
            if self._offset is None:
                return None
            wall_s = self._wall() if wall_s is None else wall_s
            return self._offset + self._rate * wall_s

    def wall_seconds(self, vehicle_seconds: float) -> float:
        """How many wall seconds ``vehicle_seconds`` of vehicle time take at the current rate."""
        return vehicle_seconds / self._rate
