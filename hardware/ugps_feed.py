"""A bounded background poller of the Underwater GPS: the ROV's fixes as they come.

    feed = UgpsFeed(UgpsClient(url), rate_hz=4.0, on_fix=handle, depth_source=rov_depth,
                    clock=vehicle_clock.now_s)
    feed.start()
    ...
    feed.close()                                 # stops within one request timeout

Each cycle (every ``1 / rate_hz`` s) the thread sends the external depth (``depth_source()``:
``(depth_m, temperature_c)`` or None when unknown; the Locator A1 gives no position without
it), then reads ``/position/global`` and ``/position/acoustic/filtered``. A fix is delivered to
``on_fix`` when both say it is valid (global fix_quality > 0 with an hdop, acoustic
``position_valid``) and its acoustic position differs from the last one delivered: the
topside updates at 1-4 Hz and a poll between updates sees the same answer again (counted as
a stale repeat, not a fix).

A ``UgpsFix`` carries the global position, the depth (the acoustic z), the horizontal 1-sigma
(the acoustic std: the global position has none of its own), the time it was received on the
injected clock and the latency stated for it (``latency_s``, what the device does not say:
the acoustic round and its filter; ``measured_s`` = received - latency is the time it
describes). ``fix_to_plan_ne`` maps it into the plan frame through ``hardware.frames``.

Nothing raises into the caller's thread: request failures and callback errors are counted
(``counters``) with the last message; ``on_fix`` runs on the feed's thread, keep it short.
The thread, its pacing and its stop come from ``timebase`` (``hardware.timebase``: the computer's
by default, or a virtual-time flight's, whose rules it follows).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from hardware.frames import GeodeticLike, GeoPoint, geodetic_to_plan
from hardware.timebase import WALL, ThreadLike, Timebase
from hardware.ugps import LocatorGlobal, LocatorRelative, UgpsClient, UgpsError

DEFAULT_LATENCY_S = 0.5  # acoustic round trip, processing and the device's filter (UGPS G2, order of magnitude)
DepthSource = Callable[[], "tuple[float, float] | None"]


@dataclass(frozen=True)
class UgpsFix:
    """One new position of the ROV's locator.

    ``lat_deg``/``lon_deg``: WGS84; ``depth_m``: below the sea surface (the acoustic z);
    ``horizontal_std_m``: 1-sigma per horizontal axis (the device's acoustic std, m);
    ``received_s``: when the feed read it, on its clock; ``latency_s``: how much older the
    position is than that; ``relative``: the acoustic-frame position it came with.
    """

    lat_deg: float
    lon_deg: float
    depth_m: float
    horizontal_std_m: float
    received_s: float
    latency_s: float
    relative: LocatorRelative

    @property
    def measured_s(self) -> float:
        """The time the position describes, on the feed's clock: received - latency."""
        return self.received_s - self.latency_s


def fix_to_plan_ne(fix: UgpsFix, plan_origin: GeodeticLike) -> np.ndarray:
    """(2,) plan-frame north, east (m) of ``fix`` (pymap3d through ``hardware.frames``)."""
    ned = geodetic_to_plan(GeoPoint(fix.lat_deg, fix.lon_deg, plan_origin.alt_m), plan_origin)
    return ned[:2].copy()


@dataclass(frozen=True)
class UgpsFeedCounters:
    """What the feed has done (a snapshot). ``invalid``: polls answered with no valid fix
    (no acoustic position, no GPS, no depth); ``stale_repeats``: the same fix again."""

    polls: int = 0
    fixes: int = 0
    invalid: int = 0
    stale_repeats: int = 0
    failures: int = 0
    depth_sent: int = 0
    depth_failures: int = 0
    depth_missing: int = 0  # cycles where depth_source had no depth to send
    callback_errors: int = 0
    last_error: str = ""


class UgpsFeed:
    """Polls one topside at ``rate_hz`` on a daemon thread (see the module docstring).

    ``on_fix(fix)``: called with each new valid fix. ``depth_source()``: the ROV's depth and
    water temperature to send each cycle, or None (no depth is sent). ``clock``: seconds,
    monotonic (the vehicle's clock if fixes go into a filter running on it; default the
    timebase's). ``latency_s``: stated on every fix. ``timebase``: the thread's, its pacing's and
    its stop's (default the computer's).
    """

    def __init__(self, client: UgpsClient, *, rate_hz: float = 4.0, on_fix: Callable[[UgpsFix], None],
                 depth_source: DepthSource | None = None, clock: Callable[[], float] | None = None,
                 latency_s: float = DEFAULT_LATENCY_S, pace: Callable[[], float] | None = None,
                 timebase: Timebase = WALL) -> None:
        if not 0.1 <= rate_hz <= 20.0:
            raise ValueError(f"rate_hz {rate_hz}: poll the Underwater GPS at 0.1-20 Hz (it updates at 1-4 Hz)")
        if latency_s < 0:
            raise ValueError("latency_s must not be negative")
        self.client = client
        self.rate_hz = float(rate_hz)
        self.latency_s = float(latency_s)
        self._on_fix = on_fix
        self._depth_source = depth_source
        self._timebase = timebase
        self._clock = clock if clock is not None else timebase.monotonic
        self._pace = pace  # clock seconds per timebase second (a simulator's speed-up): polls keep rate_hz on the clock
        self._stop = timebase.Event()
        self._thread: ThreadLike | None = None
        self._lock = threading.Lock()
        self._counters = UgpsFeedCounters()
        self._latest: UgpsFix | None = None
        self._last_key: tuple[float, ...] | None = None

    # ------------------------------------------------------------------ public

    def start(self) -> "UgpsFeed":
        if self._thread is not None:
            raise RuntimeError("UgpsFeed already started")
        self._thread = self._timebase.Thread(self._run, "ugps-feed")
        self._thread.start()
        return self

    def close(self, timeout_s: float | None = None) -> None:
        """Stop the thread; waits at most ``timeout_s`` (default: one request timeout + 1 s)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(self.client.timeout_s + 1.0 if timeout_s is None else timeout_s)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def counters(self) -> UgpsFeedCounters:
        with self._lock:
            return self._counters

    @property
    def latest(self) -> UgpsFix | None:
        """The last fix delivered, or None."""
        with self._lock:
            return self._latest

    def poll_once(self) -> UgpsFix | None:
        """One cycle on the caller's thread (what the thread does each period): the new fix
        delivered, or None. Never raises."""
        self._send_depth()
        received = self._clock()  # before the reads: the answer is at least this old
        try:
            located = self.client.locator_global()
            relative = self.client.locator_acoustic(filtered=True)
        except UgpsError as exc:
            self._bump(failures=1, polls=1, last_error=str(exc))
            return None
        if not (located.valid and relative.valid):
            self._bump(invalid=1, polls=1)
            return None
        key = (relative.x_m, relative.y_m, relative.z_m, relative.std_m)  # a new acoustic round, not a new GPS second
        if key == self._last_key:
            self._bump(stale_repeats=1, polls=1)
            return None
        self._last_key = key
        fix = _fix(located, relative, received, self.latency_s)
        with self._lock:
            self._latest = fix
        self._bump(fixes=1, polls=1)
        try:
            self._on_fix(fix)
        except Exception as exc:  # noqa: BLE001 - a callback must not stop the feed
            self._bump(callback_errors=1, last_error=f"on_fix: {type(exc).__name__}: {exc}")
        return fix

    def __enter__(self) -> "UgpsFeed":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ thread

    def _run(self) -> None:
        now = self._timebase.monotonic
        next_s = now()
        while not self._stop.is_set():
            self.poll_once()
            pace = self._pace() if self._pace is not None else 1.0
            next_s += 1.0 / (self.rate_hz * min(max(pace, 0.1), 100.0))
            delay = next_s - now()
            if delay < 0:  # a slow request: do not burst to catch up
                next_s, delay = now(), 0.0
            self._stop.wait(delay)

    def _send_depth(self) -> None:
        if self._depth_source is None:
            return
        try:
            reading = self._depth_source()
        except Exception as exc:  # noqa: BLE001
            self._bump(depth_failures=1, last_error=f"depth_source: {type(exc).__name__}: {exc}")
            return
        if reading is None:
            self._bump(depth_missing=1)
            return
        try:
            self.client.send_external_depth(float(reading[0]), float(reading[1]))
        except (UgpsError, ValueError) as exc:
            self._bump(depth_failures=1, last_error=str(exc))
            return
        self._bump(depth_sent=1)

    def _bump(self, *, last_error: str | None = None, **increments: int) -> None:
        with self._lock:
            c = self._counters
            changes: dict[str, object] = {k: getattr(c, k) + v for k, v in increments.items()}
            if last_error is not None:
                changes["last_error"] = last_error
            self._counters = replace(c, **changes)  # type: ignore[arg-type]


def _fix(located: LocatorGlobal, relative: LocatorRelative, received_s: float, latency_s: float) -> UgpsFix:
    return UgpsFix(located.lat_deg, located.lon_deg, relative.z_m, relative.std_m, received_s, latency_s, relative)
