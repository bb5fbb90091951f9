"""The ``coralguide`` command: the composition root.

This is the one module of ``coralguide`` that may import the other rooms; it does so
lazily, inside the subcommand that needs them, so that ``coralguide plan`` never loads
the simulator or MAVLink. Exit codes: 0 success, 1 a check found violations, 2 bad
input (the message names the file, the field and the fix), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Sequence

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
    if args.fly:  # flown, not just planned: mission/sweep, with the built-in simulator handed in
        from mission.sweep.cli import cmd_fly

        if args.link:  # the simulator's syntax, checked before any run starts (mission never imports sitl)
            from sitl.mavlink.impairment import parse_links

            try:
                parse_links([args.link], source="--link")
            except ValueError as exc:
                print(f"coralguide evaluate: error: {exc}", file=sys.stderr)
                return 2
        return cmd_fly(args, _start_simulator)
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


def cmd_sitl(args: argparse.Namespace) -> int:
    from coralguide.scenario import load_scenario
    from sitl.ardupilot.launcher import SitlLaunchError
    from sitl.cli_options import given_simulator_options, simulator_kwargs
    from coralguide.cli_parsers import parse_current, parse_variation
    from sitl.command import parse_dvl, parse_ugps, parse_ugps_antenna, run_ardupilot, run_sitl

    scenario = load_scenario(args.scenario, asv_vehicle=args.asv_vehicle)
    try:
        current = parse_current(args.current)
        if args.speedup < 0:
            raise ValueError(f"--speedup {args.speedup:g}: must be positive, or 0 for as fast as possible")
        if args.ardupilot:
            if args.speedup == 0:
                raise ValueError("--speedup 0 (unpaced) is for the built-in simulator; ArduPilot SITL needs a positive speed-up")
            if given_simulator_options(args):
                raise ValueError(f"{', '.join(given_simulator_options(args))}: for the built-in simulator; with --ardupilot use SITL's SIM_* parameters")
            return run_ardupilot(scenario, args.ardupilot, physics=args.physics, speedup=args.speedup, current=current, seed=args.seed, duration_s=args.duration)
        return run_sitl(scenario, speedup=args.speedup, asv=args.asv, auv=args.auv, current=current,
                        current_variation=parse_variation(args.current_variation), seed=args.seed,
                        duration_s=args.duration, dvl=parse_dvl(args.dvl), ugps=parse_ugps(args.ugps),
                        ugps_antenna=parse_ugps_antenna(args.ugps_antenna), **simulator_kwargs(args))
    except SitlLaunchError as exc:
        print(f"coralguide sitl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:
        print(f"coralguide sitl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def cmd_analyze(args: argparse.Namespace) -> int:
    from logs.cli import cmd_analyze as analyze

    return analyze(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="coralguide", description="Tether-aware planning for a BlueBoat + BlueROV2 pair.")
    sub = parser.add_subparsers(dest="command", required=True)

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
    from mission.cli import add_asv_vehicle_option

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
    from mission.sweep.cli import add_fly_arguments

    add_fly_arguments(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("export", help="write one QGroundControl / Mission Planner mission per vehicle")
    p.add_argument("plan", help="plan file (JSON)")
    p.add_argument("--format", choices=("qgc", "waypoints"), required=True, help="qgc: .plan JSON; waypoints: QGC WPL 110 text")
    p.add_argument("-o", "--output", help="output stem (default: the plan file's path without .json)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("sitl", help="simulated BlueROV2 (ArduSub) and BlueBoat (ArduRover) on MAVLink, until stopped")
    p.add_argument("scenario", nargs="?", default="bop", help="built-in scenario or .toml file (default: bop)")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second; 0 = as fast as possible (default 1)")
    p.add_argument("--asv", action="append", metavar="CONN",
                   help="boat endpoint: tcpin:HOST:PORT, udpin:HOST:PORT or udpout:HOST:PORT (repeatable; default tcpin:127.0.0.1:5770)")
    p.add_argument("--auv", action="append", metavar="CONN", help="ROV endpoint, as --asv (default tcpin:127.0.0.1:5760)")
    p.add_argument("--current", metavar="N,E,D", help="uniform water current in m/s, NED (default none)")
    p.add_argument("--current-variation", metavar="STD,TIME",
                   help="slow random variation of the current: standard deviation m/s, correlation time s (e.g. 0.05,60)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the current's variation (default 0)")
    p.add_argument("--duration", type=float, help="stop after this many simulated seconds (with --ardupilot: wall seconds; default: run until Ctrl-C)")
    p.add_argument("--dvl", default="127.0.0.1:16171", metavar="HOST:PORT",
                   help="serve the ROV's DVL as a Water Linked A50 (TCP JSON) here, or 'off' (default 127.0.0.1:16171)")
    p.add_argument("--ugps", default="off", metavar="HOST:PORT",
                   help="serve the ROV's position as a Water Linked Underwater GPS G2 (HTTP JSON API) here, e.g. 127.0.0.1:8094, or 'off' (default; see docs/ugps.md)")
    p.add_argument("--ugps-antenna", default="boat", metavar="boat|N,E[,HEADING]",
                   help="the Underwater GPS antenna: on the boat (default) or fixed at plan N,E metres with HEADING degrees (a tank)")
    p.add_argument("--fast-boot", action="store_true", help="vehicles ready within about a second instead of the firmware's start-up (tens of seconds)")
    p.add_argument("--estimation-error", metavar="PRESET", default="off", help="how the autopilots' position estimates err: off (default), realistic, poor, rtk (the boat on RTK GPS)")
    p.add_argument("--sea-state", type=float, default=0.0, metavar="CODE", help="WMO sea state 0 (flat; default) .. 6 of the waves the boat rides")
    p.add_argument("--fault", action="append", metavar="SPEC", help="[VEHICLE:]KIND[:ARG][@T][+D], e.g. auv:leak@120, gps-loss@90+30 (repeatable; see docs/simulator.md)")
    p.add_argument("--link", action="append", metavar="[VEHICLE:]SPEC",
                   help="impaired link, e.g. loss=0.2,delay=0.1,jitter=0.05,rate=57600 (both vehicles, or auv:/asv:; see docs/simulator.md)")
    p.add_argument("--radio", metavar="CONN", help="serve both vehicles on this one endpoint (tcpin:/udpin:/udpout:HOST:PORT), merged as "
                   "the boat's router would; --link then impairs the radio as a whole (docs/radio.md)")
    p.add_argument("--ardupilot", metavar="DIR", help="run real ardusub/ardurover SITL binaries from DIR instead of the built-in vehicles")
    p.add_argument("--physics", choices=("builtin", "coralguide"), default="builtin",
                   help="with --ardupilot: the binaries' own physics, or this project's world, tether and current via ArduPilot's JSON interface")
    add_asv_vehicle_option(p)
    p.set_defaults(func=cmd_sitl)

    from mission.cli import add_demo_parser, add_parsers

    add_parsers(sub)
    add_demo_parser(sub, _start_simulator)
    p = sub.add_parser("analyze", help="deviation from the plan, tether, arrival skew and Table I of a run log (.mcap) or telemetry log (.tlog)")
    p.add_argument("log", help="run log (.mcap from `coralguide run`/`demo`) or MAVLink telemetry log (.tlog, with --plan)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--plot", metavar="DIR", help="write paths.png, deviation.png and tether.png into DIR")
    p.add_argument("--compare", metavar="OTHER", help="a second log (.mcap or .tlog) to put side by side")
    p.add_argument("--plan", metavar="PLAN.json", help="the plan flown: required for a .tlog; for a .mcap it replaces the recorded plan 0")
    p.add_argument("--plan-start", type=float, metavar="UNIX_S", help="when the plan's clock started, for logs without the executor's state (default: from the motion)")
    p.add_argument("--asv-sysid", type=int, default=2, help="MAVLink system id of the boat in a .tlog (default 2)")
    p.add_argument("--auv-sysid", type=int, default=1, help="MAVLink system id of the ROV in a .tlog (default 1)")
    p.set_defaults(func=cmd_analyze)
    return parser


def _start_simulator(scenario: str, seed: int | None, config: dict, *, ugps: bool = False, timebase=None):
    """The built-in simulator (``coralguide demo``, ``evaluate --fly``); mission never imports sitl.
    On the wall clock a child process on loopback sockets; on a virtual timebase
    (``hardware.virtual_time``) a thread of the flight itself, each vehicle on an in-memory pipe
    (its ``transport_factory`` opens them). ``ugps``: also serve the Underwater GPS API (its URL in
    ``endpoints.ugps_url``: over HTTP on the wall clock; in virtual time in memory, the flight's
    client reaching it through ``ugps_transport``, ``hardware.ugps_memory``)."""
    from sitl.child import SimulatorChild, SimulatorSpec

    spec = SimulatorSpec(scenario, seed, config, ugps=ugps)
    if timebase is None or not timebase.virtual:
        return SimulatorChild(spec)
    from dataclasses import replace

    from hardware.memory_transport import MemoryPipes
    from hardware.ugps_memory import MemoryUgpsTransport
    from sitl.in_process import InProcessSimulator

    pipes = MemoryPipes(("asv", "auv", "radio"), timebase)
    return InProcessSimulator(replace(spec, dvl=False), pipes.pipes, clock=timebase.monotonic, sleep=timebase.sleep,
                              thread=timebase.Thread, transport_factory=pipes.transport_factory,
                              ugps_transport=lambda handle: MemoryUgpsTransport(handle, timebase))


# Options whose value is a comma-separated list of numbers that may start with a minus
# (``--current -0.1,0.05,0``): argparse would take such a value for an option of its own.
_SIGNED_LISTS = ("--current", "--ugps-antenna")
_SIGNED_LIST = re.compile(r"^-\d*\.?\d+(,-?\d*\.?\d+)*$")


def joined_signed_values(argv: Sequence[str]) -> list[str]:
    """``--current -0.1,0,0`` as ``--current=-0.1,0,0``, so that a current toward the south or west
    needs no ``=``; everything else as given."""
    out: list[str] = []
    for token in argv:
        if out and out[-1] in _SIGNED_LISTS and _SIGNED_LIST.match(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``coralguide`` console script."""
    from coralguide.errors import SourcedError
    from coralguide.export import PlanError

    args = build_parser().parse_args(joined_signed_values(sys.argv[1:] if argv is None else list(argv)))
    handled: tuple[type[BaseException], ...] = (SourcedError, PlanError, OSError)
    if args.command in ("run", "demo", "upload", "tui"):  # only the flight commands load hardware/
        from hardware.signing import SigningKeyError
        from hardware.transport import ConnectionStringError

        handled += (SigningKeyError, ConnectionStringError)
    try:
        return int(args.func(args))
    except handled as exc:
        print(f"coralguide {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
