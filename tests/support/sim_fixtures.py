"""A running built-in simulator for tests: free loopback ports, its own thread, stops itself."""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

from coralguide.scenario import load_scenario
from sitl.runner import SimulatorConfig, SimulatorRunner, open_endpoints


@dataclass
class RunningSim:
    runner: SimulatorRunner
    urls: dict[str, str]  # vehicle -> client URL (tcp:127.0.0.1:PORT)
    ports: dict[str, int]


@contextmanager
def running_simulator(
    scenario: str = "bop", *, speedup: float = 5.0, max_wall_s: float = 60.0, fast_boot: bool = True, **config
) -> Iterator[RunningSim]:
    """The simulator on TCP servers at free ports, ticking in a background thread.

    The vehicles boot fast (``SimulatorConfig.fast_boot``) unless a test asks for the
    firmware's own start-up with ``fast_boot=False``.

    The thread stops when the block exits, or after ``max_wall_s`` whatever happens,
    so a failing test never leaves it running.
    """
    endpoints = open_endpoints({"asv": ["tcpin:127.0.0.1:0"], "auv": ["tcpin:127.0.0.1:0"]})
    runner = SimulatorRunner(load_scenario(scenario), endpoints, SimulatorConfig(speedup=speedup, fast_boot=fast_boot, **config))
    stop = threading.Event()
    timer = threading.Timer(max_wall_s, stop.set)
    timer.daemon = True
    thread = threading.Thread(target=runner.run, args=(stop.is_set,), daemon=True, name="coralguide-sim")
    timer.start()
    thread.start()
    try:
        yield RunningSim(
            runner,
            {v: endpoints[v][0].client_url for v in ("asv", "auv")},
            {v: endpoints[v][0].port for v in ("asv", "auv")},
        )
    finally:
        stop.set()
        timer.cancel()
        thread.join(timeout=10)
        runner.close()
