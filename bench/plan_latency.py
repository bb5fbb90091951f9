"""Full-pipeline planning latency per built-in scenario and first vehicle.

For each scenario and first vehicle: the median wall time of ``planner.plan`` (both
vehicles, every step, the final dense check included) over ``--repeats`` runs, for
CoralGuide and for the baseline in the same run, and their ratio. The figures are
printed; nothing is asserted (speed targets live here, not in timed tests).

Each plan and its baseline run in turn, one of each per repeat, so that on a shared machine the
two see the same load. Then the same with each uncertainty budget of ``--budgets`` (``plan
--uncertainty`` specs; docs/uncertainty.md): its latency and ratio to the plain A* baseline
(again run in turn with it), and what the budget costs against the unbudgeted plan (path length
of each vehicle, duration), or, where no plan exists with it, the time the planner takes to say
so (one run) and what it says.

    python bench/plan_latency.py [--repeats 5] [--scenarios open bop ...] [--budgets rtk realistic ...]
"""

from __future__ import annotations

import os

# One BLAS thread: on 2 shared cores a threaded BLAS spends more time contending
# than computing on these small dense solves (measured: seconds lost per plan).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import statistics
import time

from dataclasses import replace

from coralguide.cli_parsers import parse_uncertainty
from coralguide.planner import PlannerOptions, PlanningError, plan
from coralguide.scenario import builtin_names, load_scenario
from coralguide.uncertainty import UncertaintyBudget, budget_from_table
from coralguide.vehicles import VEHICLES
from coralguide.verify import check_plan

TARGET_MS = 100.0
TARGET_RATIO = 3.5  # issue 22: with or without a budget, within 3.5x the plain A* baseline
PAPER = ("open", "bop", "turbine", "bop_turbine")


def _median_ms(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), out


def _paired_median_ms(fn, baseline, repeats: int) -> tuple[float, float, object]:
    """The medians of ``fn`` and of ``baseline``, run in turn (one of each per repeat): on a shared
    machine both then see the same load, so their ratio is the one to read."""
    times, base, out = [], [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        t1 = time.perf_counter()
        baseline()
        base.append((time.perf_counter() - t1) * 1e3)
        times.append((t1 - t0) * 1e3)
    return statistics.median(times), statistics.median(base), out


def _budget(spec: str) -> UncertaintyBudget:
    fields = parse_uncertainty(spec)
    assert fields is not None
    return replace(budget_from_table(fields, "--budgets"), source=spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scenarios", nargs="+", default=builtin_names())
    parser.add_argument("--budgets", nargs="*", default=["rtk", "rtk,k=1.5", "realistic", "realistic,k=1"],
                        help="uncertainty budgets to plan with as well, as plan --uncertainty takes them")
    args = parser.parse_args()
    budgets = [_budget(spec) for spec in args.budgets]

    print(f"{'scenario':<12} {'first':<5} {'coralguide ms':>13} {'check ms':>9} {'baseline ms':>11} {'ratio':>6}  steps (ms)")
    worst = 0.0
    worst_ratio: dict[str, float] = {"(none)": 0.0}
    rows = []
    for name in args.scenarios:
        scenario = load_scenario(name)
        for first in VEHICLES:
            baseline = lambda: plan(scenario, PlannerOptions(first_vehicle=first, baseline=True))  # noqa: E731
            cg_ms, base_ms, result = _paired_median_ms(lambda: plan(scenario, PlannerOptions(first_vehicle=first), stopwatch=time.perf_counter),
                                                       baseline, args.repeats)
            check_ms, _ = _median_ms(lambda: check_plan(result.data), args.repeats)
            steps = " ".join(f"{k}={result.metrics[k] * 1e3:.0f}" for k in ("CASV", "CAUV", "CTRAJ"))
            if name in PAPER:
                worst = max(worst, cg_ms)
                worst_ratio["(none)"] = max(worst_ratio["(none)"], cg_ms / base_ms)
            print(f"{name:<12} {first:<5} {cg_ms:13.1f} {check_ms:9.1f} {base_ms:11.1f} {cg_ms / base_ms:6.2f}  {steps}", flush=True)
            rows.append((name, first, scenario, result, base_ms, baseline))
    print(f"worst paper scenario: {worst:.1f} ms (target <= {TARGET_MS:.0f} ms)")
    if not budgets:
        return
    print()
    print("with an uncertainty budget (ratio: to the plain A* baseline, run in turn with it; cost: against the unbudgeted plan)")
    print(f"{'budget':<16} {'scenario':<12} {'first':<5} {'budgeted ms':>11} {'ratio':>6}  {'dLASV m':>8} {'dLAUV m':>8} {'dDUR s':>7}  margins left (m)")
    failed: dict[str, list[str]] = {}
    for budget, spec in zip(budgets, args.budgets):
        worst_ratio[spec] = 0.0
        for name, first, scenario, plain, base_ms, baseline in rows:
            options = PlannerOptions(first_vehicle=first, uncertainty=budget)
            t0 = time.perf_counter()
            try:
                plan(scenario, options)
            except PlanningError as exc:
                ms = (time.perf_counter() - t0) * 1e3
                failed.setdefault(spec, []).append(f"{name}/{first}")
                print(f"{spec:<16} {name:<12} {first:<5} {ms:11.1f} {'-':>6}  no plan ({ms / base_ms:.1f}x to say so): {exc.reason[:150]}", flush=True)
                continue
            ms, base_ms, result = _paired_median_ms(lambda: plan(scenario, options, stopwatch=time.perf_counter), baseline, args.repeats)
            m, p = result.metrics, plain.metrics
            b = result.report.budget
            assert b is not None
            if name in PAPER:
                worst_ratio[spec] = max(worst_ratio[spec], ms / base_ms)
            print(f"{spec:<16} {name:<12} {first:<5} {ms:11.1f} {ms / base_ms:6.2f}  {m['LASV'] - p['LASV']:+8.2f} {m['LAUV'] - p['LAUV']:+8.2f} "
                  f"{m['DURATION'] - p['DURATION']:+7.2f}  ASV {b.clearance_m['asv']:.2f} AUV {b.clearance_m['auv']:.2f} "
                  f"chord {b.tether_length_m:.2f} cable {b.tether_clearance_m:.2f}", flush=True)
    print()
    for spec, ratio in worst_ratio.items():
        gaps = f"; no plan: {', '.join(failed[spec])}" if spec in failed else ""
        print(f"worst paper-scenario ratio, budget {spec}: {ratio:.2f}x (target <= {TARGET_RATIO}x){gaps}")


if __name__ == "__main__":
    main()
