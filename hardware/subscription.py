"""A link's subscription: messages of some types in a bounded queue and/or a callback."""

from __future__ import annotations

import logging
from collections import deque
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.timebase import WALL, Timebase

log = logging.getLogger(__name__)

MessageCallback = Callable[[mavlink2.MAVLink_message, float], None]


class Subscription:
    """Messages of some types, kept in a bounded queue (oldest dropped and counted) and/or
    handed to a callback on the link's thread (keep it short; it must not block)."""

    def __init__(self, types: frozenset[str] | None, maxlen: int, callback: MessageCallback | None, any_system: bool,
                 *, timebase: Timebase = WALL) -> None:
        self.types = types
        self.any_system = any_system
        self._callback = callback
        self._queue: deque[tuple[mavlink2.MAVLink_message, float]] | None = deque(maxlen=maxlen) if maxlen > 0 else None
        self._cond = timebase.Condition()
        self._clock = timebase.monotonic
        self.dropped = 0
        self.active = True

    def wants(self, msg_type: str) -> bool:
        return self.active and (self.types is None or msg_type in self.types)

    def deliver(self, msg: mavlink2.MAVLink_message, wall_s: float) -> None:
        if self._callback is not None:
            try:
                self._callback(msg, wall_s)
            except Exception:  # noqa: BLE001 - one bad subscriber must not stop the link
                log.exception("subscriber callback failed on %s", msg.get_type())
        if self._queue is not None:
            with self._cond:
                if len(self._queue) == self._queue.maxlen:
                    self.dropped += 1
                self._queue.append((msg, wall_s))
                self._cond.notify_all()

    def get(self, timeout_s: float) -> tuple[mavlink2.MAVLink_message, float] | None:
        """The oldest queued message (and its receive time), waiting at most ``timeout_s``."""
        if self._queue is None:
            raise ValueError("this subscription has no queue (maxlen=0)")
        with self._cond:
            if not self._queue:
                self._cond.wait(timeout=max(0.0, timeout_s))
            return self._queue.popleft() if self._queue else None

    def wait_for(self, predicate: Callable[[mavlink2.MAVLink_message], bool], timeout_s: float) -> mavlink2.MAVLink_message | None:
        """The first queued message matching ``predicate`` within ``timeout_s`` (others are consumed)."""
        deadline = self._clock() + timeout_s
        while True:
            remaining = deadline - self._clock()
            if remaining <= 0:
                return None
            item = self.get(remaining)
            if item is not None and predicate(item[0]):
                return item[0]

    def cancel(self) -> None:
        self.active = False
