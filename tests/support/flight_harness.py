"""Flying a planned scenario with the executor against the built-in simulator, for the tests.

By default a flight runs in virtual time (``hardware.virtual_time``): the simulator is a
thread of the flight on in-memory pipes, every wait on one deterministic clock, as fast as
the CPU goes and the same on every run. ``clock="wall"`` runs the simulator in a child
process (as ``coralguide demo`` runs it) on free loopback ports, what the tests of sockets
and timing need; optional ``LoopbackProxy`` links between the executor and each vehicle let
a test cut one (wall clock only). The UGPS is served either way: over HTTP on the wall
clock, in memory (``hardware.ugps_memory``) in virtual time. The flight is recorded (``mission.recording``) and judged by ``coralguide analyze``'s
analysis of that run log, from the simulator's ground truth (SIM_STATE), and by the
simulator's own collision counters, never by what the executor believes.
"""

from __future__ import annotations

import gc
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from dataclasses import dataclass, field, replace
from typing import Callable, Iterator

from coralguide.planfile import PlanData, parse_plan
from coralguide.planner import PlannerOptions, plan
from coralguide.scenario import load_scenario
from tests.support.loopback_proxy import LoopbackProxy
from mission.events import EventBus, MissionEvent, MissionSnapshot
from mission.executor.mission_executor import MissionExecutor
from mission.executor.options import ExecutorOptions, MissionResult
from mission.executor.preflight import PreflightOptions
from mission.session import SessionOptions, VehicleSession
from logs.analysis import analyze
from logs.rundata import load_mcap
from mission.recording import record_run, run_metadata
from hardware.memory_transport import MemoryPipes
from hardware.timebase import WALL
from hardware.transport import open_transport
from hardware.ugps_memory import MemoryUgpsTransport
from hardware.virtual_time import VirtualTimebase
from sitl.child import SimulatorChild, SimulatorSpec
from sitl.in_process import InProcessSimulator

DEFAULT_OPTIONS = ExecutorOptions(preflight=PreflightOptions(auv_registration="origin"), on_done="disarm", unattended_hold_s=20.0)
# For tests in which the operator resumes a hold themself: nobody aborts for them meanwhile.
OPERATOR_OPTIONS = replace(DEFAULT_OPTIONS, unattended_hold_s=None)


def planned(scenario: str, first: str | None = None, *, asv_vehicle: str | None = None) -> PlanData:
    result = plan(load_scenario(scenario, asv_vehicle=asv_vehicle), PlannerOptions(first_vehicle=first))
    return parse_plan(result.plan, f"{scenario}-{first or 'default'}")


@dataclass
class Flight:
    plan: PlanData
    result: MissionResult
    analysis: dict
    events: list[MissionEvent]
    snapshots: list[MissionSnapshot]
    sim_summary: dict
    executor: MissionExecutor
    proxies: dict[str, LoopbackProxy] = field(default_factory=dict)
    log_dropped: int = 0  # items the recorder's bounded queue dropped

    def contacts(self) -> tuple[list[str], list[str]]:
        """The simulator's contact reports (collisions, seabed, snags: its STATUSTEXTs) from before
        the executor began arming, and from then on, as the run log's analysis splits them
        (``logs.contacts``). A disarmed boat drifts in a current during preflight, and may touch
        an obstacle before the mission has moved anything."""
        reports = self.analysis["contacts"]
        return [c["text"] for c in reports["before_arming"]], [c["text"] for c in reports["in_flight"]]

    def assert_no_contact_in_flight(self) -> None:
        """Nothing touched anything once arming began, and every contact the simulator counted is
        one it reported before (so the reports are complete)."""
        before, during = self.contacts()
        assert not during, f"contacts during the mission: {during}"
        counted = sum(int(self.sim_summary.get(k, 0)) for k in ("collisions", "seabed_contacts", "tether_snags"))
        assert counted == len(before), f"the simulator counted {counted} contacts, reported {before}"

    @property
    def truth(self) -> dict:
        """The analysis by the simulator's ground truth (``coralguide analyze --json``'s sources.truth)."""
        return self.analysis["sources"]["truth"]

    def texts(self, kind: str | None = None) -> list[str]:
        return [e.text for e in self.events if kind is None or e.kind == kind]


@contextmanager
def simulator(scenario: str, *, speedup: float, current=None, params=None, max_wall_s: float = 240.0,
              fast_boot: bool = True, links: tuple[str, ...] = (), asv_vehicle: str | None = None,
              radio: bool = False, ugps: bool = False, world: dict | None = None, timebase=WALL) -> Iterator:
    """The built-in simulator: a child process on loopback sockets, or on a virtual ``timebase``
    a thread of the flight on in-memory pipes (its ``transport_factory`` opens them)."""
    world = dict(world or {})
    gnss = {"ugps_gnss_sigma_m": world.pop("ugps_gnss_sigma_m")} if "ugps_gnss_sigma_m" in world else {}
    config = {"speedup": speedup, "current_ned": current, "fast_boot": fast_boot, **world}
    if asv_vehicle is not None:
        config["asv_vehicle"] = asv_vehicle
    if params:
        config["params"] = params
    if links:
        config["links"] = tuple(links)
    spec = SimulatorSpec(scenario, None, config, dvl=False, max_wall_s=max_wall_s, radio=radio, ugps=ugps, **gnss)
    if timebase.virtual:
        pipes = MemoryPipes(("asv", "auv", "radio"), timebase)
        sim = InProcessSimulator(spec, pipes.pipes, clock=timebase.monotonic, sleep=timebase.sleep, thread=timebase.Thread,
                                 transport_factory=pipes.transport_factory,
                                 ugps_transport=lambda handle: MemoryUgpsTransport(handle, timebase))
    else:
        sim = SimulatorChild(spec)
    sim.start()
    try:
        yield sim
    finally:
        sim.stop()


def fly_scenario(scenario: str, *, first: str | None = None, data: PlanData | None = None, speedup: float = 20.0,
                 current=None, params=None, options: ExecutorOptions = DEFAULT_OPTIONS, proxied: tuple[str, ...] = (),
                 during: Callable[[MissionExecutor, dict[str, LoopbackProxy], list[MissionSnapshot]], None] | None = None,
                 confirm: Callable[[str, str], bool] = lambda gate, q: True, timeout_s: float = 200.0,
                 log_path: Path | None = None, stop_on_hold: bool = False, links: tuple[str, ...] = (),
                 session: dict | None = None, radio: bool = False, ugps: bool = False, world: dict | None = None,
                 fast_boot: bool = True, clock: str | None = None) -> Flight:
    """Plan (unless ``data`` is given), simulate, fly, record, analyse. ``during`` runs on its
    own thread while the mission flies (to cut a link, send operator commands). With
    ``stop_on_hold`` a hold before the plan's end stops the executor at once (the test fails
    on the result, with the reason, instead of waiting for an operator who will not come).
    ``links``: the simulator's impaired links (``--link`` specs); ``session``: more
    ``SessionOptions`` fields (a signing key, the link rate); ``radio``: both vehicles on one
    simulated radio (``sitl.radio``), flown over one ``--link`` (``proxied=("link",)`` cuts it);
    ``ugps``: the simulator serves the Water Linked UGPS API and the executor uses it; ``world``:
    more ``SimulatorConfig`` fields (``estimation_error``, ``seed``, ...); ``fast_boot`` False: the
    firmware's start-up (tens of seconds, the vehicles drifting meanwhile). ``clock``: "virtual" or
    "wall"; by default virtual unless the flight needs sockets (``proxied``) or a real thread beside
    it (``during``). ``speedup`` is the wall clock's."""
    data = data or planned(scenario, first)
    if clock is None:
        clock = "wall" if proxied or during is not None else "virtual"
    if clock == "virtual" and (proxied or during is not None):
        raise ValueError("a virtual-time flight has no sockets to proxy and no real thread for `during`")
    timebase = VirtualTimebase() if clock == "virtual" else WALL

    @contextmanager
    def vehicles():
        with simulator(scenario, speedup=speedup, current=current, params=params, links=links, asv_vehicle=data.asv_vehicle,
                       radio=radio, ugps=ugps, world=world, fast_boot=fast_boot, timebase=timebase) as sim:
            urls = {"link": sim.endpoints.radio} if radio else {"asv": sim.endpoints.asv, "auv": sim.endpoints.auv}
            if sim.endpoints.ugps_url is not None:
                urls["ugps"] = sim.endpoints.ugps_url
            yield urls, lambda: sim.summary or {}, sim.transport_factory, sim.ugps_transport

    return fly_on(vehicles, data, options=options, proxied=proxied, during=during, confirm=confirm, timeout_s=timeout_s,
                  log_path=log_path, stop_on_hold=stop_on_hold, session=session, timebase=timebase)


def fly_on(vehicles, data: PlanData, *, options: ExecutorOptions = DEFAULT_OPTIONS, proxied: tuple[str, ...] = (),
           during=None, confirm: Callable[[str, str], bool] = lambda gate, q: True, timeout_s: float = 200.0,
           log_path: Path | None = None, stop_on_hold: bool = False, session: dict | None = None, timebase=WALL) -> Flight:
    """Fly ``data`` on whatever ``vehicles()`` starts: a context manager yielding the connection
    URLs (``asv`` and ``auv``, or one ``link`` carrying both), a function giving the simulator's
    summary once it stopped and optionally the transport factory of its in-memory pipes (on a
    virtual ``timebase``; ``timeout_s`` is then in virtual seconds) and its UGPS transport (with a
    ``ugps`` URL among the URLs: None for HTTP)."""
    # The suite's heap so far (hundreds of thousands of objects) is frozen out of the garbage
    # collector: a full collection over it pauses this process for ~0.3 s, which at a
    # speed-up of 5-10 is seconds of vehicle time without a GCS heartbeat (a fresh
    # `coralguide fly` process has no such heap).
    gc.collect()
    gc.freeze()
    try:
        with tempfile.TemporaryDirectory() as scratch:
            path = log_path or Path(scratch) / "run.mcap"
            return timebase.run(lambda: _fly(vehicles, data, options, proxied, during, confirm, timeout_s, path, session or {},
                                             stop_on_hold, timebase))
    finally:
        gc.unfreeze()


def _fly(vehicles, data, options, proxied, during, confirm, timeout_s, log_path, session_extra, stop_on_hold, timebase) -> Flight:
    events: list[MissionEvent] = []
    snapshots: list[MissionSnapshot] = []
    bus = EventBus(timebase=timebase)
    bus.subscribe("test", on_event=events.append, on_snapshot=snapshots.append)
    executor_box: list[MissionExecutor] = []
    if stop_on_hold:  # on the bus's thread: the flight's own time, in either clock
        bus.subscribe("stop-on-hold", on_snapshot=lambda snapshot: _stop_if_held(executor_box, snapshot))
    with vehicles() as (endpoints, summary_of, *pipes):
        transport_factory = pipes[0] if pipes and pipes[0] is not None else open_transport
        ugps_transport = pipes[1] if len(pipes) > 1 else None
        urls = dict(endpoints)
        if "ugps" in urls:
            session_extra = {**session_extra, "ugps": urls.pop("ugps")}
        proxies = {v: LoopbackProxy(int(urls[v].rsplit(":", 1)[1])) for v in proxied}
        for v, proxy in proxies.items():
            urls[v] = proxy.url
        try:
            connections = {"link": urls["link"]} if "link" in urls else {"asv": urls["asv"], "auv": urls["auv"]}
            with VehicleSession(SessionOptions(**connections, **{"asv_vehicle": data.asv_vehicle, **session_extra}), data.origin,
                                timebase=timebase, transport_factory=transport_factory, ugps_transport=ugps_transport) as session:
                problems = session.setup_signing()
                assert not problems, problems
                executor = MissionExecutor(session.adapters, data, options=options, bus=bus, confirm=confirm)
                executor_box.append(executor)
                _, recorder_feed = record_run(bus, log_path, data, metadata=run_metadata(data, command_line=["tests"]),
                                              parameters=lambda: executor.preflight_parameters)
                executor.attach_frames()
                if session.ugps is not None:
                    executor.attach_ugps(session.ugps)
                helper = None
                if during is not None:
                    helper = threading.Thread(target=during, args=(executor, proxies, snapshots), daemon=True)
                    helper.start()
                worker = timebase.Thread(executor.run, "executor")
                worker.start()
                worker.join(timeout_s)
                if worker.is_alive():
                    executor.stop()
                    worker.join(20)
                if helper is not None:
                    helper.join(5)
        finally:
            for proxy in proxies.values():
                proxy.stop()
    bus.close()
    assert executor.result is not None, "the executor did not finish"
    analysis = analyze(load_mcap(log_path)).summary
    return Flight(data, executor.result, analysis, events, snapshots, summary_of(), executor, proxies, recorder_feed.dropped)


def _stop_if_held(executor_box: list, snapshot: MissionSnapshot) -> None:
    """A hold before the plan's end stops the executor (the test fails on its reason, at once)."""
    if executor_box and snapshot.state.value == "holding" and snapshot.plan_time_s < snapshot.plan_duration_s - 1e-6:
        executor_box[0].stop()


def wait_for_state(snapshots: list[MissionSnapshot], state: str, timeout_s: float, *, after_plan_s: float = 0.0) -> bool:
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if snapshots and snapshots[-1].state.value == state and snapshots[-1].plan_time_s >= after_plan_s:
            return True
        time.sleep(0.02)
    return False
