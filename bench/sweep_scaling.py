"""Missions per minute of `coralguide evaluate --fly` with 1 and with W workers, and the ratio.

The same runs (same seeds, so the same scenarios, draws and currents) are flown twice in
this process's lifetime: once on a pool of one worker (the baseline), then on a pool of W;
each prints its own missions per minute and the second the scaling ratio. Each sweep writes
its table and summary under --out (w1/, wW/). On a machine shared with other work the
figures move with its load: the bench prints the load average before and after each sweep.

    python bench/sweep_scaling.py [--runs 20] [--workers 2] [--speedup 10] [--current-max 0.3]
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

from coralguide.cli import _start_simulator_child, build_parser  # noqa: E402
from mission.sweep.cli import cmd_fly  # noqa: E402


def _sweep(out: Path, workers: int, args: argparse.Namespace) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    argv = ["evaluate", "--fly", "--runs", str(args.runs), "--scenarios", *args.scenarios, "--current-max", str(args.current_max),
            "--speedup", str(args.speedup), "--workers", str(workers), "--out", str(out)]
    load_before = os.getloadavg()[0]
    with contextlib.redirect_stdout(io.StringIO()):  # the summary is in the folder; this prints the figures
        cmd_fly(build_parser().parse_args(argv), _start_simulator_child, stream=io.StringIO())
    summary = json.loads((out / "summary.json").read_text())
    this = summary["this_session"]
    print(f"{workers} worker(s): {this['runs']} runs in {this['wall_s']:.0f} s = {this['missions_per_minute']:.2f} missions per minute; "
          f"{summary['passed']} passed, pilot-input failsafe in {summary['pilot_input_lost']}; "
          f"load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after", flush=True)
    return this


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    p.add_argument("--speedup", type=float, default=10.0)
    p.add_argument("--current-max", type=float, default=0.3)
    p.add_argument("--scenarios", nargs="+", default=["open", "bop", "turbine", "bop_turbine", "tank"])
    p.add_argument("--out", default="runs/scaling")
    args = p.parse_args()
    print(f"{args.runs} runs over {', '.join(args.scenarios)}, speed-up {args.speedup:g}, currents up to {args.current_max:g} m/s, "
          f"{os.cpu_count()} cores", flush=True)
    base = _sweep(Path(args.out) / "w1", 1, args)
    more = _sweep(Path(args.out) / f"w{args.workers}", args.workers, args)
    print(f"scaling: {more['missions_per_minute'] / base['missions_per_minute']:.2f}x with {args.workers} workers over 1")


if __name__ == "__main__":
    main()
