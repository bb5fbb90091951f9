"""Table I of the paper, reproduced: randomised runs of every scenario, both first
vehicles, CoralGuide against the A* ablation baseline, averaged per row.

Every CoralGuide plan is verified by the plan checker; ``coralguide_failures`` counts
CoralGuide plans that could not be made or did not pass (it must be 0).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from coralguide.planner import PlannerOptions, PlanningError, plan
from coralguide.scenario import ScenarioError, load_scenario, randomized
from coralguide.vehicles import VEHICLES

PAPER_SCENARIOS = ("open", "bop", "turbine", "bop_turbine")
COLUMNS = ("LASV", "LAUV", "NC", "NT", "CASV", "CAUV", "AVGD", "STDS", "STDU", "STDT", "DOBS")
SUMMED = {"NC", "NT"}


def _aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for col in COLUMNS:
        values = [r[col] for r in runs if r.get(col) is not None]
        if not values:
            row[col] = None
        elif col in SUMMED:
            row[col] = int(sum(values))
        else:
            row[col] = float(np.mean(values))
    return row


def evaluate(
    runs: int = 10,
    scenarios: list[str] | None = None,
    seed0: int = 0,
    stopwatch: Callable[[], float] | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Rows keyed by scenario, first vehicle and algorithm, with per-run details."""
    names = list(scenarios or PAPER_SCENARIOS)
    rows: list[dict[str, Any]] = []
    failures: list[str] = []
    for name in names:
        base = load_scenario(name)
        for first in VEHICLES:
            per_algo: dict[str, list[dict[str, Any]]] = {"CoralGuide": [], "A*": []}
            for seed in range(seed0, seed0 + runs):
                try:
                    scenario = randomized(base, seed)
                except ScenarioError as exc:
                    failures.append(f"{name} seed {seed}: {exc}")
                    continue
                for algo, baseline in (("CoralGuide", False), ("A*", True)):
                    try:
                        result = plan(scenario, PlannerOptions(first_vehicle=first, baseline=baseline), stopwatch=stopwatch)
                    except PlanningError as exc:
                        if not baseline:
                            failures.append(f"{name} {first} seed {seed}: {exc}")
                        continue
                    if not baseline and not result.report.ok:
                        failures.append(f"{name} {first} seed {seed}: {result.report.violations[0]}")
                    per_algo[algo].append(dict(result.metrics, seed=seed))
                if progress:
                    progress(f"{name} {first} seed {seed} done")
            for algo, results in per_algo.items():
                rows.append({"scenario": name, "first": first, "algorithm": algo, "runs": len(results), **_aggregate(results), "details": results})
    return {"rows": rows, "coralguide_failures": len(failures), "failures": failures}


def format_table(table: dict[str, Any]) -> str:
    """The rows in the paper's column order, one line per scenario, first vehicle and algorithm."""
    head = f"{'SCEN':12s} {'FIRST':5s} {'ALGO':10s} {'RUNS':>4s} " + " ".join(f"{c:>6s}" for c in COLUMNS)
    lines = [head, "-" * len(head)]
    for r in table["rows"]:
        cells = []
        for c in COLUMNS:
            v = r[c]
            cells.append(f"{'NA':>6s}" if v is None else (f"{v:6d}" if isinstance(v, int) else f"{v:6.3f}"))
        lines.append(f"{r['scenario']:12s} {r['first']:5s} {r['algorithm']:10s} {r['runs']:4d} " + " ".join(cells))
    lines.append(f"CoralGuide plans that failed or did not pass the check: {table['coralguide_failures']}")
    lines.extend(f"  {f}" for f in table["failures"])
    return "\n".join(lines)
