"""Virtual time: every thread of one simulated flight on one deterministic clock.

A ``VirtualTimebase`` is a ``hardware.timebase.Timebase`` whose clock is simulated. The threads
it starts (its *participants*: the simulator's loop, each link's reader, the executor, the run
log's feed, ...) run one at a time, each until it waits (``sleep``, ``Event.wait``,
``Condition.wait``, ``Thread.join``); the next to run is the first woken (FIFO), and when none
is, the clock jumps to the earliest time-out and wakes that waiter (ties: the earlier wait). So
the clock never waits for the computer: a flight runs as fast as the CPU allows, a time-out is
still a time-out in seconds of the flight, and the same inputs give the same interleaving, and
so the same bytes, on every run and machine.

Rules for code that runs on it (all of the ground side follows them, with any timebase):
every wait goes through the timebase; no lock is held across a wait; every wait is bounded or
woken by another participant. A flight that breaks them is reported, not hung: ``run`` raises
``VirtualTimeError`` when every participant waits with no time-out (a deadlock) or when one
runs for ``stall_s`` seconds of the computer's time without waiting (blocked outside the
timebase), with the culprit's stack.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import sys
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, TypeVar

from hardware.core_lease import CoreLease

T = TypeVar("T")
log = logging.getLogger(__name__)

# The Unix time at virtual second 0: fixed, so that stamps derived from it (run-log times,
# MAVLink2 signing timestamps) are the same on every run. 2026-01-01T00:00:00Z.
UNIX_AT_ZERO_S = 1_767_225_600
# How long [s of the computer's time] one participant may run without waiting before the flight is
# reported stalled. Long enough for the longest honest computation of a flight on a loaded machine:
# a replan whose searches all fail tries the boat at eight headings, each search up to its
# expansion limit (mission.executor.replan.REPLAN_MAX_EXPANSIONS).
STALL_S = 300.0


class VirtualTimeStopped(BaseException):
    """Raised in a participant's wait once its flight has ended: the thread unwinds and ends.
    A ``BaseException`` (as ``SystemExit``), so that ``except Exception`` loops do not swallow it."""


class VirtualTimeError(RuntimeError):
    """A virtual-time flight that cannot go on: a deadlock, or a thread blocked outside the timebase."""


@dataclass(eq=False)
class _Task:
    name: str
    resume: threading.Semaphore = field(default_factory=lambda: threading.Semaphore(0))
    token: int = 0  # bumped at every block and every wake: stale timer and waiter entries are ignored
    blocked: bool = True
    reason: str = "start"  # why it was last resumed: start, timeout, notify, stopped
    finished: bool = False
    joiners: list[tuple["_Task", int]] = field(default_factory=list)
    thread: threading.Thread | None = None
    result: Any = None
    error: BaseException | None = None


class VirtualTimebase:
    """A deterministic simulated clock [s] for a set of cooperating threads (see the module)."""

    virtual = True

    def __init__(self, *, start_s: float = 0.0, unix_at_zero_s: int = UNIX_AT_ZERO_S, stall_s: float = STALL_S,
                 wrap: Callable[[str, Callable[..., object]], Callable[..., object]] | None = None, pin: bool = True,
                 core_lease: CoreLease | None = None) -> None:
        """``wrap(name, target)``: what each participant runs instead of its target (a benchmark's
        per-thread profiler, say); None runs the targets as they are. ``pin``: keep the participants
        on one leased core while the flight runs (``hardware.core_lease``: their hand-overs are
        cheaper there; the order, and so the bytes, are the same either way); ``core_lease``: the
        lease to take (one on the machine's shared folder by default)."""
        self._wrap = wrap
        self._lease = (core_lease or CoreLease()) if pin else None
        self._now = float(start_s)
        self._unix_at_zero_ns = int(unix_at_zero_s) * 1_000_000_000
        self.stall_s = stall_s
        self._mutex = threading.Lock()
        self._local = threading.local()
        self._ready: deque[tuple[_Task, int, str]] = deque()
        self._timers: list[tuple[float, int, int, _Task]] = []
        self._order = itertools.count()
        self._tasks: list[_Task] = []
        self._running: _Task | None = None
        self._started = False
        self._closed = False
        self._deadlock: str | None = None
        self.switches = 0  # how many times a participant was resumed (a measure of the scheduling work)

    # ------------------------------------------------------------------ clocks

    def monotonic(self) -> float:
        return self._now

    def monotonic_ns(self) -> int:
        return int(round(self._now * 1e9))

    def time(self) -> float:
        return self.time_ns() / 1e9

    def time_ns(self) -> int:
        return self._unix_at_zero_ns + self.monotonic_ns()

    # ------------------------------------------------------------------ waiting

    def sleep(self, seconds: float) -> None:
        task = self._participant("sleep")
        self._block(task, self._now + max(0.0, float(seconds)), None)

    def Event(self) -> "_VirtualEvent":  # noqa: N802 - named as threading's
        return _VirtualEvent(self)

    def Condition(self, lock: Any = None) -> "_VirtualCondition":  # noqa: N802
        return _VirtualCondition(self, lock)

    def Thread(self, target: Callable[..., object], name: str, args: tuple = (), daemon: bool = True) -> "_VirtualThread":  # noqa: N802
        return _VirtualThread(self, self._wrap(name, target) if self._wrap else target, name, args)

    # ------------------------------------------------------------------ running a flight

    def run(self, main: Callable[[], T]) -> T:
        """Run ``main`` as a participant, with those started before it (they run first, in the
        order they were started), until it returns; then end the others (``VirtualTimeStopped``
        in their next wait) and return what ``main`` returned, or raise what it raised."""
        if self._started:
            raise RuntimeError("a VirtualTimebase runs one flight; make a new one for the next")
        if self._lease is not None:
            self._lease.acquire()
        try:
            return self._run(main)
        finally:
            if self._lease is not None:
                self._lease.release()

    @property
    def core(self) -> int | None:
        """The core this flight's threads are kept on while it runs; None: not pinned."""
        return None if self._lease is None else self._lease.core

    def _run(self, main: Callable[[], T]) -> T:
        thread = _VirtualThread(self, main, "virtual-main", (), main_thread=True)
        with self._mutex:
            self._started = True
        thread.start()
        task = thread.task
        switches, quiet_since = self.switches, time.monotonic()
        while not task.finished:
            assert task.thread is not None
            task.thread.join(0.5)
            if self._deadlock is not None:
                self._stop_all()
                raise VirtualTimeError(self._deadlock)
            if self.switches != switches:
                switches, quiet_since = self.switches, time.monotonic()
            elif time.monotonic() - quiet_since > self.stall_s and not task.finished:
                culprit = self._running
                where = _stack_of(culprit.thread) if culprit is not None and culprit.thread is not None else "(none running)"
                self._stop_all()
                raise VirtualTimeError(f"virtual time stalled: thread {culprit.name if culprit else '?'} ran {self.stall_s:.0f} s "
                                       f"of the computer's time without waiting through the timebase (a real lock, sleep or "
                                       f"socket?):\n{where}")
        assert task.thread is not None
        task.thread.join(5.0)
        if task.error is not None:
            raise task.error
        return task.result

    # ------------------------------------------------------------------ the scheduler (internal)

    def _participant(self, what: str) -> _Task:
        task = getattr(self._local, "task", None)
        if task is None:
            raise RuntimeError(f"{what} on a virtual timebase from {threading.current_thread().name!r}, which is not one of "
                               "its threads: start threads with timebase.Thread and run the flight with timebase.run")
        return task

    def _current(self) -> _Task | None:
        return getattr(self._local, "task", None)

    def _block(self, task: _Task, deadline: float | None, register: Callable[[_Task, int], bool] | None) -> str:
        """Wait until woken (``register`` puts the task where a waker finds it; False: no need to
        wait) or ``deadline``; hand the clock to the next participant meanwhile. The wake's reason."""
        with self._mutex:
            if self._closed:
                raise VirtualTimeStopped()
            task.token += 1
            token = task.token
            if register is not None and not register(task, token):
                task.token += 1
                return "notify"
            task.blocked = True
            if deadline is not None:
                heapq.heappush(self._timers, (deadline, next(self._order), token, task))
            self._dispatch()
        task.resume.acquire()
        if task.reason == "stopped":
            raise VirtualTimeStopped()
        return task.reason

    def _wake(self, task: _Task, token: int) -> None:
        """Make a waiting task ready (mutex held)."""
        if task.blocked and task.token == token:
            self._ready.append((task, token, "notify"))
            if self._running is None:
                self._dispatch()

    def _dispatch(self) -> None:
        """Resume the next participant (mutex held): the first ready, else the earliest time-out."""
        self._running = None
        if not self._started or self._closed:
            return
        while self._ready:
            task, token, reason = self._ready.popleft()
            if task.blocked and task.token == token:
                self._resume(task, reason)
                return
        while self._timers:
            deadline, _, token, task = heapq.heappop(self._timers)
            if task.blocked and task.token == token:
                self._now = max(self._now, deadline)
                self._resume(task, "timeout")
                return
        waiting = [t.name for t in self._tasks if t.blocked and not t.finished]
        if waiting:
            self._deadlock = (f"virtual time deadlock at {self._now:.3f} s: every thread waits with no time-out "
                              f"and none can wake another: {', '.join(waiting)}")

    def _resume(self, task: _Task, reason: str) -> None:
        task.blocked = False
        task.token += 1
        task.reason = reason
        self._running = task
        self._deadlock = None
        self.switches += 1
        task.resume.release()

    def _start(self, task: _Task) -> None:
        with self._mutex:
            if self._closed:
                raise RuntimeError("this virtual-time flight has ended; no thread can start on it")
            self._tasks.append(task)
            self._ready.append((task, task.token, "start"))
        assert task.thread is not None
        task.thread.start()
        with self._mutex:
            if self._running is None:
                self._dispatch()

    def _finish(self, task: _Task, main_thread: bool) -> None:
        with self._mutex:
            task.finished = True
            task.blocked = False
            for joiner, token in task.joiners:
                self._wake(joiner, token)
            task.joiners.clear()
            if main_thread:
                self._closed = True
            if self._running is task:
                self._dispatch()
        if main_thread:
            self._stop_all()

    def _stop_all(self) -> None:
        """End the flight: every waiting participant gets ``VirtualTimeStopped``."""
        with self._mutex:
            self._closed = True
            self._running = None
            for task in self._tasks:
                if task.blocked and not task.finished:
                    task.blocked = False
                    task.token += 1
                    task.reason = "stopped"
                    task.resume.release()


class _VirtualThread:
    """A participant: a real thread that runs only when the timebase resumes it."""

    def __init__(self, timebase: VirtualTimebase, target: Callable[..., object], name: str, args: tuple,
                 *, main_thread: bool = False) -> None:
        self._timebase = timebase
        self.name = name
        self.task = _Task(name)
        self._main = main_thread
        self.task.thread = threading.Thread(target=self._bootstrap, args=(target, args), name=name, daemon=True)

    def start(self) -> None:
        self._timebase._start(self.task)

    def _bootstrap(self, target: Callable[..., object], args: tuple) -> None:
        tb, task = self._timebase, self.task
        tb._local.task = task
        task.resume.acquire()
        if tb._lease is not None:
            tb._lease.pin_this_thread()  # first resumed: run() holds its lease by now
        try:
            if task.reason != "stopped":
                task.result = target(*args)
        except VirtualTimeStopped:
            pass
        except BaseException as exc:  # noqa: BLE001 - kept for run() (main) or logged as threading would
            task.error = exc
            if not self._main:
                log.error("virtual-time thread %s failed:\n%s", self.name, "".join(traceback.format_exception(exc)))
        finally:
            tb._finish(task, self._main)

    def join(self, timeout: float | None = None) -> None:
        tb, task = self._timebase, self.task
        current = tb._current()
        if current is None:  # the computer's own thread (the one that called run) waits in its own time
            assert task.thread is not None
            task.thread.join(timeout)
            return

        def register(waiter: _Task, token: int) -> bool:
            if task.finished:
                return False
            task.joiners.append((waiter, token))
            return True

        tb._block(current, None if timeout is None else tb._now + max(0.0, timeout), register)

    def is_alive(self) -> bool:
        return not self.task.finished


class _VirtualCondition:
    """``threading.Condition`` on virtual time (the lock is a real one: never held across a wait)."""

    def __init__(self, timebase: VirtualTimebase, lock: Any = None) -> None:
        self._timebase = timebase
        self._lock = lock if lock is not None else threading.RLock()
        self._waiters: list[tuple[_Task, int]] = []
        self.acquire = self._lock.acquire
        self.release = self._lock.release
        self._release_save = getattr(self._lock, "_release_save", self._lock.release)
        self._acquire_restore = getattr(self._lock, "_acquire_restore", lambda _saved: self._lock.acquire())

    def __enter__(self) -> bool:
        return self._lock.__enter__()

    def __exit__(self, *exc: object) -> None:
        self._lock.__exit__(*exc)

    def wait(self, timeout: float | None = None) -> bool:
        """Release the lock, wait for a notify or ``timeout`` [s], take the lock again; True if notified."""
        tb = self._timebase
        task = tb._participant("Condition.wait")

        def register(waiter: _Task, token: int) -> bool:
            self._waiters.append((waiter, token))
            return True

        saved = self._release_save()
        try:
            reason = tb._block(task, None if timeout is None else tb._now + max(0.0, timeout), register)
        finally:
            self._acquire_restore(saved)
        return reason == "notify"

    def wait_for(self, predicate: Callable[[], bool], timeout: float | None = None) -> bool:
        deadline = None if timeout is None else self._timebase.monotonic() + timeout
        result = predicate()
        while not result:
            remaining = None if deadline is None else deadline - self._timebase.monotonic()
            if remaining is not None and remaining <= 0:
                break
            self.wait(remaining)
            result = predicate()
        return result

    def notify(self, n: int = 1) -> None:
        tb = self._timebase
        with tb._mutex:
            while n > 0 and self._waiters:
                task, token = self._waiters.pop(0)
                if task.blocked and task.token == token:
                    tb._wake(task, token)
                    n -= 1

    def notify_all(self) -> None:
        self.notify(len(self._waiters))


class _VirtualEvent:
    """``threading.Event`` on virtual time."""

    def __init__(self, timebase: VirtualTimebase) -> None:
        self._cond = _VirtualCondition(timebase, threading.Lock())
        self._flag = False

    def is_set(self) -> bool:
        return self._flag

    def set(self) -> None:
        with self._cond:
            self._flag = True
            self._cond.notify_all()

    def clear(self) -> None:
        with self._cond:
            self._flag = False

    def wait(self, timeout: float | None = None) -> bool:
        with self._cond:
            if not self._flag:
                self._cond.wait(timeout)
            return self._flag


def _stack_of(thread: threading.Thread) -> str:
    frame = sys._current_frames().get(thread.ident or -1)
    return "".join(traceback.format_stack(frame)) if frame is not None else "(no stack)"
