"""One CPU core for one virtual-time flight, leased so that the flights on a machine spread over its cores.

A virtual-time flight (``hardware.virtual_time``) runs its threads one at a time, each handing the
clock to the next: every hand-over is one thread waking another. Across two cores a wake costs
the operating system about three times what it costs on one (measured on this project's 2-core
machine: 32 against 10 µs a switch, ``bench/virtual_flight.py``; some 19 000 switches a mission),
so the flight's threads are better kept on one core. Which core: the first of the process's
allowed cores that no other flight holds, each core's lease an advisory lock (``fcntl.flock``) on
a file of its own in the machine's temporary folder. The kernel lets go of it when the process
ends, however it ends, so a killed sweep leaves no core taken. When every core is held (more
flights than cores), or on a system without per-thread affinity, the flight is not pinned and
runs where the scheduler puts it.

Pinning changes only where the threads run, never their order: a flight's bytes are the same
pinned or not.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

try:
    import fcntl
except ImportError:  # not on Windows: no leases there
    fcntl = None  # type: ignore[assignment]

LEASE_FOLDER = Path(tempfile.gettempdir()) / f"coralguide-cores-{os.getuid() if hasattr(os, 'getuid') else 'user'}"


def can_pin() -> bool:
    """Whether this system can pin a thread to a core and lease one."""
    return fcntl is not None and hasattr(os, "sched_setaffinity") and hasattr(os, "sched_getaffinity")


class CoreLease:
    """The lease of one core (``core``: its number, None when none was free); ``pin_this_thread``
    pins the calling thread to it (the threads it then starts inherit the pin)."""

    def __init__(self, folder: Path = LEASE_FOLDER) -> None:
        self.folder = folder
        self.core: int | None = None
        self._fd: int | None = None

    def acquire(self) -> int | None:
        """Take the first free core of those this process may run on; None when all are held."""
        if self.core is not None or not can_pin():
            return self.core
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            allowed = sorted(os.sched_getaffinity(0))
        except OSError:
            return None
        if len(allowed) < 2:
            return None  # one core: nothing to spread over, nothing to gain
        for core in allowed:
            try:
                fd = os.open(self.folder / f"core-{core}.lock", os.O_RDWR | os.O_CREAT, 0o600)
            except OSError:
                return None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self._fd, self.core = fd, core
            return core
        return None

    def pin_this_thread(self) -> None:
        """Keep the calling thread on the leased core (nothing without a lease)."""
        if self.core is None:
            return
        try:
            os.sched_setaffinity(0, {self.core})  # on Linux, pid 0 is the calling thread alone
        except OSError:
            pass

    def release(self) -> None:
        """Give the core back (the threads pinned to it stay pinned: they are ending)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the file drops its flock
        self._fd, self.core = None, None

    def __enter__(self) -> "CoreLease":
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
