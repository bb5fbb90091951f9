"""The planning core's commands: ``scenarios``, ``plan``, ``check``, ``evaluate`` (Table I) and ``export``.

``add_planning_commands`` registers them on the ``coralguide`` command line; the composition
root (``coralguide.cli``) wires them with the other rooms' commands (and gives ``evaluate`` its
flown sweep, ``--fly``). Like every planning module, this one imports no other room; the
planner is imported inside each command, so that building the command line stays light. Exit
codes: 0 success, 1 a check found violations, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from coralguide.cli_parsers import add_asv_vehicle_option
from coralguide.vehicles import VEHICLES

EXIT_OK = 0
EXIT_VIOLATIONS = 1
EXIT_BAD_INPUT = 2

METRIC_ORDER = ("LASV", "LAUV", "NC", "NT", "CASV", "CAUV", "AVGD", "STDS", "STDU", "STDT", "DOBS", "DURATION")


def _fmt(value: object) -> str:
    if value is None:
        return "NA"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def _load_scenario(args: argparse.Namespace):
    from coralguide.scenario import load_scenario, randomized

    scenario = load_scenario(args.scenario, asv_vehicle=getattr(args, "asv_vehicle", None))
    if args.seed is not None:
        scenario = randomized(scenario, args.seed)
    return scenario


def cmd_scenarios(args: argparse.Namespace) -> int:
    from coralguide.scenario import builtin_description, builtin_names

    for name in builtin_names():
        print(f"{name:12s} {builtin_description(name)}")
    return EXIT_OK


def _uncertainty(args: argparse.Namespace):
    """The ``--uncertainty`` budget (None: not given); ValueError naming the option otherwise."""
    from coralguide.uncertainty import budget_of_option

    return budget_of_option(getattr(args, "uncertainty", None))


def cmd_plan(args: argparse.Namespace) -> int:
    from coralguide.planfile import save_plan
    from coralguide.planner import PlannerOptions, plan

    scenario = _load_scenario(args)
    try:
        budget = _uncertainty(args)
    except ValueError as exc:
        print(f"coralguide plan: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    result = plan(scenario, PlannerOptions(first_vehicle=args.first, baseline=args.baseline, uncertainty=budget), stopwatch=time.perf_counter)
    kind = "A* baseline" if args.baseline else "CoralGuide"
    leader = result.plan["first_vehicle"].upper()
    surface = " (surface role: a BlueROV2 held at the surface)" if scenario.asv_vehicle == "bluerov2" else ""
    print(f"{kind} plan for '{scenario.name}'{surface}, {leader} first: {len(result.data.t_s)} samples over {result.data.t_s[-1]:.1f} s, "
          f"{len(result.data.waypoint_t_s)} synchronized waypoints")
    for key in METRIC_ORDER:
        print(f"  {key:9s} {_fmt(result.metrics.get(key))}")
    if result.report.budget is not None:
        print(f"  budget    {_budget_line(result.report.budget)}")
    if not result.report.ok:
        print(f"  {len(result.report.violations)} violations (this is the ablation baseline; `coralguide check` lists them)")
    if args.output:
        save_plan(result.plan, args.output)
        print(f"plan written to {args.output}")
    if args.plot:
        from coralguide.plot import plot_plan

        plot_plan(result.plan, Path(args.plot))
        print(f"plot written to {args.plot}")
    return EXIT_OK


def _budget_line(margins) -> str:
    """The uncertainty budget and each margin left beyond it (``verify.BudgetMargins``)."""
    b = margins.budget
    return (f"{b.describe()}: margin left ASV {margins.clearance_m['asv']:.2f} m, AUV {margins.clearance_m['auv']:.2f} m, "
            f"tether length {margins.tether_length_m:.2f} m, cable {margins.tether_clearance_m:.2f} m")


def cmd_check(args: argparse.Namespace) -> int:
    from coralguide.planfile import load_plan
    from coralguide.verify import check_plan

    data = load_plan(args.plan)
    report = check_plan(data)
    ins = report.inspection
    assert ins is not None
    if report.ok:
        print(f"{args.plan}: OK - {len(data.t_s)} samples over {data.t_s[-1]:.1f} s; closest approach: "
              f"ASV {min(ins.body_obstacle_m['asv'].min(), ins.body_seabed_m['asv'].min()):.2f} m, "
              f"AUV {min(ins.body_obstacle_m['auv'].min(), ins.body_seabed_m['auv'].min()):.2f} m, "
              f"tether {min(ins.tether_obstacle_m.min(), ins.tether_seabed_m.min()):.2f} m; "
              f"tether at most {100 * ins.chord_m.max() / data.tether_length_m:.0f}% stretched")
        if report.budget is not None:
            print(f"  uncertainty budget {_budget_line(report.budget)}")
        return EXIT_OK
    print(f"{args.plan}: {len(report.violations)} violations", file=sys.stderr)
    if report.budget is not None:
        print(f"  uncertainty budget {_budget_line(report.budget)}", file=sys.stderr)
    for v in report.violations:
        print(f"  {v}", file=sys.stderr)
    return EXIT_VIOLATIONS


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Table I: the scenarios' randomised runs planned by CoralGuide and by the A* baseline."""
    from coralguide.evaluate import evaluate, format_table

    table = evaluate(runs=args.runs, scenarios=args.scenarios, seed0=args.seed0, stopwatch=time.perf_counter,
                     progress=None if args.json else (lambda line: print(line, file=sys.stderr)))
    if args.json:
        print(json.dumps(table, indent=2))
    else:
        print(format_table(table))
    failures = table["coralguide_failures"]
    return EXIT_OK if failures == 0 else EXIT_VIOLATIONS


def cmd_export(args: argparse.Namespace) -> int:
    from coralguide.export import export_plan
    from coralguide.planfile import load_plan

    data = load_plan(args.plan)
    stem = Path(args.output) if args.output else Path(args.plan).with_suffix("")
    for path in export_plan(data.raw, stem, args.format):
        print(f"wrote {path}")
    return EXIT_OK


def add_planning_commands(sub: Any) -> argparse.ArgumentParser:
    """Register the planning core's commands on ``sub`` (argparse subparsers); the ``evaluate``
    parser is returned, for the composition root to add the flown sweep's options to."""
    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("plan", help="plan both vehicles for a scenario and print the metrics")
    p.add_argument("scenario", help="built-in scenario name (see `coralguide scenarios`) or a scenario .toml file")
    p.add_argument("--first", choices=VEHICLES, help="vehicle planned first (default: the scenario's)")
    p.add_argument("--seed", type=int, help="randomise starts and goals with this seed, as the paper's evaluation does")
    p.add_argument("--baseline", action="store_true", help="the paper's ablation: plain A*, no pairing, sync or optimization")
    p.add_argument("-o", "--output", help="write the plan file (JSON) here")
    p.add_argument("--plot", help="write a top and side view of the plan (PNG) here")
    p.add_argument("--uncertainty", metavar="SPEC",
                   help="budget for position uncertainty: asv=S,auv=S[,auv_down=S][,k=K] (1-sigma per axis, m; k default 2) "
                        "or an estimation preset (off, realistic, poor, rtk)[,k=K]; replaces the scenario's [uncertainty] (docs/uncertainty.md)")
    add_asv_vehicle_option(p)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("check", help="re-verify a plan file; exit 1 on any violation")
    p.add_argument("plan", help="plan file (JSON)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("evaluate", help="reproduce Table I: scenarios x randomised runs x first vehicle, CoralGuide vs A*")
    p.add_argument("--runs", type=int, default=10, help="randomised runs per scenario and first vehicle (default 10)")
    p.add_argument("--scenarios", nargs="+", default=None, help="scenarios to evaluate (default: open bop turbine bop_turbine)")
    p.add_argument("--seed0", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(func=cmd_evaluate)
    evaluate = p

    p = sub.add_parser("export", help="write one QGroundControl / Mission Planner mission per vehicle")
    p.add_argument("plan", help="plan file (JSON)")
    p.add_argument("--format", choices=("qgc", "waypoints"), required=True, help="qgc: .plan JSON; waypoints: QGC WPL 110 text")
    p.add_argument("-o", "--output", help="output stem (default: the plan file's path without .json)")
    p.set_defaults(func=cmd_export)
    return evaluate
