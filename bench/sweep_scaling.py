"""Missions per minute of `coralguide evaluate --fly` in virtual time against the wall clock, 1 and W workers.

The same runs (same seeds, so the same scenarios, draws and currents) are flown four times in
one bench run: on the wall clock at --speedup (a simulator child process per run, over loopback
sockets) with 1 worker and with W, then in virtual time (``hardware.virtual_time``: the
simulator a thread of the flight, one deterministic clock, as fast as the CPU goes) with 1 and
with W. Each prints its missions per minute; then the ratios (virtual over wall, W over 1) and
whether the two virtual tables are the same, row for row. Each sweep writes its table and
summary under --out (wall-w1/, ...). The load average before and after each sweep is printed:
on a machine shared with other work the figures move with it.

    python bench/sweep_scaling.py [--runs 30] [--workers 2] [--speedup 10] [--current-max 0.3]
                                  [--scenarios open bop turbine bop_turbine tank] [--out runs/scaling]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from coralguide.cli import _start_simulator, build_parser  # noqa: E402
from mission.sweep.cli import cmd_fly  # noqa: E402
from mission.sweep.table import read_rows  # noqa: E402


def _sweep(out: Path, workers: int, clock: str, args: argparse.Namespace) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    argv = ["evaluate", "--fly", "--runs", str(args.runs), "--scenarios", *args.scenarios, "--current-max", str(args.current_max),
            "--clock", clock, "--speedup", str(args.speedup), "--workers", str(workers), "--out", str(out)]
    load_before = os.getloadavg()[0]
    with contextlib.redirect_stdout(io.StringIO()):  # the summary is in the folder; this prints the figures
        cmd_fly(build_parser().parse_args(argv), _start_simulator, stream=io.StringIO())
    summary = json.loads((out / "summary.json").read_text())
    this = summary["this_session"]
    pace = "virtual time" if clock == "virtual" else f"wall clock at {args.speedup:g}x"
    print(f"{pace}, {workers} worker(s): {this['runs']} runs in {this['wall_s']:.0f} s = {this['missions_per_minute']:.2f} missions "
          f"per minute; {summary['passed']} passed; load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after", flush=True)
    return this


def _table(out: Path) -> list[dict]:
    return sorted(({k: v for k, v in r.items() if k != "log"} for r in read_rows(out / "runs.csv")), key=lambda r: r["run"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=30)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    p.add_argument("--speedup", type=float, default=10.0)
    p.add_argument("--current-max", type=float, default=0.3)
    p.add_argument("--scenarios", nargs="+", default=["open", "bop", "turbine", "bop_turbine", "tank"])
    p.add_argument("--out", default="runs/scaling")
    args = p.parse_args()
    print(f"{args.runs} runs over {', '.join(args.scenarios)}, currents up to {args.current_max:g} m/s, {os.cpu_count()} cores", flush=True)
    out = Path(args.out)
    figures = {(clock, w): _sweep(out / f"{clock}-w{w}", w, clock, args) for clock in ("wall", "virtual") for w in (1, args.workers)}
    mpm = {key: this["missions_per_minute"] for key, this in figures.items()}
    for w in (1, args.workers):
        print(f"virtual over wall, {w} worker(s): {mpm[('virtual', w)] / mpm[('wall', w)]:.2f}x")
    for clock in ("wall", "virtual"):
        print(f"{clock}: {args.workers} workers over 1: {mpm[(clock, args.workers)] / mpm[(clock, 1)]:.2f}x")
    same = _table(out / "virtual-w1") == _table(out / f"virtual-w{args.workers}")
    print(f"the two virtual-time tables (1 and {args.workers} workers): {'identical, row for row' if same else 'DIFFER'}")


if __name__ == "__main__":
    main()
