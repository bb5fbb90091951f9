"""The ``coralguide sitl`` command: its options and what runs them.

``add_sitl_parser`` registers the command on the ``coralguide`` command line (the composition
root, ``coralguide.cli``, wires it); ``cmd_sitl`` runs the built-in vehicles
(``sitl.command.run_sitl``) or real ArduPilot SITL (``--ardupilot``, ``run_ardupilot``).
``simulator_kwargs(args)`` is what ``run_sitl`` takes of the built-in simulator's own options
(``--fast-boot``, ``--estimation-error``, ``--sea-state``, ``--fault``, ``--link``, ``--radio``);
checking their values is ``run_sitl``'s job (errors name the option and the fix). The simulator
is imported inside ``cmd_sitl``, so that building the command line stays light.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from coralguide.cli_parsers import add_asv_vehicle_option
from coralguide.commands import EXIT_BAD_INPUT


def cmd_sitl(args: argparse.Namespace) -> int:
    """Run the simulated vehicles (or real ArduPilot SITL with ``--ardupilot``) until stopped."""
    from coralguide.scenario import load_scenario
    from sitl.ardupilot.launcher import SitlLaunchError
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


def add_sitl_parser(sub: Any) -> None:
    """Register ``coralguide sitl`` on ``sub`` (argparse subparsers)."""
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


def simulator_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of ``run_sitl`` these options give."""
    return {
        "fast_boot": bool(args.fast_boot),
        "estimation_error": args.estimation_error,
        "sea_state": float(args.sea_state),
        "faults": tuple(args.fault or ()),
        "links": tuple(getattr(args, "link", None) or ()),
        "radio": getattr(args, "radio", None),
    }


def given_simulator_options(args: argparse.Namespace) -> list[str]:
    """The options given that only the built-in simulator understands (for --ardupilot's refusal)."""
    given = []
    if args.fast_boot:
        given.append("--fast-boot")
    if args.estimation_error != "off":
        given.append("--estimation-error")
    if args.sea_state:
        given.append("--sea-state")
    if args.fault:
        given.append("--fault")
    if getattr(args, "link", None):
        given.append("--link")
    if getattr(args, "ugps", "off") != "off":
        given.append("--ugps")
    if getattr(args, "radio", None):
        given.append("--radio")
    return given
