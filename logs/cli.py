"""``coralguide analyze``: its options (``add_analyze_parser``, which the composition root,
``coralguide/cli.py``, wires) and the command (``cmd_analyze``)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

EXIT_OK = 0
EXIT_BAD_INPUT = 2


def _analyse(path: str, args: argparse.Namespace):
    from coralguide.planfile import load_plan
    from logs.analysis import analyze
    from logs.reader import LogFileError, is_mcap
    from logs.rundata import load_mcap
    from logs.tlog import load_tlog

    plan = load_plan(args.plan) if args.plan else None
    try:
        mcap = is_mcap(path)
    except OSError as exc:
        raise LogFileError(path, "(file)", f"cannot read: {exc.strerror}") from None
    if mcap:
        run = load_mcap(path, plan_override=plan)
    else:
        if plan is None:
            from logs.tlog import looks_like_tlog

            if looks_like_tlog(path):
                raise LogFileError(path, "--plan", "a .tlog holds no plan: give the plan flown with --plan plan.json")
        if plan is None:
            raise LogFileError(path, "(file)", "neither an MCAP run log nor a MAVLink .tlog; give a .mcap from `coralguide run` or a .tlog with --plan")
        run = load_tlog(path, plan, {"asv": args.asv_sysid, "auv": args.auv_sysid})
    return analyze(run, plan_start_unix_s=args.plan_start)


def cmd_analyze(args: argparse.Namespace) -> int:
    """Analyse one log (or two, with --compare); exit 2 on bad input, never a traceback."""
    from coralguide.errors import SourcedError
    from logs.report import format_compare, format_report

    results = []
    for path in [args.log] + ([args.compare] if args.compare else []):
        try:
            results.append(_analyse(path, args))
        except SourcedError as exc:
            print(f"coralguide analyze: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except (OSError, MemoryError) as exc:
            print(f"coralguide analyze: error: {path}: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except Exception as exc:  # a damaged file must not end in a traceback
            print(f"coralguide analyze: error: {path}: cannot be analysed ({type(exc).__name__}: {exc}); "
                  "the file may be damaged", file=sys.stderr)  # fmt: skip
            return EXIT_BAD_INPUT
    summaries = [r.summary for r in results]
    if args.json:  # the table shows its warnings; JSON output gets them on stderr too
        for s in summaries:
            for w in s["warnings"]:
                print(f"coralguide analyze: warning: {w}", file=sys.stderr)
        print(json.dumps(summaries[0] if len(summaries) == 1 else {"a": summaries[0], "b": summaries[1]}, indent=2))
    else:
        print(format_report(summaries[0]) if len(summaries) == 1 else format_compare(*summaries))
    if args.plot:
        from logs.plots import write_plots

        for i, result in enumerate(results):
            directory = args.plot if len(results) == 1 else f"{args.plot}/{'ab'[i]}"
            for path in write_plots(result, directory):
                print(f"plot written to {path}", file=sys.stderr if args.json else sys.stdout)
    return EXIT_OK


def add_analyze_parser(sub: Any) -> None:
    """Register ``coralguide analyze`` on ``sub`` (argparse subparsers)."""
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
