"""The virtual timebase: threads on one deterministic clock (hardware.virtual_time)."""

from __future__ import annotations

import threading

import pytest

from hardware.virtual_time import VirtualTimebase, VirtualTimeError

pytestmark = pytest.mark.timeout(60)


def test_sleeps_interleave_by_their_virtual_deadlines_and_take_no_wall_time():
    tb = VirtualTimebase()
    seen: list[tuple[str, float]] = []

    def ticker(name: str, period_s: float, count: int) -> None:
        for _ in range(count):
            tb.sleep(period_s)
            seen.append((name, round(tb.monotonic(), 6)))

    def main() -> float:
        a, b = tb.Thread(ticker, "a", args=("a", 0.3, 4)), tb.Thread(ticker, "b", args=("b", 0.5, 3))
        a.start(), b.start()
        a.join(), b.join()
        return tb.monotonic()

    assert tb.run(main) == pytest.approx(1.5)
    assert seen == [("a", 0.3), ("b", 0.5), ("a", 0.6), ("a", 0.9), ("b", 1.0), ("a", 1.2), ("b", 1.5)]


def test_a_condition_wakes_its_waiter_at_the_notifier_s_time_and_times_out_in_virtual_seconds():
    tb = VirtualTimebase()
    cond = tb.Condition()
    box: list[int] = []
    times: dict[str, float] = {}

    def producer() -> None:
        tb.sleep(2.0)
        with cond:
            box.append(1)
            cond.notify_all()

    def main() -> None:
        tb.Thread(producer, "producer").start()
        with cond:
            notified = cond.wait(10.0)
        times["notified"] = tb.monotonic()
        assert notified and box == [1]
        with cond:
            notified = cond.wait(3.0)
        times["timed_out"] = tb.monotonic()
        assert not notified

    tb.run(main)
    assert times == {"notified": 2.0, "timed_out": 5.0}


def test_an_event_set_by_another_thread_and_a_join_with_a_time_out():
    tb = VirtualTimebase()
    event = tb.Event()
    out: dict[str, object] = {}

    def setter() -> None:
        tb.sleep(1.0)
        event.set()
        tb.sleep(100.0)

    def main() -> None:
        worker = tb.Thread(setter, "setter")
        worker.start()
        out["set"] = event.wait(5.0)
        out["at"] = tb.monotonic()
        worker.join(2.0)
        out["alive_after_join"] = worker.is_alive()
        out["joined_at"] = tb.monotonic()

    tb.run(main)
    assert out == {"set": True, "at": 1.0, "alive_after_join": True, "joined_at": 3.0}


def test_the_same_program_gives_the_same_interleaving_every_run():
    def one_run() -> list[str]:
        tb = VirtualTimebase()
        cond = tb.Condition()
        log: list[str] = []

        def worker(name: str) -> None:
            for i in range(20):
                with cond:
                    log.append(f"{name}{i}@{tb.monotonic():.2f}")
                    cond.notify_all()
                    cond.wait(0.07 if name == "x" else 0.05)

        def main() -> None:
            threads = [tb.Thread(worker, n, args=(n,)) for n in "xyz"]
            for t in threads:
                t.start()
            for t in threads:
                t.join()

        tb.run(main)
        return log

    first = one_run()
    assert len(first) == 60
    assert all(one_run() == first for _ in range(5))


def test_threads_still_waiting_when_the_flight_ends_are_ended():
    tb = VirtualTimebase()
    ended = threading.Event()

    def forever() -> None:
        try:
            while True:
                tb.sleep(1.0)
        finally:
            ended.set()

    def main() -> float:
        tb.Thread(forever, "forever").start()
        tb.sleep(10.5)
        return tb.monotonic()

    assert tb.run(main) == 10.5
    assert ended.wait(5.0)


def test_a_deadlock_is_reported_with_the_threads_that_wait():
    tb = VirtualTimebase()

    def main() -> None:
        tb.Event().wait()  # nobody will ever set it

    with pytest.raises(VirtualTimeError, match="deadlock.*virtual-main"):
        tb.run(main)


def test_a_thread_blocked_outside_the_timebase_is_reported_with_its_stack():
    tb = VirtualTimebase(stall_s=1.0)
    real = threading.Event()

    def main() -> None:
        real.wait(30.0)  # a real wait: the clock cannot advance

    with pytest.raises(VirtualTimeError, match="stalled.*virtual-main"):
        tb.run(main)
    real.set()


def test_a_failure_in_the_flight_is_raised_by_run():
    tb = VirtualTimebase()

    def main() -> None:
        tb.sleep(1.0)
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        tb.run(main)


def test_waiting_from_a_thread_that_is_not_a_participant_is_refused():
    tb = VirtualTimebase()
    with pytest.raises(RuntimeError, match="not one of its threads"):
        tb.sleep(1.0)
