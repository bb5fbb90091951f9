"""The built-in simulator's options of ``coralguide sitl`` (``--fast-boot``,
``--estimation-error``, ``--sea-state``, ``--fault``, ``--link``, ``--radio``), as ``coralguide/cli.py`` registers them.

``simulator_kwargs(args)`` is what ``sitl.command.run_sitl`` takes; checking the values is
``run_sitl``'s job (errors name the option and the fix).
"""

from __future__ import annotations

import argparse
from typing import Any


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
