"""Stopping a sweep (Ctrl-C): once, the runs in flight finish and nothing new starts; twice,
they are dropped; either way every finished row is kept. The driver is exercised on a
backend of threads whose runs end when the test lets them."""

import concurrent.futures as cf
import threading

from mission.sweep.spec import SweepOptions, draw_runs
from mission.sweep.sweep import StopRequest, run_sweep

SPECS = draw_runs(SweepOptions(scenarios=("open",), runs=10))


class GatedBackend:
    """Runs on threads; each run waits until ``release`` lets one more finish."""

    description = "threads"

    def __init__(self, slots=2, fail_index=None):
        self.slots = slots
        self.submitted = []
        self.gate = threading.Semaphore(0)
        self.dropped = None
        self._pool = cf.ThreadPoolExecutor(slots)
        self._fail = fail_index

    def _run(self, spec):
        if not self.gate.acquire(timeout=30):
            raise TimeoutError("never released")
        if spec.index == self._fail:
            raise RuntimeError("worker died")
        return {"run": spec.index, "seed": spec.seed, "outcome": "completed", "passed": True}

    def submit(self, spec):
        self.submitted.append(spec.index)
        return self._pool.submit(self._run, spec)

    def wait_any(self, futures, timeout_s):
        return list(cf.wait(futures, timeout=timeout_s, return_when=cf.FIRST_COMPLETED)[0])

    def outcome(self, future):
        return future.result()

    def release(self, n=1):
        for _ in range(n):
            self.gate.release()

    def close(self, *, drop_in_flight=False):
        self.dropped = drop_in_flight
        if drop_in_flight:
            self.release(self.slots)  # let the test's threads end
        self._pool.shutdown(wait=True)


def _sweep_in_thread(backend, stop):
    rows, out = [], {}
    thread = threading.Thread(target=lambda: out.setdefault("result", run_sweep(SPECS, backend, on_row=rows.append, stop=stop, poll_s=0.02)))
    thread.start()
    return thread, rows, out


def _wait_for(condition, timeout_s=10.0):
    event = threading.Event()
    for _ in range(int(timeout_s / 0.01)):
        if condition():
            return True
        event.wait(0.01)
    return False


def test_all_runs_finish_with_slots_in_flight_at_most():
    backend, stop = GatedBackend(slots=3), StopRequest()
    thread, rows, out = _sweep_in_thread(backend, stop)
    for done in range(10):
        assert _wait_for(lambda: len(backend.submitted) == min(10, done + 3))
        backend.release()
        assert _wait_for(lambda: len(rows) == done + 1)
    thread.join(10)
    assert sorted(r["run"] for r in rows) == list(range(10)) and backend.submitted == list(range(10))
    assert not out["result"].interrupted and out["result"].not_started == 0 and backend.dropped is False


def test_one_stop_lets_the_runs_in_flight_finish_and_starts_no_more():
    backend, stop = GatedBackend(slots=2), StopRequest()
    thread, rows, out = _sweep_in_thread(backend, stop)
    assert _wait_for(lambda: len(backend.submitted) == 2)
    backend.release()
    assert _wait_for(lambda: len(rows) == 1 and len(backend.submitted) == 3)
    stop.request()
    backend.release(2)  # the two in flight finish
    thread.join(10)
    assert not thread.is_alive()
    result = out["result"]
    assert sorted(r["run"] for r in rows) == [0, 1, 2]
    assert backend.submitted == [0, 1, 2], "nothing new started after the stop"
    assert result.interrupted and result.dropped == [] and result.not_started == 7


def test_a_second_stop_drops_the_runs_in_flight_and_keeps_the_finished():
    backend, stop = GatedBackend(slots=2), StopRequest()
    thread, rows, out = _sweep_in_thread(backend, stop)
    assert _wait_for(lambda: len(backend.submitted) == 2)
    backend.release()
    assert _wait_for(lambda: len(rows) == 1 and len(backend.submitted) == 3)
    stop.request()
    stop.request()
    thread.join(10)
    assert not thread.is_alive(), "a second stop does not wait for the runs in flight"
    result = out["result"]
    assert len(rows) == 1 and result.dropped == sorted(set(backend.submitted) - {rows[0]["run"]})
    assert backend.dropped is True and result.not_started == 7


def test_a_run_whose_worker_failed_still_has_a_row():
    backend, stop = GatedBackend(slots=2, fail_index=4), StopRequest()
    thread, rows, out = _sweep_in_thread(backend, stop)
    backend.release(10)
    thread.join(10)
    failed = [r for r in rows if r["run"] == 4]
    assert len(rows) == 10 and failed and failed[0]["outcome"] == "error" and "worker died" in failed[0]["reason"]
    assert failed[0]["replay"].startswith("coralguide demo open --seed 4 ")


def test_a_backend_that_breaks_ends_the_sweep_keeping_what_finished():
    class BreakingBackend(GatedBackend):
        def submit(self, spec):
            if len(self.submitted) == 3:
                raise RuntimeError("A process in the process pool was terminated abruptly")
            return super().submit(spec)

    backend, stop = BreakingBackend(slots=2), StopRequest()
    thread, rows, out = _sweep_in_thread(backend, stop)
    backend.release(3)
    thread.join(10)
    assert not thread.is_alive()
    result = out["result"]
    assert sorted(r["run"] for r in rows) == [0, 1, 2] and "terminated abruptly" in result.backend_error
    assert result.not_started == 7
