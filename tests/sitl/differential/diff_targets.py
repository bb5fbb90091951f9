"""The simulators the differential steps are played against, and playing them.

``builtin``: this project's simulator (``sitl.runner``) in a thread, its realistic start-up,
the ROV booted on the surface above its start as real SITL boots it; ``sitl``: the real
ArduSub and ArduRover binaries on their own physics (``vectored``, ``motorboat``);
``sitl-json``: the same binaries on this project's world through the JSON bridge. All run
the ``open`` scenario at the same nominal speed-up. ``play_target`` starts one, plays each
vehicle's sequence of steps on its own link (both vehicles at once, in two threads) and
returns every step's ``Answer``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from coralguide.scenario import load_scenario
from diff_link import ProbeLink
from diff_scenarios import VEHICLES, Scenario as DiffScenario, sequence
from diff_steps import Answer, Budget, play
from sitl.ardupilot.launcher import SITL_DIR_ENV, PairOptions
from sitl.ardupilot.params import Physics
from sitl.child import SimulatorChild, SimulatorSpec

WORLD = Path(__file__).parent / "world.toml"  # open water, the ROV starting on the surface
SPEEDUP = float(os.environ.get("CORALGUIDE_DIFF_SPEEDUP", "10"))
SYSIDS = {"auv": 1, "asv": 2}
PHYSICS = {"sitl": Physics.BUILTIN, "sitl-json": Physics.JSON}


@dataclass
class TargetRun:
    """Every answer of one target, by step id, with how long it took (wall s)."""

    target: str
    answers: dict[str, Answer]
    wall_s: float
    vehicle_s: dict[str, float]
    notes: list[str]


def sitl_dir() -> Path | None:
    folder = os.environ.get(SITL_DIR_ENV)
    return Path(folder) if folder else None


@contextmanager
def _builtin(speedup: float, max_wall_s: float) -> Iterator[dict[str, str]]:
    """The built-in simulator in a child process of its own (as real SITL is a process of its
    own): the harness's threads and the simulator's never share an interpreter."""
    spec = SimulatorSpec(str(WORLD), config={"speedup": speedup, "fast_boot": False}, dvl=False, max_wall_s=max_wall_s)
    with SimulatorChild(spec) as child:
        assert child.endpoints is not None
        yield {"auv": child.endpoints.auv, "asv": child.endpoints.asv}


def _real_child(target: str, world: str, speedup: float, workdir: str, conn: Any, stop: Any) -> None:
    """Runs in a child process: both binaries (and with JSON physics this project's world and
    its bridge, whose 400 Hz physics then has an interpreter of its own) until ``stop``."""
    from coralguide.scenario import load_scenario as load
    from sitl.ardupilot.session import start_ardupilot

    try:
        folder = sitl_dir()
        assert folder is not None
        session = start_ardupilot(folder, load(world), physics=PHYSICS[target], workdir=workdir,
                                  options=PairOptions(speedup=speedup, ready_timeout_s=120.0))
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    parent = os.getppid()
    with session:
        conn.send(("ready", {"auv": session.auv_url, "asv": session.asv_url}))
        failure = None
        while not stop.wait(0.5) and os.getppid() == parent:
            try:
                session.check()
            except Exception as exc:  # noqa: BLE001
                failure = f"{type(exc).__name__}: {exc}"
                break
        conn.send(("stopped", failure))


@contextmanager
def _real(target: str, speedup: float, workdir: Path) -> Iterator[dict[str, str]]:
    """Real SITL for ``target`` in a child process (``_real_child``); its URLs."""
    if sitl_dir() is None:
        raise RuntimeError(f"target {target} needs {SITL_DIR_ENV}")
    ctx = mp.get_context("spawn")
    parent_conn, child_conn = ctx.Pipe()
    stop = ctx.Event()
    process = ctx.Process(target=_real_child, args=(target, str(WORLD), speedup, str(workdir), child_conn, stop),
                          name=f"diff-{target}", daemon=True)
    process.start()
    try:
        if not parent_conn.poll(180.0):
            raise RuntimeError(f"{target}: the SITL binaries did not start within 180 s")
        kind, payload = parent_conn.recv()
        if kind != "ready":
            raise RuntimeError(f"{target}: could not start: {payload}")
        yield payload
    finally:
        stop.set()
        process.join(timeout=30.0)
        if process.is_alive():
            process.kill()
            process.join(timeout=10.0)


def _play_vehicle(url: str, vehicle: str, origin: tuple[float, float, float], steps: list, budget: Budget,
                  answers: dict[str, Answer], clock: dict[str, float]) -> None:
    link = ProbeLink(url, SYSIDS[vehicle], origin, sub=vehicle == "auv", speedup=budget.speedup)
    link.open()
    try:
        for step in steps:
            answers[step.id] = play(link, step, budget)
    finally:
        clock[vehicle] = link.time_s
        link.close()


def play_target(target: str, scenarios: list[DiffScenario], *, speedup: float = SPEEDUP,
                max_wall_s: float = 900.0, workdir: Path | None = None) -> TargetRun:
    """Start ``target``, play both vehicles' sequences on it at once and return the answers."""
    scenario = load_scenario(WORLD)
    origin = (scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m)
    budget = Budget(speedup)
    answers: dict[str, Answer] = {}
    clock: dict[str, float] = {}
    notes: list[str] = []
    wall0 = time.monotonic()
    if target == "builtin":
        started = _builtin(speedup, max_wall_s)
    else:
        started = _real(target, speedup, workdir or Path(tempfile.mkdtemp(prefix="coralguide-diff-")))
    with started as urls:
        threads = []
        for vehicle in VEHICLES:
            steps = sequence(scenarios, vehicle, target)
            if not steps:
                continue
            thread = threading.Thread(target=_play_vehicle, name=f"diff-{target}-{vehicle}", daemon=True,
                                      args=(urls[vehicle], vehicle, origin, steps, budget, answers, clock))
            thread.start()
            threads.append(thread)
        for thread in threads:
            thread.join(timeout=max_wall_s)
            if thread.is_alive():
                notes.append(f"{thread.name} still running after {max_wall_s:g} s wall")
    return TargetRun(target, answers, time.monotonic() - wall0, clock, notes)


def _target_process(target: str, folder: str, speedup: float, workdir: str | None, conn: Any) -> None:
    """Runs in a child process: play ``target`` and send back its run (or the error)."""
    from diff_scenarios import load_all

    parent = os.getppid()

    def orphaned() -> None:  # never outlive the test run (this process may not be a daemon: it has children)
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(3)

    threading.Thread(target=orphaned, daemon=True, name="diff-orphan-watch").start()
    try:
        run = play_target(target, load_all(Path(folder)), speedup=speedup,
                          workdir=None if workdir is None else Path(workdir))
        conn.send(("run", run))
    except Exception as exc:  # noqa: BLE001 - reported to the parent
        conn.send(("error", f"{type(exc).__name__}: {exc}"))


def play_targets(targets: list[str], folder: Path, *, speedup: float = SPEEDUP, workdir: Path | None = None,
                 timeout_s: float = 1200.0) -> dict[str, TargetRun | Exception]:
    """``play_target`` for each of ``targets`` at the same time, each in a process of its own
    (its ground-station threads then never wait for another's, and each simulator is a
    process of its own too); every judgement is in simulated time. The run of each target,
    or the exception that stopped it."""
    ctx = mp.get_context("spawn")
    started = []
    for target in targets:
        parent_conn, child_conn = ctx.Pipe(duplex=False)
        where = None if workdir is None else str(workdir / target)
        process = ctx.Process(target=_target_process, args=(target, str(folder), speedup, where, child_conn),
                              name=f"diff-play-{target}", daemon=False)
        process.start()
        started.append((target, process, parent_conn))
    deadline = time.monotonic() + timeout_s
    out: dict[str, TargetRun | Exception] = {}
    for target, process, conn in started:
        try:
            if conn.poll(max(1.0, deadline - time.monotonic())):
                kind, payload = conn.recv()
                out[target] = payload if kind == "run" else RuntimeError(payload)
            else:
                out[target] = TimeoutError(f"{target} did not finish within {timeout_s:g} s wall")
        except EOFError:
            out[target] = RuntimeError(f"{target}: the process ended without an answer (exit code {process.exitcode})")
        finally:
            process.join(timeout=30.0)
            if process.is_alive():
                process.kill()
                process.join(timeout=10.0)
    return out
