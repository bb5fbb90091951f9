"""The ``coralguide`` command: the composition root.

This is the one module of ``coralguide`` that may import the other rooms. Each room owns its
commands and their options (``coralguide.commands``: scenarios, plan, check, evaluate, export;
``sitl.cli``: sitl; ``mission.cli``: run, tui, upload, demo, and ``mission.sweep.cli``: evaluate
``--fly``; ``logs.cli``: analyze); this module only wires them, and hands the flight commands the
built-in simulator (``_start_simulator``), which mission never imports. The rooms import what a
command needs inside it, so that ``coralguide plan`` never loads the simulator or MAVLink. Exit
codes: 0 success, 1 a check found violations, 2 bad input (the message names the file, the field
and the fix), 130 interrupted.
"""

from __future__ import annotations

import argparse
import re
import sys
from typing import Sequence

from coralguide.commands import EXIT_BAD_INPUT, EXIT_OK, EXIT_VIOLATIONS, add_planning_commands
from coralguide.commands import cmd_evaluate as cmd_table_one

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_VIOLATIONS", "build_parser", "joined_signed_values", "main"]


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``evaluate``: Table I (the planning core's), or with ``--fly`` the flown sweep (mission's) on the built-in simulator."""
    if not args.fly:
        return cmd_table_one(args)
    from mission.sweep.cli import cmd_fly

    if args.link:  # the simulator's syntax, checked before any run starts (mission never imports sitl)
        from sitl.mavlink.impairment import parse_links

        try:
            parse_links([args.link], source="--link")
        except ValueError as exc:
            print(f"coralguide evaluate: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    return cmd_fly(args, _start_simulator)


def build_parser() -> argparse.ArgumentParser:
    """The whole command line: every room's commands, wired."""
    from logs.cli import add_analyze_parser
    from mission.cli import add_demo_parser, add_parsers
    from mission.sweep.cli import add_fly_arguments
    from sitl.cli import add_sitl_parser

    parser = argparse.ArgumentParser(prog="coralguide", description="Tether-aware planning for a BlueBoat + BlueROV2 pair.")
    sub = parser.add_subparsers(dest="command", required=True)
    evaluate = add_planning_commands(sub)
    add_fly_arguments(evaluate)
    evaluate.set_defaults(func=cmd_evaluate)
    add_sitl_parser(sub)
    add_parsers(sub)
    add_demo_parser(sub, _start_simulator)
    add_analyze_parser(sub)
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
