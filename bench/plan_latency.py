"""Full-pipeline planning latency per built-in scenario and first vehicle.

For each scenario and first vehicle: the median wall time of ``planner.plan`` (both
vehicles, every step, the final dense check included) over ``--repeats`` runs, for
CoralGuide and for the baseline in the same run, and their ratio. The figures are
printed; nothing is asserted (speed targets live here, not in timed tests).

    python bench/plan_latency.py [--repeats 5] [--scenarios open bop ...]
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

from coralguide.planner import PlannerOptions, plan
from coralguide.scenario import builtin_names, load_scenario
from coralguide.vehicles import VEHICLES
from coralguide.verify import check_plan

TARGET_MS = 100.0


def _median_ms(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scenarios", nargs="+", default=builtin_names())
    args = parser.parse_args()

    print(f"{'scenario':<12} {'first':<5} {'coralguide ms':>13} {'check ms':>9} {'baseline ms':>11} {'ratio':>6}  steps (ms)")
    worst = 0.0
    for name in args.scenarios:
        scenario = load_scenario(name)
        for first in VEHICLES:
            cg_ms, result = _median_ms(lambda: plan(scenario, PlannerOptions(first_vehicle=first), stopwatch=time.perf_counter), args.repeats)
            check_ms, _ = _median_ms(lambda: check_plan(result.data), args.repeats)
            base_ms, _ = _median_ms(lambda: plan(scenario, PlannerOptions(first_vehicle=first, baseline=True)), args.repeats)
            steps = " ".join(f"{k}={result.metrics[k] * 1e3:.0f}" for k in ("CASV", "CAUV", "CTRAJ"))
            if name != "tank":
                worst = max(worst, cg_ms)
            print(f"{name:<12} {first:<5} {cg_ms:13.1f} {check_ms:9.1f} {base_ms:11.1f} {cg_ms / base_ms:6.2f}  {steps}")
    print(f"worst paper scenario: {worst:.1f} ms (target <= {TARGET_MS:.0f} ms)")


if __name__ == "__main__":
    main()
