"""For the sweep tests: the built-in simulator for a worker, and the small pond scenario.

``start_test_simulator`` is the composition root's simulator factory with one test set-up:
ArduSub's pilot-input and GCS failsafes (3 and 5 simulated seconds) are given 30 s, because
at the tests' high speed-up on the wall clock 3 s is a seventh of a wall second, and a CI machine shared with
other jobs can stall a process for that long; the sweep's own figures use the real ones. Module-level, so
that the pool's and Dask's worker processes can unpickle it (they inherit this sys.path).
"""

from __future__ import annotations

from pathlib import Path

POND = str(Path(__file__).parent / "data" / "pond.toml")
TEST_PARAMS = {"auv": {"FS_PILOT_TIMEOUT": 30.0, "FS_GCS_TIMEOUT": 30.0}}


def start_test_simulator(scenario: str, seed: int | None, config: dict, *, timebase=None, ugps: bool = False):
    """On the wall clock a child process (no DVL, bounded in time); in virtual time the composition root's.
    ``ugps``: it serves the Underwater GPS (HTTP, or in memory in virtual time)."""
    if timebase is not None and timebase.virtual:
        from coralguide.cli import _start_simulator

        return _start_simulator(scenario, seed, dict(config, params=TEST_PARAMS), timebase=timebase, ugps=ugps)
    from sitl.child import SimulatorChild, SimulatorSpec

    return SimulatorChild(SimulatorSpec(scenario, seed, dict(config, params=TEST_PARAMS), dvl=False, max_wall_s=300.0, ugps=ugps))
