"""A virtual-time flight's core lease (hardware.core_lease): flights on one machine each get a core
of their own while there are free ones, their threads are kept on it, and the order is the same."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from hardware.core_lease import CoreLease, can_pin
from hardware.virtual_time import VirtualTimebase

pytestmark = [pytest.mark.timeout(60), pytest.mark.skipif(not can_pin() or len(os.sched_getaffinity(0)) < 2,
                                                            reason="needs per-thread affinity and two cores")]
CORES = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []


def test_each_lease_takes_a_free_core_until_none_is_left_and_a_release_frees_it(tmp_path):
    leases = [CoreLease(tmp_path) for _ in CORES]
    assert [lease.acquire() for lease in leases] == CORES
    extra = CoreLease(tmp_path)
    assert extra.acquire() is None and extra.core is None, "every core held: not pinned"
    leases[0].release()
    assert extra.acquire() == CORES[0]
    for lease in [extra, *leases[1:]]:
        lease.release()


def test_a_process_that_ends_without_releasing_leaves_its_core_free(tmp_path):
    code = ("import sys; from pathlib import Path; from hardware.core_lease import CoreLease; "
            "lease = CoreLease(Path(sys.argv[1])); print(lease.acquire()); sys.stdout.flush(); import os; os._exit(0)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=30,
                         cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    assert out.stdout.strip() == str(CORES[0]), out.stderr
    with CoreLease(tmp_path) as lease:
        assert lease.core == CORES[0]


def _flight(tb: VirtualTimebase) -> tuple[list, dict, set]:
    seen: list[tuple[str, float]] = []
    affinity: dict[str, set[int]] = {}

    def ticker(name: str, period_s: float) -> None:
        affinity[name] = os.sched_getaffinity(0)
        for _ in range(5):
            tb.sleep(period_s)
            seen.append((name, round(tb.monotonic(), 6)))

    def main() -> None:
        threads = [tb.Thread(ticker, n, args=(n, p)) for n, p in (("a", 0.3), ("b", 0.5))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    tb.run(main)
    return seen, affinity, os.sched_getaffinity(0)


def test_a_pinned_flight_keeps_its_threads_on_its_core_and_interleaves_as_an_unpinned_one(tmp_path):
    held = CoreLease(tmp_path)
    assert held.acquire() == CORES[0], "another flight holds the first core"
    try:
        tb = VirtualTimebase(core_lease=CoreLease(tmp_path))
        pinned, affinity, caller = _flight(tb)
        assert affinity == {"a": {CORES[1]}, "b": {CORES[1]}}, "the participants on the free core"
        assert caller == set(CORES), "the thread that called run is not pinned"
        assert tb.core is None, "the lease is given back when the flight ends"
        free, free_affinity, _ = _flight(VirtualTimebase(pin=False))
        assert pinned == free and free_affinity["a"] == set(CORES)
    finally:
        held.release()
