"""The ROV on DVL only against DVL + Water Linked UGPS, and the boat on its GPS against RTK, by the truth
(issue 20's figures).

Per draw (a seed: the estimation errors, the USBL's errors, the sea), for each ``--presets`` entry
(``--estimation-error`` of the built-in simulator), ``bop`` planned ROV first, a 0.08/0.05 m/s current,
the firmware's start-up (the ROV drifts before the run), speed-up ``--speedup``:

- DVL only: registered by ``origin``; DVL + UGPS: ``--ugps`` and ``--auv-registration ugps`` (the
  topside's GNSS ``--topside-gnss-m``, 1-sigma per axis; 0.02 an RTK receiver), the same draw;
- the ROV's true mean and max deviation from the plan per axis (SIM_STATE), the registration error at
  the plan's start (what the executor believes minus the truth, horizontal), the in-flight map
  corrections (count, per minute of vehicle time, mean and max size) and restarts of the map; the
  ROV's mean |belief - truth| in flight; whether each flight reached the plan's end ("flown") and
  did so without a contact ("clean");
- the boat's true mean deviation with ``realistic`` GPS (the realistic DVL-only flight) and, in a
  flight of its own, with ``rtk``.

Flights run one at a time (the machine's cores are shared). Judged by ``coralguide analyze``'s truth.

    python bench/ugps_accuracy.py --draws 20 --presets realistic,poor   # ~130 s wall per draw
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.support.flight_harness import DEFAULT_OPTIONS, fly_scenario, planned

from logs.rundata import load_mcap
from mission.executor.preflight import PreflightOptions

CURRENT = (0.08, 0.05, 0.0)


def _fly(plan, preset: str, seed: int, log: Path, *, ugps: bool, speedup: float, topside_m: float, clock: str | None = None):
    options = replace(DEFAULT_OPTIONS, preflight=PreflightOptions(auv_registration="ugps" if ugps else "origin"))
    world = {"estimation_error": preset, "seed": seed, "ugps_gnss_sigma_m": topside_m}
    return fly_scenario("bop", data=plan, options=options, current=CURRENT, ugps=ugps, fast_boot=False, speedup=speedup, world=world,
                        timeout_s=300.0, log_path=log, clock=clock or ("wall" if ugps else "virtual"))


def _row(flight, log: Path) -> dict:
    truth = flight.truth
    auv = truth["deviation"]["auv"]
    corr = [e for e in flight.events if e.kind == "ugps" and "correction_ne" in e.data]
    sizes = np.array([np.hypot(*e.data["correction_ne"]) for e in corr]) if corr else np.zeros(0)
    times = [e.vehicle_time_s for e in flight.events if e.vehicle_time_s is not None]
    span_min = (max(times) - min(times)) / 60.0 if len(times) > 1 else float("nan")
    return {
        "completed": flight.result.completed,
        "flown": flight.result.completed or flight.result.reason.startswith("plan flown"),  # to its end (a contact on the way or not)
        "contacts": int(flight.result.contacts), "reason": flight.result.reason,
        "mean": auv["mean_abs_mm"][:2], "max": auv["max_abs_mm"][:2],
        "boat_mean": truth["deviation"]["asv"]["mean_abs_mm"][:2],
        "belief_mm": (flight.analysis.get("estimate_vs_truth") or {}).get("auv", {}).get("mean_abs_mm", [np.nan, np.nan])[:2],
        "start_error_mm": _plan_start_error_mm(log),
        "corrections": len(corr), "per_min": len(corr) / span_min if corr else 0.0,
        "corr_mean_mm": 1000 * float(sizes.mean()) if len(sizes) else 0.0, "corr_max_mm": 1000 * float(sizes.max()) if len(sizes) else 0.0,
        "restarts": sum(1 for e in flight.events if e.kind == "ugps" and e.data.get("reset")),
    }


def _plan_start_error_mm(log: Path) -> float | None:
    """The ROV's belief (plan frame, the executor's state stream) minus the truth (SIM_STATE),
    horizontal, at the plan's start (its first 'running' state), from the run log."""
    run = load_mcap(log)
    states, truth = run.states, run.truth.get("auv")
    if states is None or truth is None or not len(truth):
        return None
    running = np.flatnonzero(states.state == "running")
    if not len(running):
        return None
    i = int(running[0])
    belief = states.estimate["auv"].position_ned[i, :2]
    at = states.log_ns[i]
    true = [np.interp(at, truth.log_ns, truth.position_ned[:, k]) for k in (0, 1)]
    return 1000.0 * float(np.hypot(belief[0] - true[0], belief[1] - true[1]))


def _fmt(values) -> str:
    return "/".join(f"{v:.0f}" for v in values)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=20, help="seeds 1..N (the issue wants 20 or more)")
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--presets", default="realistic,poor")
    ap.add_argument("--speedup", type=float, default=4.0, help="at most 4 for UGPS flights (fixes are stamped on read)")
    ap.add_argument("--clock", choices=("wall", "virtual"), default=None,
                    help="default (as docs/ugps.md's figures were measured): the UGPS flights on the wall clock (a simulator "
                         "process, HTTP, --speedup), the others in virtual time; wall or virtual: every flight so (virtual: "
                         "each on its own deterministic clock, the UGPS in memory)")
    ap.add_argument("--topside-gnss-m", type=float, default=0.02, help="the UGPS topside's GNSS, 1-sigma per axis (m)")
    ap.add_argument("--no-rtk", action="store_true", help="skip the boat-on-rtk flights")
    args = ap.parse_args()
    presets = [p.strip() for p in args.presets.split(",") if p.strip()]
    plan = planned("bop", "auv")
    rows: dict[tuple[str, str], list[dict]] = {}
    started = time.monotonic()
    work = Path(tempfile.mkdtemp(prefix="ugps-accuracy-"))
    print(f"run logs in {work}")
    for seed in range(args.first_seed, args.first_seed + args.draws):
        for preset in presets:
            for mode in ("dvl", "ugps"):
                log = work / f"{seed}-{preset}-{mode}.mcap"
                flight = _fly(plan, preset, seed, log, ugps=mode == "ugps", speedup=args.speedup, topside_m=args.topside_gnss_m,
                              clock=args.clock)
                row = _row(flight, log)
                rows.setdefault((preset, mode), []).append(row)
                print(f"seed {seed} {preset:9s} {mode:4s}: {'completed' if row['completed'] else row['reason'][:70]}; ROV true mean N/E "
                      f"{_fmt(row['mean'])} max {_fmt(row['max'])} mm; at the plan's start off by {row['start_error_mm'] or float('nan'):.0f} mm; "
                      f"belief - truth mean {_fmt(row['belief_mm'])} mm; "
                      f"{row['corrections']} corrections, {row['restarts']} restarts; boat {_fmt(row['boat_mean'])} mm", flush=True)
        if not args.no_rtk:
            log = work / f"{seed}-rtk-dvl.mcap"
            flight = _fly(plan, "rtk", seed, log, ugps=False, speedup=args.speedup, topside_m=args.topside_gnss_m,
                              clock=args.clock)
            row = _row(flight, log)
            rows.setdefault(("rtk", "dvl"), []).append(row)
            print(f"seed {seed} rtk       dvl : boat true mean N/E {_fmt(row['boat_mean'])} mm", flush=True)
    print(f"\n{args.draws} draws (seeds {args.first_seed}-{args.first_seed + args.draws - 1}), speed-up {args.speedup:g}, "
          f"topside GNSS {args.topside_gnss_m:g} m, {time.monotonic() - started:.0f} s wall")
    print("ROV, by the truth (mm; belief N/E: mean |belief - truth|; mean over draws of each flight's mean |dev| and of its max |dev|, per axis N/E; flown: to the plan's "
          "end, clean: and no contact; start err: |belief - truth| at the plan's start; corrections of the map in flight):")
    print(f"{'preset':10s} {'mode':5s} {'flown':>5s} {'clean':>5s} {'mean N/E':>11s} {'max N/E':>11s} {'start err':>10s} {'belief N/E':>11s} {'corr/min':>9s} "
          f"{'corr mean':>10s} {'corr max':>9s} {'restarts':>9s}")
    for (preset, mode), rs in rows.items():
        if preset == "rtk":
            continue
        done, flown = sum(r["completed"] for r in rs), sum(r["flown"] for r in rs)
        mean = np.mean([r["mean"] for r in rs], axis=0)
        mx = np.mean([r["max"] for r in rs], axis=0)
        start = np.mean([r["start_error_mm"] for r in rs if r["start_error_mm"] is not None] or [np.nan])
        print(f"{preset:10s} {mode:5s} {flown:>2d}/{len(rs):<2d} {done:>2d}/{len(rs):<2d} {_fmt(mean):>11s} {_fmt(mx):>11s} {start:>10.0f} "
              f"{_fmt(np.nanmean([r['belief_mm'] for r in rs], axis=0)):>11s} {np.mean([r['per_min'] for r in rs]):>9.1f} {np.mean([r['corr_mean_mm'] for r in rs]):>10.0f} "
              f"{np.max([r['corr_max_mm'] for r in rs]):>9.0f} {np.mean([r['restarts'] for r in rs]):>9.1f}")
    for preset in presets:
        dvl, ugps = rows.get((preset, "dvl"), []), rows.get((preset, "ugps"), [])
        ratios = [np.linalg.norm(u["mean"]) / max(np.linalg.norm(d["mean"]), 1e-9) for d, u in zip(dvl, ugps)]
        if ratios:
            print(f"{preset}: UGPS / DVL-only horizontal-norm true mean, per draw: {', '.join(f'{r:.2f}' for r in ratios)}; "
                  f"halved on {sum(r <= 0.5 for r in ratios)} of {len(ratios)}; on both N and E: "
                  f"{sum(all(np.asarray(u['mean']) <= 0.5 * np.asarray(d['mean'])) for d, u in zip(dvl, ugps))} of {len(ratios)}")
    boat = {k: rows.get((k, "dvl"), []) for k in ("realistic", "rtk")}
    if boat["realistic"] and boat["rtk"]:
        print("boat, true mean N/E (mm, mean over draws): realistic GPS "
              f"{_fmt(np.mean([r['boat_mean'] for r in boat['realistic']], axis=0))}, rtk {_fmt(np.mean([r['boat_mean'] for r in boat['rtk']], axis=0))}")


if __name__ == "__main__":
    main()
