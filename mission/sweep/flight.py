"""One run of a sweep: draw the scenario, plan, fly it on its own simulator, analyse, one row.

``fly_run`` is what every worker calls (in a pool process or on a Dask worker). It flies
exactly what ``coralguide demo`` flies for the run's replay command (``mission.flight.fly``
with the demo's executor options), on a simulator started by the ``start_simulator``
callable the composition root hands in (``start_simulator(scenario, seed, config)``, a
context manager with ``endpoints`` and, once stopped, ``summary``), ended as nobody attends it
(``mission.sweep.watchdog``: a hold before the plan's end ends the run, outcome ``held``; past
its time bound, outcome ``timeout``), as the replay's ``--stop-at-hold`` ends the demo: in
virtual time the replay is the run, byte for byte.

A run passes when the mission completed, the simulator counted no collision, seabed
contact or tether snag from the start of arming on (what it reported before, a vehicle
drifting in the current while it boots, is its own column), and the true tether chord
(SIM_STATE) never exceeded its length.
A failing run keeps its MCAP log; a passing one only with ``keep_logs``.
"""

from __future__ import annotations

import time
import traceback
from pathlib import Path
from typing import Any, Callable

from coralguide.vehicles import VEHICLES
from mission.sweep.spec import RunSpec
from mission.sweep.watchdog import UnattendedWatchdog, plan_seconds, run_bound_s
from mission.sweep.world import FaultTrigger

AXES = ("n", "e", "d")
StartSimulator = Callable[[str, "int | None", dict], Any]


def fly_run(spec: RunSpec, start_simulator: StartSimulator, out_dir: str | Path, keep_logs: bool = False) -> dict[str, Any]:
    """Fly ``spec`` and return its row (``mission.sweep.table.COLUMNS``); never raises for a
    problem of the run itself (the row's outcome says it: planned-only ``plan-failed``,
    ``held``, ``aborted``, ``failed``, ``timeout``, ``error``)."""
    started = time.monotonic()
    row = base_row(spec)
    log_path = Path(out_dir) / "logs" / f"{spec.name}.mcap"
    try:
        data = _plan(spec, row)
        if data is not None:
            _fly(spec, data, start_simulator, log_path, row)
    except Exception as exc:  # noqa: BLE001 - one broken run must not end the sweep
        row["outcome"], row["reason"] = "error", f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=6)
    row["safe"] = run_safe(row)
    row["passed"] = run_passed(row)
    if log_path.exists():
        if row["passed"] and not keep_logs:
            log_path.unlink()
        else:
            row["log"] = str(log_path)
    # In virtual time the row is the flight's alone, the same on every machine: the computer's
    # time it took goes to the sweep's summary (missions per minute), not into the table.
    row["elapsed_s"] = round(time.monotonic() - started, 2)  # for the progress line (not a column)
    row["wall_s"] = row["elapsed_s"] if spec.clock == "wall" else None
    return row


def base_row(spec: RunSpec) -> dict[str, Any]:
    """The row's columns known before the run: what was drawn, and the replay command."""
    n, e, d = spec.current_ned_m_s
    return {"run": spec.index, "seed": spec.seed, "scenario": spec.scenario, "first": spec.first,
            "current_n_m_s": n, "current_e_m_s": e, "current_d_m_s": d, "current_speed_m_s": round(spec.current_speed_m_s, 3),
            "current_variation": (f"{spec.current_variation[0]:g},{spec.current_variation[1]:g}" if spec.current_variation else ""),
            "speedup": spec.speedup if spec.clock == "wall" else None, "clock": spec.clock,
            "estimation_error": spec.world.estimation_error, "sea_state": spec.world.sea_state, "link": spec.world.link,
            "fault": spec.fault.describe() if spec.fault is not None else "", "ugps": spec.ugps, "outcome": "error", "reason": "", "passed": False, "replay": spec.replay_command()}


def _plan(spec: RunSpec, row: dict[str, Any]):
    from coralguide.errors import SourcedError
    from coralguide.planfile import parse_plan
    from coralguide.planner import PlannerOptions, plan
    from coralguide.scenario import load_scenario, randomized

    budget = spec.budget()
    row["budget"] = budget.describe() if budget is not None else ""
    try:  # with a budget, only starts and goals that hold it are drawn, and the plan keeps its margins
        scenario = randomized(load_scenario(spec.scenario, asv_vehicle=spec.asv_vehicle), spec.seed, budget=budget)
        result = plan(scenario, PlannerOptions(first_vehicle=spec.first, uncertainty=budget))
    except SourcedError as exc:  # no valid draw, or no plan: the planner's failure, not the flight's
        row["outcome"], row["reason"] = "plan-failed", str(exc)
        return None
    data = parse_plan(result.plan, spec.name)
    row["plan_duration_s"] = round(float(data.t_s[-1]), 2)
    row["waypoints"] = len(data.waypoint_t_s)
    return data


def _fly(spec: RunSpec, data, start_simulator: StartSimulator, log_path: Path, row: dict[str, Any]) -> None:
    from hardware.timebase import WALL
    from hardware.virtual_time import VirtualTimebase
    from mission.events import EventBus, MissionState
    from mission.executor.options import ExecutorOptions
    from mission.flight import fly
    from mission.executor.preflight import PreflightOptions
    from mission.session import SessionOptions

    # As `coralguide demo` (the row's replay command): the executor knows the run's water.
    reserve = spec.current_speed_m_s + (2.0 * spec.current_variation[0] if spec.current_variation else 0.0)
    options = ExecutorOptions(rate_hz=spec.rate_hz, preflight=PreflightOptions(auv_registration="ugps" if spec.ugps else "origin"),
                              on_done="disarm", current_reserve_m_s=reserve)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    virtual = spec.clock == "virtual"
    timebase = VirtualTimebase() if virtual else WALL
    bound_s = run_bound_s(plan_seconds(data, reserve), virtual=virtual, speedup=spec.speedup)
    simulator = "built-in, virtual time" if virtual else f"built-in, speed-up {spec.speedup:g}"

    def flight():
        bus = EventBus(timebase=timebase)
        watch = UnattendedWatchdog(bound_s, timebase)
        bus.subscribe("sweep", on_snapshot=watch.on_snapshot, on_event=watch.on_event, maxlen=1000)
        with start_simulator(spec.scenario, spec.seed, spec.simulator_config(), timebase=timebase,
                             **({"ugps": True} if spec.ugps else {})) as sim:
            trigger = FaultTrigger(spec.fault, sim.inject) if spec.fault is not None else None
            if trigger is not None:  # the run's fault, when the plan's clock reaches its share of the plan
                bus.subscribe("fault", on_snapshot=trigger.on_snapshot, maxlen=1000)
            # With --ugps as `coralguide run --ugps URL --auv-registration ugps`: the simulator's topside,
            # in memory in virtual time (its ugps_transport), over HTTP on the wall clock.
            session = SessionOptions(asv=sim.endpoints.asv, auv=sim.endpoints.auv, asv_vehicle=data.asv_vehicle,
                                     ugps=sim.endpoints.ugps_url if spec.ugps else None)
            outcome = fly(data, session, options, yes=True, progress=False, bus=bus, log_path=log_path,
                          log_metadata={"simulator": simulator, "current_ned": str(spec.current_ned_m_s),
                                        "sweep_run": spec.index, "seed": spec.seed},
                          on_executor=lambda executor, _session: watch.start(executor), warn=lambda _text: None,
                          timebase=timebase, ugps_transport=getattr(sim, "ugps_transport", None) if spec.ugps else None,
                          **({"transport_factory": sim.transport_factory} if sim.transport_factory else {}))
            watch.finish()
        return outcome, watch, sim.summary, trigger

    outcome, watch, summary, trigger = timebase.run(flight)
    summary = summary or {}
    if trigger is not None and trigger.injected_at_plan_s is not None:
        row["fault_at_plan_s"] = round(trigger.injected_at_plan_s, 2)
    result = outcome.result
    row["replans"] = result.replans
    row["failsafes"] = "; ".join(dict.fromkeys(result.failsafes))
    if watch.why is not None:
        row["outcome"], row["reason"] = watch.why
    elif result.state is MissionState.DONE:
        row["outcome"], row["reason"] = "completed", result.reason
    elif result.state is MissionState.FAILED and result.reason.startswith("preflight failed"):
        row["outcome"], row["reason"] = "refused", result.reason  # preflight would not fly it (nothing armed)
    else:
        row["outcome"], row["reason"] = result.state.value, result.reason
    row["collisions"] = int(summary.get("collisions", 0)) if summary else None
    row["seabed_contacts"] = int(summary.get("seabed_contacts", 0)) if summary else None
    row["tether_snags"] = int(summary.get("tether_snags", 0)) if summary else None
    row["sim_s"] = round(float(summary["sim_s"]), 1) if "sim_s" in summary else None
    sim_before_arming = summary.get("contacts_before_arming")
    row["log_dropped"] = outcome.log_dropped
    row["pilot_input_lost"] = watch.pilot_input_lost
    _ugps_figures(outcome.executor, row)
    _analysed(log_path, row, spec)
    if sim_before_arming is not None:  # the simulator's own count (the log's STATUSTEXTs can be lost on a lossy link)
        row["contacts_before_arming"] = int(sim_before_arming)


def _ugps_figures(executor, row: dict[str, Any]) -> None:
    """With the UGPS: the fixes the feed delivered and the map's corrections in flight (None before
    a registration by UGPS, or without it)."""
    corrector = executor.ugps_corrector
    if corrector is None:
        return
    row["ugps_fixes"] = corrector.fixes.feed.counters.fixes
    row["ugps_corrections"] = corrector.corrections
    row["ugps_restarts"] = corrector.resets


def _analysed(log_path: Path, row: dict[str, Any], spec: RunSpec) -> None:
    """The figures of ``coralguide analyze --json``'s ground truth (``sources.truth``)."""
    from logs.analysis import analyze
    from logs.rundata import load_mcap

    summary = analyze(load_mcap(log_path)).summary
    row["flown_s"] = summary.get("flown_s")
    row["contacts_before_arming"] = len((summary.get("contacts") or {}).get("before_arming") or [])
    truth = summary.get("sources", {}).get("truth") or {}
    tether = truth.get("tether") or {}
    row["tether_ratio_max"] = tether.get("ratio_max")
    row["tether_slack_min_m"] = tether.get("slack_min_m")
    row["tether_obstacle_min_m"] = tether.get("tether_obstacle_min_m")
    believed = summary.get("sources", {}).get("estimate") or {}
    start = summary.get("estimate_vs_truth") or {}
    for vehicle in VEHICLES:
        for prefix, source in (("", truth), ("believed_", believed)):
            stats = (source.get("deviation") or {}).get(vehicle) or {}
            for i, axis in enumerate(AXES):
                row[f"{vehicle}_{prefix}mean_abs_{axis}_mm"] = stats["mean_abs_mm"][i] if stats.get("mean_abs_mm") else None
                row[f"{vehicle}_{prefix}max_abs_{axis}_mm"] = stats["max_abs_mm"][i] if stats.get("max_abs_mm") else None
        row[f"{vehicle}_max_3d_mm"] = ((truth.get("deviation") or {}).get(vehicle) or {}).get("max_3d_mm")
        at_start = (start.get(vehicle) or {}).get("at_start_mm")
        for i, axis in enumerate(AXES):
            row[f"{vehicle}_start_error_{axis}_mm"] = at_start[i] if at_start else None
    row["budget_held"] = _budget_held(spec, start)
    arrivals = (truth.get("arrivals") or {}).get("summary") or {}
    row["skew_max_abs_s"] = arrivals.get("max_abs_skew_s")
    row["skew_mean_abs_s"] = arrivals.get("mean_abs_skew_s")
    row["arrivals_with_both"] = arrivals.get("with_both")
    row["arrivals_both_moving"] = arrivals.get("both_moving")


def _budget_held(spec: RunSpec, estimate_vs_truth: dict[str, Any]) -> bool | None:
    """Each vehicle stayed within k sigma of where it believed it was, north and east, while the
    plan flew (its largest estimate error against the budget); None without a budget or a truth."""
    budget = spec.budget()
    if budget is None or not estimate_vs_truth:
        return None
    for vehicle in VEHICLES:
        worst = (estimate_vs_truth.get(vehicle) or {}).get("max_abs_mm")
        if worst is None:
            return None
        if max(worst[0], worst[1]) / 1000.0 > budget.k * budget.sigma_h_m(vehicle):
            return False
    return True


def contacts_in_flight(row: dict[str, Any]) -> int | None:
    """The simulator's contacts from the first arming on: its counts less those before it
    (``contacts_before_arming``); None when it gave no counts."""
    counts = [row.get(k) for k in ("collisions", "seabed_contacts", "tether_snags")]
    if any(c is None for c in counts):
        return None
    return sum(counts) - (row.get("contacts_before_arming") or 0)


def run_safe(row: dict[str, Any]) -> bool:
    """Nothing touched anything from arming on and the tether stayed within its length (by the truth);
    a run preflight refused armed nothing (no plan flown, so no tether figure to judge), and one the
    planner declined (``plan-failed``) started no vehicle at all."""
    if row["outcome"] == "plan-failed":
        return True
    ratio = row.get("tether_ratio_max")
    within = ratio <= 1.0 if ratio is not None else row["outcome"] == "refused"
    return contacts_in_flight(row) == 0 and within


def kind_world(row: dict[str, Any]) -> bool:
    """The run's world hid nothing from the vehicles: no estimation error, a flat sea, clean links, no fault."""
    return (row.get("estimation_error") or "off") == "off" and not row.get("sea_state") and not row.get("link") and not row.get("fault")


def run_passed(row: dict[str, Any]) -> bool:
    """Safe, and completed; or, in a world that is not kind (``kind_world``), held or refused by
    preflight with its reason (the safe thing to do there, nobody being there to resume). In a
    kind world a hold is a failure: nothing should have made it."""
    stopped_safely = row["outcome"] in ("held", "refused") and not kind_world(row)
    return run_safe(row) and (row["outcome"] == "completed" or stopped_safely)
