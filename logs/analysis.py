"""The post-run analysis behind ``coralguide analyze``.

Judged two ways, side by side: by the simulator's ground truth (``SIM_STATE``) when the
log has it, and by the executor's own estimate (for a .tlog: the autopilots'
GLOBAL_POSITION_INT). For each: deviation from the plan per vehicle and axis
(:mod:`logs.deviation`), arrival skew at the synchronized waypoints
(:mod:`logs.arrivals`), tether and clearances and the Table I metrics of the flown
trajectories (:mod:`logs.flown`). Plus the estimate against the ground truth, the
replans (RFRQ) and the simulator's contact reports before arming and in flight
(:mod:`logs.contacts`). :func:`analyze` returns the numbers as a JSON-able dict
(``Analysis.summary``) and the series the plots draw.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any


from coralguide.planfile import VEHICLES
from logs.align import plan_start_ns
from logs.arrivals import arrivals, goals
from logs.holding import holding
from logs.contacts import contact_reports
from logs.clock import PlanClock
from logs.deviation import PlanCurves, Samples, deviation_stats, estimate_vs_truth, under_plan
from logs.flown import Grid, TetherSeries, build_grid, flown_table1, tether_series, tether_stats
from logs.reader import LogFileError
from logs.rundata import RunData, Track

SOURCES = ("truth", "estimate")
TABLE1_KEYS = ("LASV", "LAUV", "NC", "NT", "AVGD", "STDS", "STDU", "STDT", "DOBS", "DURATION")


def _rounded(value: Any) -> Any:
    return round(value, 3) if isinstance(value, float) else value


@dataclass
class SourceResult:
    """One way of judging the run: its flown samples, grid and tether series, and figures."""

    name: str
    tracks: dict[str, Track]
    samples: dict[str, Samples]
    grid: Grid | None
    tether: TetherSeries | None
    summary: dict[str, Any]


@dataclass
class Analysis:
    run: RunData
    clock: PlanClock
    curves: dict[int, PlanCurves]
    sources: dict[str, SourceResult] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)


def make_clock(run: RunData, plan_start_unix_s: float | None = None) -> tuple[PlanClock, str]:
    """The plan clock: the executor's state stream, else a start given or found from the motion."""
    if run.states is not None and plan_start_unix_s is None:
        s = run.states
        return PlanClock.from_states(s.log_ns, s.vehicle_time_s, s.plan_id, s.plan_time_s, s.state), "state stream"
    plan = run.plans[min(run.plans)]
    duration = float(plan.t_s[-1])
    if plan_start_unix_s is not None:
        return PlanClock.fixed(int(round(plan_start_unix_s * 1e9)), duration), "--plan-start"
    tracks = {v: run.truth.get(v) or run.autopilot.get(v) for v in VEHICLES}
    start = plan_start_ns({v: t for v, t in tracks.items() if t is not None}, plan)
    if start is None:
        raise LogFileError(run.source, "(motion)", "no vehicle moved as the plan does, so the plan's start cannot be found; "
                           "give it with --plan-start UNIX_SECONDS")  # fmt: skip
    return PlanClock.fixed(start, duration), "motion (first vehicle to move as planned)"


def _estimate_tracks(run: RunData) -> dict[str, Track]:
    if run.states is not None and any(len(t) for t in run.states.estimate.values()):
        return {v: t for v, t in run.states.estimate.items() if len(t)}
    return dict(run.autopilot)


def _judge(name: str, tracks: dict[str, Track], clock: PlanClock, curves: dict[int, PlanCurves], run: RunData) -> SourceResult:
    samples = {v: under_plan(t, v, clock, curves) for v, t in tracks.items()}
    summary: dict[str, Any] = {"deviation": {v: deviation_stats(s) for v, s in samples.items()}}
    summary["arrivals"] = arrivals(samples, curves)
    summary["goals"] = goals(samples, curves)
    summary["holding"] = holding(run, tracks)
    grid = build_grid(tracks, clock, run.plans)
    series = tether_series(grid, run.plans) if grid is not None else None
    summary["tether"] = tether_stats(grid, series) if grid is not None and series is not None else None
    summary["table1"] = flown_table1(grid, series) if grid is not None and series is not None else None
    return SourceResult(name, tracks, samples, grid, series, summary)


def _replans(run: RunData) -> dict[str, Any]:
    from_events = [e for e in run.events if e.get("kind") == "replan"]
    from_states = int(run.states.replans.max()) if run.states is not None and len(run.states.replans) else 0
    count = max(len(run.plans) - 1, from_states, len(from_events), 0)
    listed = [{"log_time_s": round(e["_log_ns"] / 1e9, 3), "text": str(e.get("text", ""))} for e in from_events]
    return {"RFRQ": count, "events": listed}


def analyze(run: RunData, *, plan_start_unix_s: float | None = None) -> Analysis:
    """All figures of a run (see the module docstring)."""
    clock, clock_source = make_clock(run, plan_start_unix_s)
    curves = {pid: PlanCurves(p) for pid, p in run.plans.items()}
    result = Analysis(run, clock, curves)
    named = {"truth": dict(run.truth), "estimate": _estimate_tracks(run)}
    for name in SOURCES:
        if named[name]:
            result.sources[name] = _judge(name, named[name], clock, curves, run)
    spans = clock.flying_spans()
    flying_ns = [(int(clock.log_ns[a]), int(clock.log_ns[b])) for a, b in spans]
    evt = {v: estimate_vs_truth(named["estimate"][v], run.truth[v], flying_ns) for v in VEHICLES if v in named["estimate"] and v in run.truth}
    flown_s = float(sum(clock.mission_s[b] - clock.mission_s[a] for a, b in spans))
    first = run.plans[min(run.plans)]
    result.summary = {
        "file": run.source,
        "kind": run.kind,
        "scenario": run.scenario,
        # which platform flew each role (the plan's record; plans before it: a BlueBoat on the surface)
        "platforms": {"asv": first.asv_vehicle, "auv": "bluerov2"},
        "warnings": list(run.warnings),
        "plan_clock": clock_source,
        "plan_start_unix_s": round(float(clock.log_ns[0]) / 1e9, 3) if run.states is None or plan_start_unix_s is not None else None,
        "plans": [{"plan_id": pid, "duration_s": round(float(p.t_s[-1]), 3), "waypoints": int(len(p.waypoint_t_s))}
                  for pid, p in sorted(run.plans.items())],
        "flown_s": round(flown_s, 3),
        "states": dict(Counter(run.states.state.tolist())) if run.states is not None else None,
        "replans": _replans(run),
        "planned_table1": {k: _rounded(first.metrics.get(k)) for k in TABLE1_KEYS},
        "sources": {name: src.summary for name, src in result.sources.items()},
        "estimate_vs_truth": evt or None,
        "contacts": contact_reports(run),
    }  # fmt: skip
    if not result.sources:
        result.summary["warnings"].append(f"{run.source}: no positions of either vehicle (no SIM_STATE, state stream or GLOBAL_POSITION_INT)")
    elif all(all(s is None for s in src.summary["deviation"].values()) for src in result.sources.values()):
        result.summary["warnings"].append(f"{run.source}: no sample lies under the plan clock (the plan was never flown?)")
    return result
