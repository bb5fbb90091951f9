"""The built-in simulator's options of ``coralguide sitl`` (argparse only, cheap to import).

``coralguide/cli.py`` registers them with ``add_simulator_arguments`` and hands
``simulator_kwargs(args)`` to ``sitl.command.run_sitl``; checking their values is
``run_sitl``'s job (errors name the option and the fix).
"""

from __future__ import annotations

import argparse
from typing import Any


def add_simulator_arguments(parser: argparse.ArgumentParser) -> None:
    """--fast-boot, --estimation-error, --sea-state and --fault (repeatable)."""
    parser.add_argument("--fast-boot", action="store_true",
                        help="vehicles ready within about a second instead of the firmware's start-up (EKF, GPS fix, origin: tens of seconds)")
    parser.add_argument("--estimation-error", metavar="PRESET", default="off",
                        help="how the autopilots' position estimates err: off (the truth; default), realistic, poor")
    parser.add_argument("--sea-state", type=float, default=0.0, metavar="CODE",
                        help="WMO sea state 0 (flat; default) .. 6 of the waves the boat rides")
    parser.add_argument("--fault", action="append", metavar="[VEHICLE:]KIND[:ARG][@T][+D]",
                        help="inject a fault, e.g. auv:leak@120, battery:drain=3x, dvl-dropout@60+20, gps-loss@90+30, "
                             "thruster:3@100, ekf-variance@30+10, asv:link-drop@60+10 (repeatable; see the README)")  # fmt: skip


def simulator_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of ``run_sitl`` these options give."""
    return {
        "fast_boot": bool(args.fast_boot),
        "estimation_error": args.estimation_error,
        "sea_state": float(args.sea_state),
        "faults": tuple(args.fault or ()),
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
    return given
