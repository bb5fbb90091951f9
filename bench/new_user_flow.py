"""The new user's flow on many draws, judged by the simulator's truth (issue: registration,
honest outcomes, holds that hold).

Per draw (a scenario, the first vehicle, a current up to ``--current-max`` m/s in a random
direction): `coralguide plan`, `coralguide sitl SCENARIO --current ... --dvl off` (the vehicles
boot and drift for real), and 3 s later `coralguide run plan.json --asv ... --auv ... --yes`
with its defaults. A run that stops in preflight is flown again with the fix it names
(`--auv-registration origin`). Printed per run: how it ended and why, and for a flown one the
true mean deviation per vehicle and axis, the contacts from arming on, and each vehicle's
distance from its goal 20 s after "done" (``logs.holding``).

    python bench/new_user_flow.py --draws 10 --speedup 10
"""

from __future__ import annotations

import argparse
import math
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from coralguide.vehicles import VEHICLES  # noqa: E402
from logs.analysis import analyze  # noqa: E402
from logs.rundata import load_mcap  # noqa: E402
from tests.support.cli_processes import coralguide, start_sitl  # noqa: E402

SCENARIOS = ("open", "bop", "turbine", "bop_turbine", "tank")


def _vehicles(scenario: str, current: str, speedup: float) -> tuple[subprocess.Popen, dict[str, str]]:
    return start_sitl(scenario, "--speedup", f"{speedup:g}", f"--current={current}", "--dvl", "off",  # = : it may start with a minus
                      "--duration", "1200", timeout_s=90)


def fly(plan: Path, scenario: str, current: str, speedup: float, log: Path, *extra: str) -> dict:
    sim, urls = _vehicles(scenario, current, speedup)
    if len(urls) < 2:
        sim.kill()
        sim.communicate(timeout=30)
        return {"code": None, "ended": "the simulator did not print both endpoints"}
    try:
        time.sleep(3.0)
        run = coralguide("run", str(plan), "--asv", urls["asv"], "--auv", urls["auv"], "--yes", "--log", str(log), "--hold-s", "25", *extra)
        out, _ = run.communicate(timeout=600)
    finally:
        sim.terminate()
        sim.communicate(timeout=30)
    ended = next((line for line in out.splitlines() if line.startswith("mission ")), "mission ?")
    row = {"code": run.returncode, "ended": ended}
    if not log.exists():
        return row
    summary = analyze(load_mcap(log)).summary
    truth = summary["sources"].get("truth") or {}
    row["contacts"] = len((summary.get("contacts") or {}).get("in_flight") or [])
    row["deviation"] = {v: (truth.get("deviation") or {}).get(v) for v in VEHICLES}
    row["holding"] = truth.get("holding")
    return row


def _line(row: dict) -> str:
    text = f"exit {row['code']}: {row['ended'][:240]}"
    dev = row.get("deviation") or {}
    if row["code"] == 0 and all(dev.get(v) for v in VEHICLES):
        parts = [f"{v} {'/'.join(f'{x:.0f}' for x in dev[v]['mean_abs_mm'])} mm" for v in VEHICLES]
        held = row.get("holding") or {}
        at20 = [f"{v} {(held.get(v) or {}).get('at_mm', {}).get('20')}" for v in VEHICLES]
        text += f"\n      true mean N/E/D: {', '.join(parts)}; contacts from arming {row.get('contacts')}; from goal 20 s after done [mm]: {', '.join(at20)}"
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--current-max", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="new-user-"))
    stopped = flown = 0
    for i in range(args.draws):
        scenario, first = SCENARIOS[i % len(SCENARIOS)], VEHICLES[(i // len(SCENARIOS)) % 2]
        speed, angle = rng.uniform(0.05, args.current_max), rng.uniform(0, 2 * math.pi)
        current = f"{speed * math.cos(angle):.3f},{speed * math.sin(angle):.3f},0"
        plan = work / f"{i}.plan.json"
        subprocess.run([sys.executable, "-m", "coralguide.cli", "plan", scenario, "--first", first, "-o", str(plan)], check=True,
                       capture_output=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        print(f"draw {i}: {scenario}, {first} first, current {current} m/s ({speed:.2f})")
        row = fly(plan, scenario, current, args.speedup, work / f"{i}.mcap")
        print("  defaults:", _line(row))
        if "preflight failed" in row["ended"]:
            stopped += 1
            fixed = fly(plan, scenario, current, args.speedup, work / f"{i}-origin.mcap", "--auv-registration", "origin")
            print("  --auv-registration origin:", _line(fixed))
            flown += int(fixed["code"] == 0)
        sys.stdout.flush()
    print(f"{stopped} of {args.draws} stopped in preflight with the defaults; {flown} of them completed when flown with the fix named; logs in {work}")


if __name__ == "__main__":
    main()
