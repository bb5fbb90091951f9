"""The sweep's figures from its rows: safety counts, completion, percentiles, worst runs.

``summarise(rows)`` is computed from the table's rows alone (so a resumed sweep's summary
covers every run on file). Percentiles are numpy's (linear interpolation) over the runs
that have the figure (the flown ones); counts say how many runs each covers.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from coralguide.vehicles import VEHICLES
from mission.sweep.flight import contacts_in_flight

PERCENTILES = (50, 90, 95, 99, 100)
AXES = ("n", "e", "d")


def percentiles(values: Sequence[float | None]) -> dict[str, float] | None:
    """p50/p90/p95/p99/max of the values that are not None (None when there are none)."""
    xs = np.asarray([v for v in values if v is not None], dtype=float)
    if xs.size == 0:
        return None
    return {("max" if p == 100 else f"p{p}"): round(float(np.percentile(xs, p)), 3) for p in PERCENTILES} | {"runs": int(xs.size)}


def worst_deviation_mm(row: dict[str, Any]) -> float | None:
    """The largest true deviation of either vehicle on any axis in this run [mm]."""
    values = [row.get(f"{v}_max_abs_{a}_mm") for v in VEHICLES for a in AXES]
    values = [x for x in values if x is not None]
    return max(values) if values else None


def failure_kinds(row: dict[str, Any]) -> list[str]:
    """Why a run failed, in words (empty for a passing run)."""
    kinds = []
    if row["outcome"] != "completed":
        kinds.append(row["outcome"] + (f" ({row['reason']})" if row.get("reason") else ""))
    contacts = (row.get("collisions") or 0) + (row.get("seabed_contacts") or 0)
    if contacts:
        kinds.append(f"{contacts} collision(s)")
    if row.get("tether_snags"):
        kinds.append(f"{row['tether_snags']} tether snag(s)")
    before = row.get("contacts_before_arming") or 0
    if before:
        kinds.append(f"{contacts_in_flight(row)} contact(s) in flight, {before} before arming")
    ratio = row.get("tether_ratio_max")
    if ratio is not None and ratio > 1.0:
        kinds.append(f"tether at {ratio:.3f} of its length")
    if row.get("pilot_input_lost"):
        kinds.append("the ROV's pilot-input failsafe (no MANUAL_CONTROL for 3 simulated s)")
    if row["outcome"] == "completed" and ratio is None:
        kinds.append("no ground truth of the tether")
    return kinds


def summarise(rows: Sequence[dict[str, Any]], *, worst: int = 5) -> dict[str, Any]:
    """The sweep's summary (JSON-able)."""
    flown = [r for r in rows if r["outcome"] not in ("plan-failed",)]
    completed = [r for r in rows if r["outcome"] == "completed"]
    passed = [r for r in rows if r["passed"]]
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    contacts = [(r.get("collisions") or 0) + (r.get("seabed_contacts") or 0) for r in rows]
    ratios = [r.get("tether_ratio_max") for r in rows]
    deviation = {
        v: {a: {"mean_abs_mm": percentiles([r.get(f"{v}_mean_abs_{a}_mm") for r in completed]),
                "max_abs_mm": percentiles([r.get(f"{v}_max_abs_{a}_mm") for r in completed])} for a in AXES}
        for v in VEHICLES}
    believed = {
        v: {a: {"mean_abs_mm": percentiles([r.get(f"{v}_believed_mean_abs_{a}_mm") for r in completed]),
                "max_abs_mm": percentiles([r.get(f"{v}_believed_max_abs_{a}_mm") for r in completed])} for a in AXES}
        for v in VEHICLES}
    start_error = {v: {a: percentiles([abs(x) if x is not None else None for x in (r.get(f"{v}_start_error_{a}_mm") for r in flown)])
                       for a in AXES} for v in VEHICLES}
    faulted = [r for r in rows if r.get("fault")]
    met = [r for r in faulted if r.get("fault_at_plan_s") is not None]
    return {
        "runs": len(rows),
        "flown": len(flown),
        "completed": len(completed),
        "passed": len(passed),
        "completion_rate": round(len(completed) / len(flown), 4) if flown else None,
        "pass_rate": round(len(passed) / len(flown), 4) if flown else None,
        "safe": sum(1 for r in rows if r.get("safe")),
        "faults": {"drawn": len(faulted), "met_in_flight": len(met),
                   "held": sum(1 for r in met if r["outcome"] == "held"), "completed": sum(1 for r in met if r["outcome"] == "completed"),
                   "by_kind": dict(sorted(_count(r["fault"].split(" ", 1)[0] for r in faulted).items()))},
        "outcomes": dict(sorted(outcomes.items())),
        "collisions": {"total": int(sum(contacts)), "runs": sum(1 for c in contacts if c),
                       "obstacle": int(sum(r.get("collisions") or 0 for r in rows)),
                       "seabed": int(sum(r.get("seabed_contacts") or 0 for r in rows))},
        "contacts": {"in_flight": int(sum(contacts_in_flight(r) or 0 for r in rows)),
                     "in_flight_runs": sum(1 for r in rows if contacts_in_flight(r)),
                     "before_arming": int(sum(r.get("contacts_before_arming") or 0 for r in rows)),
                     "before_arming_runs": sum(1 for r in rows if r.get("contacts_before_arming"))},
        "tether": {"violations": sum(1 for x in ratios if x is not None and x > 1.0),
                   "snags": int(sum(r.get("tether_snags") or 0 for r in rows)),
                   "ratio_max": percentiles(ratios)},
        "deviation_of_completed_runs": deviation,
        "believed_deviation_of_completed_runs": believed,
        "start_error_abs_mm": start_error,
        "arrival_skew_s": {"max_abs": percentiles([r.get("skew_max_abs_s") for r in completed]),
                           "mean_abs": percentiles([r.get("skew_mean_abs_s") for r in completed])},
        "budget": _budget_summary(rows),
        "pilot_input_lost": sum(1 for r in rows if r.get("pilot_input_lost")),
        "replans": {"total": int(sum(r.get("replans") or 0 for r in rows)), "runs": sum(1 for r in rows if r.get("replans")),
                    "max": max((r.get("replans") or 0 for r in rows), default=0)},
        "wall_s_per_run": percentiles([r.get("wall_s") for r in flown]),
        "worst": worst_runs(rows, worst),
    }


def _budget_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """How often the plans' uncertainty budget held by the truth (``budget_held``: each vehicle
    within k sigma of its belief while the plan flew), over the runs that can say; None when no
    run flew with a budget."""
    judged = [r["budget_held"] for r in rows if r.get("budget") and r.get("budget_held") is not None]
    if not judged:
        return None
    held = sum(1 for x in judged if x)
    return {"runs": len(judged), "held": held, "share": round(held / len(judged), 4)}


def _count(items) -> dict[str, int]:
    out: dict[str, int] = {}
    for item in items:
        out[item] = out.get(item, 0) + 1
    return out


def worst_runs(rows: Sequence[dict[str, Any]], count: int = 5) -> list[dict[str, Any]]:
    """Every failing run (first ``count`` by run number), then the ``count`` passing runs
    with the largest true deviation; each with its replay command and log."""
    failing = [r for r in rows if not r["passed"] and r["outcome"] != "plan-failed"][:count]
    passing = sorted((r for r in rows if r["passed"]), key=lambda r: -(worst_deviation_mm(r) or 0.0))[:count]
    return [{"run": r["run"], "seed": r["seed"], "scenario": r["scenario"], "first": r["first"],
             "passed": r["passed"], "why": "; ".join(failure_kinds(r)) or f"largest deviation {worst_deviation_mm(r):.0f} mm",
             "worst_deviation_mm": worst_deviation_mm(r), "replay": r["replay"], "log": r.get("log") or None}
            for r in failing + passing]


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as text: counts, then the percentile tables, then the worst runs."""
    s = summary
    rate = "n/a" if s["completion_rate"] is None else f"{100 * s['completion_rate']:.1f}%"
    lines = [f"{s['runs']} runs: {s['flown']} flown, {s['completed']} completed ({rate}), {s['passed']} passed; "
             + ", ".join(f"{k} {v}" for k, v in s["outcomes"].items()),
             f"collisions: {s['collisions']['total']} in {s['collisions']['runs']} runs (obstacle {s['collisions']['obstacle']}, "
             f"seabed {s['collisions']['seabed']}); tether over its length: {s['tether']['violations']} runs; "
             f"tether snags: {s['tether']['snags']}",
             f"of all these contacts: {s['contacts']['in_flight']} in flight (from arming on) in {s['contacts']['in_flight_runs']} runs, "
             f"{s['contacts']['before_arming']} before arming (drifting while booting) in {s['contacts']['before_arming_runs']} runs",
             f"replans: {s['replans']['total']} in {s['replans']['runs']} runs (at most {s['replans']['max']} in one)"]
    if s["pilot_input_lost"]:
        lines.append(f"the ROV's pilot-input failsafe fired in {s['pilot_input_lost']} runs: no MANUAL_CONTROL for 3 simulated "
                     "seconds (3/K wall seconds at speed-up K, e.g. on a loaded machine); a lower --speedup or fewer --workers avoids it")
    ratio = s["tether"]["ratio_max"]
    if ratio:
        lines.append("tether chord / length, per-run maximum: " + _cells(ratio, "{:.3f}"))
    faults = s.get("faults") or {}
    if faults.get("drawn"):
        lines.append(f"faults: {faults['drawn']} runs drew one, {faults['met_in_flight']} met it in flight "
                     f"({faults['held']} held, {faults['completed']} completed); " + ", ".join(f"{k} {v}" for k, v in faults["by_kind"].items()))
    lines.append(f"safe (nothing touched from arming on, tether within its length; a run the planner declined started nothing): "
                 f"{s.get('safe', 0)} of {s['runs']} runs")
    budget = s.get("budget")
    if budget:
        lines.append(f"uncertainty budget held (each vehicle within k sigma of its belief while the plan flew, by the truth): "
                     f"{budget['held']} of {budget['runs']} runs ({100 * budget['share']:.1f}%)")
    head = f"  {'vehicle axis':14s} {'figure':9s}" + "".join(f"{k:>8s}" for k in ("p50", "p90", "p95", "p99", "max", "runs"))
    tables = (("true deviation from the plan of the completed runs, mm (percentiles over runs of each run's figure):",
               "deviation_of_completed_runs"),
              ("believed deviation (each autopilot's own estimate) of the completed runs, mm:", "believed_deviation_of_completed_runs"))
    for title, key in tables:
        if key not in s or all(s[key][v][a][f] is None for v in VEHICLES for a in AXES for f in ("mean_abs_mm", "max_abs_mm")):
            continue
        lines += ["", title, head]
        for v in VEHICLES:
            for a in AXES:
                for fig in ("mean_abs_mm", "max_abs_mm"):
                    p = s[key][v][a][fig]
                    if p is not None:
                        lines.append(f"  {v + ' ' + a.upper():14s} {fig[:-3].replace('_', ' '):9s}"
                                     + "".join(f"{p[k]:8.0f}" for k in ("p50", "p90", "p95", "p99", "max")) + f"{p['runs']:8d}")
    for fig in ("max_abs", "mean_abs"):
        p = s["arrival_skew_s"][fig]
        if p is not None:
            lines.append(f"  arrival skew, {fig.replace('_', ' ')} s: " + _cells(p, "{:.2f}"))
    if s["worst"]:
        lines.append("")
        lines.append("worst runs (replay with the command):")
        for w in s["worst"]:
            lines.append(f"  run {w['run']} {w['scenario']} {w['first']} first: {'passed' if w['passed'] else 'FAILED'}, {w['why']}")
            lines.append(f"    {w['replay']}" + (f"   (log {w['log']})" if w.get("log") else ""))
    return "\n".join(lines)


def _cells(p: dict[str, float], fmt: str) -> str:
    return ", ".join(f"{k} {fmt.format(p[k])}" for k in ("p50", "p90", "p95", "p99", "max")) + f" ({p['runs']} runs)"
