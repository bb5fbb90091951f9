"""Flying a planned scenario with the executor against the built-in simulator, for the tests.

The simulator runs in a child process (as ``coralguide demo`` runs it) on free loopback
ports; optional ``LoopbackProxy`` links between the executor and each vehicle let a test cut
one. The flight is judged by the simulator's ground truth (SIM_STATE, through ``TruthJudge``)
and its own collision counters, never by what the executor believes.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Iterator

from coralguide.planfile import PlanData, parse_plan
from coralguide.planner import PlannerOptions, plan
from coralguide.scenario import load_scenario
from loopback_proxy import LoopbackProxy
from mission.events import EventBus, MissionEvent, MissionSnapshot
from mission.executor import ExecutorOptions, MissionExecutor, MissionResult
from mission.flight import plan_origin
from mission.preflight import PreflightOptions
from mission.session import SessionOptions, VehicleSession
from mission.truth import TruthJudge
from sitl.child import SimulatorChild, SimulatorSpec

DEFAULT_OPTIONS = ExecutorOptions(preflight=PreflightOptions(auv_registration="origin"), on_done="disarm")


def planned(scenario: str, first: str | None = None) -> PlanData:
    result = plan(load_scenario(scenario), PlannerOptions(first_vehicle=first))
    return parse_plan(result.plan, f"{scenario}-{first or 'default'}")


@dataclass
class Flight:
    plan: PlanData
    result: MissionResult
    judge: TruthJudge
    events: list[MissionEvent]
    snapshots: list[MissionSnapshot]
    sim_summary: dict
    executor: MissionExecutor
    proxies: dict[str, LoopbackProxy] = field(default_factory=dict)

    def texts(self, kind: str | None = None) -> list[str]:
        return [e.text for e in self.events if kind is None or e.kind == kind]


@contextmanager
def simulator(scenario: str, *, speedup: float, current=None, params=None, max_wall_s: float = 240.0) -> Iterator[SimulatorChild]:
    config = {"speedup": speedup, "current_ned": current}
    if params:
        config["params"] = params
    child = SimulatorChild(SimulatorSpec(scenario, None, config, dvl=False, max_wall_s=max_wall_s))
    child.start()
    try:
        yield child
    finally:
        child.stop()


def fly_scenario(scenario: str, *, first: str | None = None, data: PlanData | None = None, speedup: float = 20.0,
                 current=None, params=None, options: ExecutorOptions = DEFAULT_OPTIONS, proxied: tuple[str, ...] = (),
                 during: Callable[[MissionExecutor, dict[str, LoopbackProxy], list[MissionSnapshot]], None] | None = None,
                 confirm: Callable[[str, str], bool] = lambda gate, q: True, timeout_s: float = 200.0) -> Flight:
    """Plan (unless ``data`` is given), simulate, fly, judge. ``during`` runs on its own thread
    while the mission flies (to cut a link, send operator commands)."""
    data = data or planned(scenario, first)
    events: list[MissionEvent] = []
    snapshots: list[MissionSnapshot] = []
    bus = EventBus()
    bus.subscribe("test", on_event=events.append, on_snapshot=snapshots.append)
    judge = TruthJudge(bus, plan_origin(data))
    with simulator(scenario, speedup=speedup, current=current, params=params) as sim:
        urls = {"asv": sim.endpoints.asv, "auv": sim.endpoints.auv}
        proxies = {v: LoopbackProxy(int(urls[v].rsplit(":", 1)[1])) for v in proxied}
        for v, proxy in proxies.items():
            urls[v] = proxy.url
        try:
            with VehicleSession(SessionOptions(asv=urls["asv"], auv=urls["auv"]), plan_origin(data)) as session:
                executor = MissionExecutor(session.adapters, data, options=options, bus=bus, confirm=confirm)
                judge.add_track(executor.track)
                bus.subscribe("plans", on_event=lambda e: judge.add_track(executor.track) if e.kind == "replan" else None)
                executor.attach_frames()
                helper = None
                if during is not None:
                    helper = threading.Thread(target=during, args=(executor, proxies, snapshots), daemon=True)
                    helper.start()
                worker = threading.Thread(target=executor.run, daemon=True)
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
    return Flight(data, executor.result, judge, events, snapshots, sim.summary or {}, executor, proxies)


def wait_for_state(snapshots: list[MissionSnapshot], state: str, timeout_s: float, *, after_plan_s: float = 0.0) -> bool:
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if snapshots and snapshots[-1].state.value == state and snapshots[-1].plan_time_s >= after_plan_s:
            return True
        time.sleep(0.02)
    return False
