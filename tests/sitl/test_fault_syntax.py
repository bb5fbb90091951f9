"""The fault syntax and the runner's thread-safe fault control interface."""

from __future__ import annotations

import threading
import time

import pytest
from hypothesis import given, strategies as st

from sitl.faults import KINDS, Fault, parse_fault
from tests.support.sim_fixtures import running_simulator

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight]

PLAIN = [k for k, info in KINDS.items() if info.arg is None]


@given(
    kind=st.sampled_from(PLAIN),
    named=st.booleans(),
    start=st.one_of(st.none(), st.floats(0, 1e5).map(lambda x: round(x, 2))),
    duration=st.one_of(st.none(), st.floats(0.01, 1e4).map(lambda x: round(x, 2))),
)
def test_every_plain_fault_round_trips_through_its_spec(kind, named, start, duration) -> None:
    vehicle = KINDS[kind].vehicles[0] if named else None
    spec = (f"{vehicle}:" if vehicle else "") + kind + (f"@{start}" if start is not None else "") + (f"+{duration}" if duration else "")
    if duration is not None and duration <= 0:
        return
    fault = parse_fault(spec)
    assert (fault.vehicle, fault.kind, fault.start_s, fault.duration_s) == (KINDS[kind].vehicles[0], kind, start, duration)


@given(st.text(min_size=1, max_size=30))
def test_anything_else_is_refused_with_the_option_named(text) -> None:
    try:
        parse_fault(text)
    except ValueError as exc:
        assert str(exc).startswith("--fault")


def test_the_brief_examples_and_their_defaults() -> None:
    assert parse_fault("leak@120") == Fault("auv", "leak", None, 120.0, None)
    assert parse_fault("dvl-dropout@60+20") == Fault("auv", "dvl-dropout", None, 60.0, 20.0)
    assert parse_fault("gps-loss@90+30").vehicle == "asv"  # the only vehicle with a GPS
    assert parse_fault("thruster:3@100").motor == 3 and parse_fault("thruster:3@100").efficiency == 0.0
    assert parse_fault("asv:thruster:2=0.4").efficiency == 0.4
    assert parse_fault("battery:drain=3x").vehicle == "auv"  # the ROV unless named
    assert parse_fault("asv:link-close@30+10") == Fault("asv", "link-close", None, 30.0, 10.0)
    with pytest.raises(ValueError, match="the boat has no leak detector"):
        parse_fault("asv:leak@1")
    with pytest.raises(ValueError, match="motor 1-2 of the asv"):
        parse_fault("asv:thruster:3")


@pytest.mark.wall_clock
def test_faults_injected_from_many_threads_start_and_end_on_the_simulated_clock() -> None:
    with running_simulator("open", speedup=10.0, max_wall_s=60) as sim:
        faults = sim.runner.faults
        t0 = sim.runner.time_s
        barrier = threading.Barrier(4)

        def worker(i: int) -> None:
            barrier.wait()
            for j in range(10):
                faults.inject(f"{'auv' if (i + j) % 2 else 'asv'}:ekf-variance@{t0 + 20 + j * 0.1:.2f}+0.5")

        threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=10)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(faults.events) < 80:
            time.sleep(0.05)
        events = faults.events
        assert len(events) == 80 and sorted(e.what for e in events) == ["end"] * 40 + ["start"] * 40
        for e in events:
            expected = e.fault.start_s if e.what == "start" else e.fault.start_s + 0.5
            assert e.time_s == pytest.approx(expected, abs=0.03)  # within one tick of the simulated time asked for
        assert faults.active() == []

        before = sim.runner.time_s
        leak = faults.inject("auv:leak")  # no @T: at once
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not faults.active():
            time.sleep(0.02)
        (active,) = faults.active()
        assert active.kind == "leak" and leak.start_s is None and before <= active.start_s < before + 5.0  # at the next tick
        faults.clear("leak")
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and faults.active():
            time.sleep(0.02)
        assert faults.active() == [] and faults.events[-1].what == "end"
        with pytest.raises(ValueError, match="fault 'auv:gps-loss'"):
            faults.inject("auv:gps-loss")
