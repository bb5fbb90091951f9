"""The time a ground station lives in: its clocks, sleeps, waits and threads, from one object.

Everything on the ground side that reads a clock, sleeps, waits for another thread or starts
one takes a ``Timebase``. ``WALL`` is the computer's: ``time.monotonic``, ``time.sleep`` and
``threading``'s events, conditions and threads, what a flight at the tank or at sea runs on.
``hardware.virtual_time.VirtualTimebase`` is a simulated flight's: the same calls on one
deterministic clock that advances only when every thread of the flight waits (docs/testing.md).

Code written against a ``Timebase`` behaves the same on both, provided that every wait goes
through it (a ``time.sleep`` or a ``threading.Event`` of its own would block a virtual flight's
clock) and no lock is held across a wait.
"""

from __future__ import annotations

import threading
import time as _time
from typing import Any, Callable, Protocol, TypeVar

T = TypeVar("T")


class EventLike(Protocol):
    def set(self) -> None: ...
    def clear(self) -> None: ...
    def is_set(self) -> bool: ...
    def wait(self, timeout: float | None = None) -> bool: ...


class ConditionLike(Protocol):
    def __enter__(self) -> bool: ...
    def __exit__(self, *exc: object) -> None: ...
    def wait(self, timeout: float | None = None) -> bool: ...
    def notify(self, n: int = 1) -> None: ...
    def notify_all(self) -> None: ...


class ThreadLike(Protocol):
    name: str

    def start(self) -> None: ...
    def join(self, timeout: float | None = None) -> None: ...
    def is_alive(self) -> bool: ...


class Timebase(Protocol):
    """Clocks [s], sleeps and the synchronisation primitives of one flight."""

    virtual: bool  # True when the clock is simulated (a virtual-time flight), not the computer's

    def monotonic(self) -> float: ...
    def monotonic_ns(self) -> int: ...
    def time(self) -> float: ...
    def time_ns(self) -> int: ...
    def sleep(self, seconds: float) -> None: ...
    def Event(self) -> EventLike: ...  # noqa: N802 - named as threading's
    def Condition(self, lock: Any = None) -> ConditionLike: ...  # noqa: N802
    def Thread(self, target: Callable[..., object], name: str, args: tuple = (), daemon: bool = True) -> ThreadLike: ...  # noqa: N802
    def run(self, main: Callable[[], T]) -> T: ...


class WallTimebase:
    """The computer's clocks and ``threading``: what every flight against real vehicles uses."""

    virtual = False

    monotonic = staticmethod(_time.monotonic)
    monotonic_ns = staticmethod(_time.monotonic_ns)
    time = staticmethod(_time.time)
    time_ns = staticmethod(_time.time_ns)
    sleep = staticmethod(_time.sleep)

    @staticmethod
    def Event() -> threading.Event:  # noqa: N802
        return threading.Event()

    @staticmethod
    def Condition(lock: Any = None) -> threading.Condition:  # noqa: N802
        return threading.Condition(lock)

    @staticmethod
    def Thread(target: Callable[..., object], name: str, args: tuple = (), daemon: bool = True) -> threading.Thread:  # noqa: N802
        return threading.Thread(target=target, name=name, args=args, daemon=daemon)

    @staticmethod
    def run(main: Callable[[], T]) -> T:
        """Run ``main`` here and now (a virtual timebase runs it as its first thread)."""
        return main()


WALL = WallTimebase()
