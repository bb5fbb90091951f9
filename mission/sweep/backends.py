"""Where the runs execute: a process pool on this machine, or an existing Dask cluster.

Both backends take the same picklable ``task(spec) -> row`` and offer the same four calls
(``submit``, ``wait_any``, ``outcome``, ``close``); ``mission.sweep.sweep`` keeps ``slots``
runs in flight, so stopping a sweep never leaves a queue of runs to drain. Each run starts
its own simulator child process on free loopback ports, so runs never share a port.

The pool's workers ignore SIGINT: a Ctrl-C at the terminal reaches the whole process
group, and it is the sweep (in the parent) that decides what happens to the runs in flight
(and their simulators, which inherit the ignored signal).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import signal
from typing import Any, Callable, Protocol

from mission.sweep.spec import RunSpec

Task = Callable[[RunSpec], dict]


class Backend(Protocol):
    slots: int
    description: str

    def submit(self, spec: RunSpec) -> Any: ...
    def wait_any(self, futures: list[Any], timeout_s: float) -> list[Any]: ...
    def outcome(self, future: Any) -> dict:  # the row, or raises what the task raised
        ...
    def close(self, *, drop_in_flight: bool = False) -> None: ...


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolBackend:
    """``workers`` processes on this machine (``concurrent.futures``, spawn start method)."""

    def __init__(self, task: Task, workers: int | None = None) -> None:
        self.slots = workers or os.cpu_count() or 1
        if self.slots < 1:
            raise ValueError(f"--workers {workers}: must be at least 1")
        self.description = f"process pool of {self.slots} worker{'s' if self.slots != 1 else ''}"
        self._task = task
        self._pool = cf.ProcessPoolExecutor(max_workers=self.slots, mp_context=mp.get_context("spawn"), initializer=_ignore_sigint)

    def submit(self, spec: RunSpec) -> cf.Future:
        return self._pool.submit(self._task, spec)

    def wait_any(self, futures: list[cf.Future], timeout_s: float) -> list[cf.Future]:
        done, _ = cf.wait(futures, timeout=timeout_s, return_when=cf.FIRST_COMPLETED)
        return list(done)

    def outcome(self, future: cf.Future) -> dict:
        return future.result()

    def close(self, *, drop_in_flight: bool = False) -> None:
        if drop_in_flight:
            # A run cannot be interrupted from outside its process: end the workers (their
            # simulators notice their parent is gone and stop). Python 3.14 has a public call.
            terminate = getattr(self._pool, "terminate_workers", None)
            if terminate is not None:
                terminate()
            else:
                for process in list(getattr(self._pool, "_processes", {}).values()):
                    process.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)


def _dask_task(task: Task, spec: RunSpec) -> dict:
    """A run on a Dask worker. Dask's nanny starts its workers as daemonic processes, which
    multiprocessing forbids to have children; the run's simulator is a child that ends by
    itself when its parent goes (``sitl.child``), so that guard is lifted for this process."""
    process = mp.current_process()
    if process.daemon:
        process._config["daemon"] = False  # noqa: SLF001 - the flag behind Process.daemon of the running process
    return task(spec)


class DaskBackend:
    """An existing Dask distributed cluster (``--dask ADDRESS``, or a ``distributed.Client``).
    One run per worker thread; every worker needs this package installed."""

    def __init__(self, task: Task, address: Any, *, connect_timeout_s: float = 30.0) -> None:
        try:
            from distributed import Client
        except ImportError as exc:
            raise RuntimeError("--dask needs Dask distributed: pip install 'coralguide[dask]'") from exc
        self._own = not isinstance(address, Client)
        self._client = Client(address, timeout=connect_timeout_s) if self._own else address
        threads = sum(self._client.nthreads().values())
        if threads < 1:
            raise RuntimeError(f"--dask {address}: the cluster has no workers")
        self.slots = threads
        self.description = f"Dask cluster at {self._client.scheduler.address} ({len(self._client.nthreads())} workers, {threads} threads)"
        self._task = task
        self._submitted: list[Any] = []

    def submit(self, spec: RunSpec):
        future = self._client.submit(_dask_task, self._task, spec, key=f"coralguide-{spec.name}", pure=False, retries=0)
        self._submitted = [f for f in self._submitted if not f.done()] + [future]
        return future

    def wait_any(self, futures: list[Any], timeout_s: float) -> list[Any]:
        from distributed import wait

        try:
            done, _ = wait(futures, timeout=timeout_s, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        return list(done)

    def outcome(self, future) -> dict:
        return future.result()

    def close(self, *, drop_in_flight: bool = False) -> None:
        """Dropped runs are cancelled; Dask cannot interrupt a task already running, so those
        finish on their workers and their rows are not kept."""
        unfinished = [f for f in self._submitted if not f.done()]
        if drop_in_flight and unfinished:
            self._client.cancel(unfinished)
        if self._own:
            self._client.close()
