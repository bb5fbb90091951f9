"""The sweep's progress: runs done of all, failures so far, time left (tqdm's estimate).

On a terminal, one bar redrawn in place; elsewhere (a log file, CI) one line per finished
run, so a background sweep's log says what happened and when.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, TextIO

from tqdm import tqdm

from mission.sweep.summary import failure_kinds


class SweepProgress:
    """Counts finished runs; ``already``/``failed_already`` are those a resumed sweep found on file."""

    def __init__(self, total: int, *, already: int = 0, failed_already: int = 0, stream: TextIO | None = None,
                 bar: bool | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.stream = stream or sys.stderr
        self.total, self.done, self.failures = total, already, failed_already
        self._clock = clock
        self._started, self._already = clock(), already
        use_bar = bar if bar is not None else bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = tqdm(total=total, initial=already, file=self.stream, unit="run", dynamic_ncols=True, smoothing=0.1) if use_bar else None
        self._show_postfix()

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failures += 0 if row.get("passed") or row.get("outcome") == "plan-failed" else 1
        if self._bar is not None:
            self._bar.update(1)
            self._show_postfix()
        else:
            verdict = "passed" if row.get("passed") else ("FAILED: " + "; ".join(failure_kinds(row)))
            print(f"[{self.done}/{self.total}] run {row.get('run')} {row.get('scenario')} {row.get('first')} first, "
                  f"current {row.get('current_speed_m_s', 0):.2f} m/s: {verdict} ({row.get('elapsed_s') or 0:.0f} s); "
                  f"failures {self.failures}; {self.eta_text()} left", file=self.stream, flush=True)

    def eta_s(self) -> float | None:
        """Wall seconds left at this session's rate (None before the first run ends)."""
        new = self.done - self._already
        if new <= 0:
            return None
        return (self._clock() - self._started) / new * (self.total - self.done)

    def eta_text(self) -> str:
        eta = self.eta_s()
        return "?" if eta is None else tqdm.format_interval(eta)

    def note(self, text: str) -> None:
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def _show_postfix(self) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(f"failures {self.failures}", refresh=True)
