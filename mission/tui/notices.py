"""The console's notices: short messages on a line of its own, never drawn over the views.

Textual's toasts float over the bottom right of the screen, which at 80 x 24 is the top
view and the event log. The console keeps its notices here instead and shows the newest
one on the notice line (``widgets.NoticeBar``, between the top bars and the screens) until
it expires; the last ``history`` of them stay readable (``recent``). ``post`` is
thread-safe, as ``App.notify`` is.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

from rich.text import Text

SEVERITIES = ("information", "warning", "error")
DEFAULT_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class Notice:
    """One notice: ``severity`` information, warning or error; shown from ``posted_s`` until
    ``expires_s`` (wall seconds of the store's clock)."""

    seq: int
    message: str | Text
    title: str
    severity: str
    posted_s: float
    expires_s: float

    @property
    def plain(self) -> str:
        body = self.message.plain if isinstance(self.message, Text) else str(self.message)
        return f"{self.title}: {body}" if self.title else body


class Notices:
    """The newest notices, bounded; ``current()`` is the one to show now (or None)."""

    def __init__(self, *, history: int = 20, clock: Callable[[], float] = time.monotonic) -> None:
        self._lock = threading.Lock()
        self._clock = clock
        self._items: deque[Notice] = deque(maxlen=history)
        self._seq = 0

    def post(self, message: str | Text, *, title: str = "", severity: str = "information",
             timeout_s: float | None = None) -> Notice:
        """Show ``message`` for ``timeout_s`` wall seconds (default 5 s) from now."""
        severity = severity if severity in SEVERITIES else "information"
        now = self._clock()
        with self._lock:
            self._seq += 1
            notice = Notice(self._seq, message, title, severity, now,
                            now + (DEFAULT_TIMEOUT_S if timeout_s is None else max(0.0, float(timeout_s))))
            self._items.append(notice)
            return notice

    def current(self) -> Notice | None:
        """The newest notice that has not expired."""
        now = self._clock()
        with self._lock:
            for notice in reversed(self._items):
                if notice.expires_s > now:
                    return notice
            return None

    def recent(self) -> tuple[Notice, ...]:
        """The kept notices, newest first, expired or not."""
        with self._lock:
            return tuple(reversed(self._items))
