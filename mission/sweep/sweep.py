"""Driving a sweep: keep every slot of a backend busy, stream rows into the table, stop cleanly.

``run_sweep`` submits runs as slots free up (never more than the backend's ``slots`` in
flight), appends each finished row to the table at once and updates the progress. A
``StopRequest`` (Ctrl-C, via ``install_sigint``) asked once stops submitting and lets the
runs in flight finish; asked twice it drops them (their rows are lost, everything finished
is kept). A task that raised (a worker died) still gives a row, outcome ``error``; a backend
that cannot take more runs (a broken pool, a lost cluster) ends the sweep like a stop.
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

from mission.sweep.backends import Backend
from mission.sweep.flight import base_row
from mission.sweep.spec import RunSpec


class StopRequest:
    """How many times stopping was asked (thread- and signal-safe)."""

    def __init__(self) -> None:
        self.count = 0
        self._event = threading.Event()

    def request(self) -> None:
        self.count += 1
        self._event.set()

    @property
    def requested(self) -> bool:
        return self._event.is_set()


def install_sigint(stop: StopRequest) -> Callable[[], None]:
    """Ctrl-C asks ``stop`` instead of raising; returns the call that puts the old handler back."""
    previous = signal.signal(signal.SIGINT, lambda _sig, _frame: stop.request())
    return lambda: signal.signal(signal.SIGINT, previous)


@dataclass
class SweepResult:
    rows: list[dict[str, Any]] = field(default_factory=list)   # this session's finished rows, in finishing order
    dropped: list[int] = field(default_factory=list)            # runs in flight when the sweep was stopped hard
    not_started: int = 0
    interrupted: bool = False
    backend_error: str | None = None                           # why no more runs could be started
    wall_s: float = 0.0

    @property
    def missions_per_minute(self) -> float | None:
        return 60.0 * len(self.rows) / self.wall_s if self.wall_s > 0 and self.rows else None


def run_sweep(specs: Iterable[RunSpec], backend: Backend, *, on_row: Callable[[dict], None],
              stop: StopRequest | None = None, note: Callable[[str], None] = lambda _t: None,
              poll_s: float = 0.25, clock: Callable[[], float] = time.monotonic) -> SweepResult:
    """Fly ``specs`` on ``backend``; ``on_row`` gets each finished row (the table, the progress)."""
    stop = stop or StopRequest()
    queue = list(specs)
    queue.reverse()  # pop() from the end = run order
    result = SweepResult()
    in_flight: dict[Any, RunSpec] = {}
    started = clock()
    noted = 0
    try:
        while True:
            if stop.count != noted:
                noted = stop.count
                if noted == 1 and in_flight:
                    note(f"stopping: {len(in_flight)} run(s) in flight finish first (Ctrl-C again to drop them)")
                result.interrupted = True
            if stop.count >= 2:
                result.dropped = sorted(spec.index for spec in in_flight.values())
                break
            while not stop.requested and queue and len(in_flight) < backend.slots and result.backend_error is None:
                spec = queue[-1]
                try:
                    in_flight[backend.submit(spec)] = spec
                except Exception as exc:  # noqa: BLE001 - a broken pool or a lost cluster: keep what finished
                    result.backend_error = f"{type(exc).__name__}: {exc}"
                    note(f"cannot start run {spec.index} ({result.backend_error}): no new runs")
                    break
                queue.pop()
            if not in_flight:
                break
            for future in backend.wait_any(list(in_flight), poll_s):
                spec = in_flight.pop(future)
                try:
                    row = backend.outcome(future)
                except Exception as exc:  # noqa: BLE001 - the worker itself failed; the run still gets a row
                    row = dict(base_row(spec), outcome="error", reason=f"worker failed: {type(exc).__name__}: {exc}")
                result.rows.append(row)
                on_row(row)
    finally:
        result.not_started = len(queue)
        result.wall_s = clock() - started
        backend.close(drop_in_flight=bool(in_flight))
    return result
