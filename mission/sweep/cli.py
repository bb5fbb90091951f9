"""``coralguide evaluate --fly``: its options and what it does.

``coralguide/cli.py`` adds these options to ``evaluate`` and, with ``--fly``, calls
``cmd_fly`` with the function that starts the built-in simulator (``mission`` never imports
``sitl``). Writes ``DIR/runs.csv`` (a row per run), ``DIR/summary.json`` and
``DIR/summary.txt``, ``DIR/sweep.json`` (the sweep's options, for ``--resume``) and the
failing runs' logs in ``DIR/logs/``. Exit codes: 0 every flown run passed, 1 some did not,
2 bad input, 130 stopped by Ctrl-C (what finished is kept).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, Callable

# Only argparse at import time: `coralguide plan` builds this parser too and must stay light.
EXIT_OK, EXIT_FAILURES, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def add_fly_arguments(p: argparse.ArgumentParser) -> None:
    """The ``--fly`` options of ``coralguide evaluate``."""
    g = p.add_argument_group("flown evaluation (--fly): with --fly, --runs is the total number of runs, "
                                "spread over --scenarios in turn, and run i has seed --seed0 + i")
    g.add_argument("--fly", action="store_true", help="fly every run with the executor on the built-in simulator, not just plan it")
    g.add_argument("--current-max", type=float, default=None, metavar="M_S", help="largest current, m/s; each run draws a magnitude up to it and a direction (default 0.3)")
    g.add_argument("--current-variation", metavar="STD,TIME", help="let each run's current wander: standard deviation m/s, correlation time s (e.g. 0.05,60)")
    g.add_argument("--clock", choices=("virtual", "wall"), default="virtual",
                   help="virtual (default): each flight on its own deterministic clock, as fast as the CPU goes, the same "
                        "bytes every time; wall: a simulator process per run at --speedup, over loopback sockets")
    g.add_argument("--speedup", type=float, default=10.0, help="with --clock wall: simulated seconds per wall second of each simulator (default 10)")
    g.add_argument("--world", choices=("sea",), help="the world's preset: sea = --estimation-error realistic --sea-state 3 "
                   "--link loss=0.05,delay=0.05,jitter=0.02 --faults random, a current up to 0.3 m/s that wanders (0.05 m/s, 60 s); "
                   "options given beside it win")
    g.add_argument("--estimation-error", choices=("off", "realistic", "poor", "rtk"), help="how the autopilots' estimates err (default off: the truth)")
    g.add_argument("--sea-state", type=float, metavar="N", help="WMO sea state 0-6 of the waves the boat rides (default 0)")
    g.add_argument("--link", metavar="SPEC", help="both vehicles' links impaired as `coralguide sitl --link` (e.g. loss=0.05,delay=0.05,jitter=0.02)")
    g.add_argument("--faults", choices=("none", "random"), help="random: one run in five meets one fault (mission.sweep.world.FAULTS) "
                   "at 20-70 %% of its plan; the row names it (default none)")
    g.add_argument("--uncertainty", default="auto", metavar="auto|none|SPEC",
                   help="the plans' uncertainty budget: auto (default) the runs' --estimation-error preset's (none with off), none, "
                        "or as `coralguide plan --uncertainty` (asv=0.7,auv=0.2,k=2)")
    g.add_argument("--ugps", action="store_true",
                   help="each run's simulator serves the Water Linked Underwater GPS, and the ROV is registered by its fixes and "
                        "its map kept on them in flight, as `coralguide run --ugps URL --auv-registration ugps` (docs/ugps.md)")
    g.add_argument("--workers", type=int, help="runs at once in a process pool (default: all cores)")
    g.add_argument("--dask", metavar="SCHEDULER", help="run on this Dask distributed scheduler (tcp://HOST:PORT) instead of a local pool")
    g.add_argument("--out", metavar="DIR", help="where the table, summary and failing runs' logs go (default runs/sweep-<UTC time>)")
    g.add_argument("--keep-logs", action="store_true", help="keep every run's MCAP log, not only the failing runs'")
    g.add_argument("--resume", action="store_true", help="continue the sweep in --out DIR: fly only the runs not yet in its table")
    from coralguide.cli_parsers import add_asv_vehicle_option

    add_asv_vehicle_option(g)  # type: ignore[arg-type]


def _out_dir(args: argparse.Namespace) -> Path:
    if args.out:
        return Path(args.out)
    if args.resume:
        raise ValueError("--resume: name the sweep's folder with --out DIR")
    return Path("runs") / f"sweep-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}"


def _check_resume(out: Path, options_dict: dict[str, Any], resume: bool) -> None:
    saved = out / "sweep.json"
    table = out / "runs.csv"
    if not resume:
        if table.exists():
            raise ValueError(f"{table} exists: add --resume to continue that sweep, or give another --out")
        return
    if not saved.exists():
        raise ValueError(f"--resume: {saved} not found; is {out} a sweep's folder?")
    before = json.loads(saved.read_text())
    differ = [k for k in options_dict if k != "runs" and before.get(k) != options_dict[k]]
    if differ:
        raise ValueError(f"--resume: {out} was a sweep with other options ({', '.join(f'{k} {before.get(k)!r}' for k in differ)}); "
                         "give the same options, or another --out")


def cmd_fly(args: argparse.Namespace, start_simulator: Callable[..., Any], *, stream=None) -> int:
    """Run the sweep ``args`` describes; ``start_simulator(scenario, seed, config)`` starts one simulator."""
    import functools

    from mission.sweep.flight import fly_run
    from mission.sweep.progress import SweepProgress
    from mission.sweep.spec import SweepOptions, draw_runs
    from mission.sweep.summary import format_summary, summarise
    from mission.sweep.sweep import StopRequest, install_sigint, run_sweep
    from mission.sweep.table import RunTable, TableError, read_rows

    from coralguide.evaluate import PAPER_SCENARIOS

    stream = stream or sys.stderr
    try:
        world, current_max, variation = sweep_world(args)
        options = SweepOptions(scenarios=tuple(args.scenarios or PAPER_SCENARIOS), runs=args.runs, seed0=args.seed0,
                               current_max_m_s=current_max, current_variation=variation,
                               speedup=args.speedup, asv_vehicle=args.asv_vehicle or "blueboat", clock=args.clock, world=world,
                               uncertainty=args.uncertainty, ugps=bool(getattr(args, "ugps", False)))
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers {args.workers}: must be at least 1")
        if args.workers is not None and args.dask:
            raise ValueError("--workers is for the local pool; a Dask cluster runs one run per worker thread")
        out = _out_dir(args)
        _check_resume(out, options.to_dict(), args.resume)
        _check_scenarios(options.scenarios)
    except ValueError as exc:
        print(f"coralguide evaluate: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps(options.to_dict(), indent=2) + "\n")
    table_path = out / "runs.csv"
    earlier = read_rows(table_path)
    specs = draw_runs(options, skip=[r["run"] for r in earlier])
    task = functools.partial(fly_run, start_simulator=start_simulator, out_dir=str(out), keep_logs=args.keep_logs)
    backend = _backend(args, task)
    print(f"sweep: {len(specs)} run(s) to fly of {options.runs} ({len(earlier)} on file) over {', '.join(options.scenarios)}, "
          f"currents up to {options.current_max_m_s:g} m/s, "
          f"{'virtual time' if options.clock == 'virtual' else f'speed-up {options.speedup:g}'}"
          f"{', the ROV on the UGPS' if options.ugps else ''}, on a {backend.description}; "
          f"table {table_path}", file=stream)
    stop = StopRequest()
    restore = install_sigint(stop)
    progress = SweepProgress(len(specs) + len(earlier), already=len(earlier),
                             failed_already=sum(1 for r in earlier if not r["passed"] and r["outcome"] != "plan-failed"), stream=stream)
    try:
        with RunTable(table_path) as table:
            def on_row(row: dict) -> None:
                table.append(row)
                progress.update(row)
                if row.get("traceback"):  # a bug of ours, not the mission's: say where
                    progress.note(f"run {row['run']}: {row['traceback']}")
            result = run_sweep(specs, backend, on_row=on_row, stop=stop, note=progress.note)
    except TableError as exc:
        print(f"coralguide evaluate: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        progress.close()
        restore()
    rows = read_rows(table_path)
    summary = summarise(rows)
    summary["this_session"] = {"runs": len(result.rows), "wall_s": round(result.wall_s, 1),
                               "missions_per_minute": round(result.missions_per_minute, 3) if result.missions_per_minute else None,
                               "slots": backend.slots, "backend": backend.description, "interrupted": result.interrupted,
                               "dropped_runs": result.dropped, "not_started": result.not_started,
                               "backend_error": result.backend_error}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    text = format_summary(summary)
    (out / "summary.txt").write_text(text + "\n")
    if getattr(args, "json", False):
        print(json.dumps(summary, indent=2))
    else:
        print(text)
    mpm = summary["this_session"]["missions_per_minute"]
    print(f"this session: {len(result.rows)} run(s) in {result.wall_s:.0f} s" + (f" ({mpm:.2f} missions per minute)" if mpm else "")
          + f"; table {table_path}, summary {out / 'summary.json'}", file=stream)
    if result.backend_error is not None:
        print(f"coralguide evaluate: error: the sweep stopped early ({result.backend_error}): {len(rows)} of {options.runs} runs "
              f"on file; continue with the same command and --resume --out {out}", file=sys.stderr)
        return EXIT_FAILURES
    if result.interrupted:
        print(f"stopped by Ctrl-C: {len(rows)} of {options.runs} runs on file"
              + (f", {len(result.dropped)} in flight dropped" if result.dropped else "")
              + f"; continue with the same command and --resume --out {out}", file=stream)
        return EXIT_INTERRUPTED
    flown_failed = [r for r in rows if not r["passed"] and r["outcome"] != "plan-failed"]
    return EXIT_OK if not flown_failed else EXIT_FAILURES


def sweep_world(args: argparse.Namespace):
    """The world (``mission.sweep.world.WorldOptions``), the largest current and its variation
    of ``evaluate --fly``'s options: ``--world``'s preset, then the options given beside it."""
    from dataclasses import replace

    from coralguide.cli_parsers import parse_variation
    from mission.sweep.world import SEA_CURRENT_MAX_M_S, SEA_CURRENT_VARIATION, WORLDS, WorldOptions

    preset = WORLDS[args.world] if getattr(args, "world", None) else WorldOptions()
    given = {k: v for k, v in (("estimation_error", getattr(args, "estimation_error", None)), ("sea_state", getattr(args, "sea_state", None)),
                               ("link", getattr(args, "link", None)), ("faults", getattr(args, "faults", None))) if v is not None}
    world = replace(preset, **given)
    current_max = args.current_max if args.current_max is not None else (SEA_CURRENT_MAX_M_S if args.world else 0.3)
    variation = parse_variation(args.current_variation) if args.current_variation else (SEA_CURRENT_VARIATION if args.world else None)
    return world, current_max, variation


def _check_scenarios(names) -> None:
    from coralguide.errors import SourcedError
    from coralguide.scenario import load_scenario

    for name in names:
        try:
            load_scenario(name)
        except (SourcedError, OSError) as exc:
            raise ValueError(f"--scenarios {name}: {exc}") from None


def _backend(args: argparse.Namespace, task):
    from mission.sweep.backends import DaskBackend, PoolBackend

    if args.dask:
        return DaskBackend(task, args.dask)
    return PoolBackend(task, args.workers)
