"""One mission in virtual time: virtual seconds per wall second, where the CPU goes, and the bytes.

Flies the same plan, current and simulator seed three times in virtual time
(``hardware.virtual_time``): with its threads on one leased core (``hardware.core_lease``),
where the scheduler puts them, and with a profiler in every thread. It prints, for the first
two, the flight's virtual seconds per wall second and the wall time of one thread switch (and
the pinned flight's speed over the unpinned one's); for the profiled one, the CPU each thread
took (the simulator; the two link readers; the executor and its helpers; the event bus's
subscribers, the run log's feed among them) as shares of the whole, and the share of all of it
spent packing and parsing MAVLink (the time inside pymavlink's code, by cProfile in every
thread). Then it compares the three run logs topic by topic (count and a SHA-256 of every
message's log time and bytes): identical, or which topics differ.

    python bench/virtual_flight.py [--scenario bop] [--first auv] [--current 0.06,0.1,0]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from coralguide.cli import _start_simulator  # noqa: E402
from coralguide.planfile import parse_plan  # noqa: E402
from coralguide.planner import PlannerOptions, plan  # noqa: E402
from coralguide.scenario import load_scenario  # noqa: E402
from hardware.virtual_time import VirtualTimebase  # noqa: E402
from mission.executor.options import ExecutorOptions  # noqa: E402
from mission.flight import fly  # noqa: E402
from mission.executor.preflight import PreflightOptions  # noqa: E402
from mission.session import SessionOptions  # noqa: E402
from tests.support.log_digest import topic_digests  # noqa: E402



class ThreadProfiles:
    """Each participant's CPU seconds and cProfile, by thread group."""

    def __init__(self) -> None:
        self.cpu_s: dict[str, float] = defaultdict(float)
        self.profiles: list[cProfile.Profile] = []
        self._lock = threading.Lock()

    def wrap(self, name: str, target):
        group = _group(name)

        def run(*args):
            profile = cProfile.Profile()
            started = time.thread_time()
            profile.enable()
            try:
                return target(*args)
            finally:
                profile.disable()
                with self._lock:
                    self.cpu_s[group] += time.thread_time() - started
                    self.profiles.append(profile)
        return run

    def encoding_share(self) -> float:
        stats = pstats.Stats(self.profiles[0])
        for p in self.profiles[1:]:
            stats.add(p)
        total = sum(v[2] for v in stats.stats.values())  # tottime
        encoding = sum(v[2] for (path, _line, _func), v in stats.stats.items() if "pymavlink" in path)
        return encoding / total if total else 0.0


def _group(name: str) -> str:
    if name == "simulator":
        return "simulator"
    if name.startswith("mavlink-"):
        return "link readers"
    if name.startswith("bus-"):
        return "bus subscribers (run log feed)"
    return "executor and helpers"


def _fly(data, scenario: str, current, log: Path, wrap=None, pin: bool = True) -> tuple[float, float]:
    tb = VirtualTimebase(wrap=wrap, pin=pin)
    core = []
    options = ExecutorOptions(preflight=PreflightOptions(auv_registration="origin"), on_done="disarm")

    def flight():
        core.append(tb.core)
        config = {"speedup": 1.0, "current_ned": current, "seed": 0}
        with _start_simulator(scenario, None, config, timebase=tb) as sim:
            session = SessionOptions(asv=sim.endpoints.asv, auv=sim.endpoints.auv, asv_vehicle=data.asv_vehicle)
            outcome = fly(data, session, options, yes=True, progress=False, log_path=log, warn=lambda _t: None,
                          timebase=tb, transport_factory=sim.transport_factory)
        return outcome
    started = time.monotonic()
    outcome = tb.run(flight)
    wall = time.monotonic() - started
    print(f"  {outcome.result.state.value}: {outcome.result.reason}; {tb.monotonic():.1f} virtual s in {wall:.2f} wall s "
          f"= {tb.monotonic() / wall:.1f} virtual s per wall s; {tb.switches} thread switches; "
          + (f"its threads on core {core[0]}" if core and core[0] is not None else "not pinned"), flush=True)
    return tb.monotonic(), wall


def _switch_us(pin: bool, switches: int = 20_000) -> float:
    """Wall time of one hand-over between two participants that do nothing else [µs]."""
    tb = VirtualTimebase(pin=pin)

    def ticker(offset_s: float) -> None:
        tb.sleep(offset_s)
        for _ in range(switches // 2):
            tb.sleep(0.002)  # the other's deadline falls between two of this one's: every wake is a switch

    def main() -> None:
        a, b = tb.Thread(ticker, "a", args=(0.0,)), tb.Thread(ticker, "b", args=(0.001,))
        a.start(), b.start()
        a.join(), b.join()

    started = time.perf_counter()
    tb.run(main)
    return 1e6 * (time.perf_counter() - started) / tb.switches


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="bop")
    p.add_argument("--first", default="auv")
    p.add_argument("--current", default="0.06,0.1,0")
    args = p.parse_args()
    current = tuple(float(x) for x in args.current.split(","))
    data = parse_plan(plan(load_scenario(args.scenario), PlannerOptions(first_vehicle=args.first)).plan, args.scenario)
    with tempfile.TemporaryDirectory() as scratch:
        print(f"{args.scenario}, {args.first.upper()} first, current {current} m/s, plan {data.t_s[-1]:.1f} s; without profiling, "
              "its threads on one leased core (hardware.core_lease), then where the scheduler puts them:")
        _, pinned = _fly(data, args.scenario, current, Path(scratch) / "a.mcap")
        _, free = _fly(data, args.scenario, current, Path(scratch) / "c.mcap", pin=False)
        print(f"  pinned to one core: {free / pinned:.2f}x the speed of the unpinned flight; one thread switch "
              f"{_switch_us(True):.1f} µs pinned, {_switch_us(False):.1f} µs not (two threads that only hand over)")
        print("again (the second log), with a profiler in every thread (slower):")
        profiles = ThreadProfiles()
        _fly(data, args.scenario, current, Path(scratch) / "b.mcap", wrap=profiles.wrap)
        total = sum(profiles.cpu_s.values())
        print(f"CPU by thread group (of {total:.2f} s, profiled):")
        for group, cpu in sorted(profiles.cpu_s.items(), key=lambda kv: -kv[1]):
            print(f"  {group:32s} {cpu:6.2f} s  {100 * cpu / total:5.1f} %")
        print(f"  MAVLink packing and parsing (inside pymavlink, all threads): {100 * profiles.encoding_share():.1f} % of the profiled time")
        a, b, c = (topic_digests(Path(scratch) / f"{x}.mcap") for x in "abc")
        differ = sorted(t for t in set(a) | set(b) | set(c) if not a.get(t) == b.get(t) == c.get(t))
        mavlink = sum(n for t, (n, _) in a.items() if t.count("/") == 3 and t.startswith("/mavlink/"))
        print(f"the three run logs (pinned, unpinned, profiled): {len(a)} topics, {mavlink} raw MAVLink frames; "
              + ("identical, topic by topic (log times and bytes)" if not differ else f"DIFFER in {', '.join(differ)}"))


if __name__ == "__main__":
    main()
