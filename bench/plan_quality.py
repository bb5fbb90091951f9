"""Plan quality judged from the positions alone, before/after figures in one run.

An independent verifier (it imports nothing from ``coralguide.verify``) reads each plan's
sampled positions and differentiates them itself, with central differences on the
plan's own samples (0.1 s):

- speed: the largest chord speed |p[i+1] - p[i]| / dt, over ``max_speed``;
- total acceleration (along the path and across it): the three-point second difference
  |p[i+1] - 2 p[i] + p[i-1]| / dt^2 at every interior sample, over ``max_accel`` (also
  np.gradient applied twice, a 0.2 s stencil that halves a one-sample corner: the
  milder reading of issue 10's first figures);
- the boat's turning radius 1 / kappa, kappa = |v x a| / |v|^3 in the horizontal plane,
  where the boat moves (horizontal speed above ``--moving``, default 0.05 m/s), against
  its ``min_turn_radius`` ("below" means under 0.99 x it); the length of path below it;
- the velocity column against the positions' central first difference (largest |dv|);
- the follower's path length over the baseline planner's (``PlannerOptions(baseline=True)``)
  for the same draw and first vehicle;
- planning latency (``time.perf_counter`` around ``plan()``).

Plans: ``--plans N`` randomised draws (seeds 0..N/2-1, each with both first vehicles;
seed s uses built-in scenario number s mod 5, as ``coralguide plan NAME --seed s --first
asv|auv`` would), plus the ten built-in cases (five scenarios x two first vehicles,
unrandomised), whose latency is the median of ``--repeats`` runs.

It uses only the API that the planner had before and after its rework of issue 10
(``plan``, ``PlannerOptions``, ``load_scenario``, ``randomized``, and the plan dict's
``t``, ``vehicles/*/position|velocity`` and ``limits``), so it runs on either checkout:

    python bench/plan_quality.py                       # the coralguide importable here
    python bench/plan_quality.py --checkout /tmp/before /work/main --plans 80

With checkouts, each is measured in its own child process (one after the other, never at
once) with ``PYTHONPATH`` set to it; the table gives one column per checkout. The built-in
latencies are then taken again in one worker process per checkout, the workers planning
the same case in turn (only one computes at a time), so both see the same machine load,
and for two checkouts the ratio second/first is printed. Nothing is asserted.
"""

from __future__ import annotations

import os

# One BLAS thread, as bench/plan_latency.py: the machine's 2 cores are shared.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from coralguide.vehicles import VEHICLES

SCENARIOS = ("open", "bop", "turbine", "bop_turbine", "tank")
FIRSTS = VEHICLES
OVER_ACCEL = 1.25  # a plan "breaks" the acceleration limit past this ratio (issue 10)
RADIUS_TOL = 0.01  # the boat is "below" its min radius under (1 - tol) x min_turn_radius


# ---------------------------------------------------------------- independent verifier

def _differences(t_s: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chord speeds (n-1), central velocity (n-2, 3) and second difference (n-2, 3)."""
    h = np.diff(t_s)
    chord = np.diff(pos, axis=0)
    speed = np.linalg.norm(chord, axis=1) / h
    h1, h2 = h[:-1, None], h[1:, None]
    vel = (pos[2:] - pos[:-2]) / (h1 + h2)
    acc = 2.0 * (chord[1:] / h2 - chord[:-1] / h1) / (h1 + h2)
    return speed, vel, acc


def verify_positions(plan_dict: dict[str, Any], moving_m_s: float) -> dict[str, Any]:
    """Figures of one plan dict measured from its positions (see the module docstring)."""
    t_s = np.asarray(plan_dict["t"], dtype=float)
    out: dict[str, Any] = {"duration_s": float(t_s[-1] - t_s[0])}
    for v, veh in plan_dict["vehicles"].items():
        pos = np.asarray(veh["position"], dtype=float)
        lim = plan_dict["limits"][v]
        speed, vel, acc = _differences(t_s, pos)
        a_norm = np.linalg.norm(acc, axis=1)
        i_acc = int(np.argmax(a_norm))
        out[f"{v}_accel_ratio"] = float(a_norm[i_acc] / lim["max_accel"])
        out[f"{v}_accel_t_s"] = float(t_s[i_acc + 1])
        # The same, with np.gradient applied twice (a 0.2 s-wide stencil that averages a
        # corner over two steps): the milder reading, for comparison with other verifiers.
        acc2 = np.gradient(np.gradient(pos, t_s, axis=0), t_s, axis=0)[1:-1]
        out[f"{v}_accel2_ratio"] = float(np.linalg.norm(acc2, axis=1).max() / lim["max_accel"])
        out[f"{v}_speed_ratio"] = float(speed.max() / lim["max_speed"])
        vcol = np.asarray(veh.get("velocity", []), dtype=float)
        if vcol.shape == pos.shape:
            dv = np.linalg.norm(vcol[1:-1] - vel, axis=1)
            out[f"{v}_vel_disagree_m_s"] = float(dv.max())
            out[f"{v}_vel_disagree_t_s"] = float(t_s[int(np.argmax(dv)) + 1])
        out[f"{v}_length_m"] = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        if v == "asv":
            r_min = float(lim.get("min_turn_radius", 0.0))
            vh, ah = vel[:, :2], acc[:, :2]
            sp = np.linalg.norm(vh, axis=1)
            moving = sp > moving_m_s
            cross = np.abs(vh[:, 0] * ah[:, 1] - vh[:, 1] * ah[:, 0])
            kappa = np.where(moving, cross / np.maximum(sp, 1e-12) ** 3, 0.0)
            k = int(np.argmax(kappa))
            out["asv_min_radius_m"] = float(1.0 / kappa[k]) if kappa[k] > 0 else math.inf
            out["asv_min_radius_t_s"] = float(t_s[k + 1])
            out["asv_min_radius_limit_m"] = r_min
            below = moving & (kappa > 1.0 / (r_min * (1.0 - RADIUS_TOL))) if r_min > 0 else np.zeros_like(moving)
            out["asv_below_radius_m"] = float((sp * np.gradient(t_s)[1:-1])[below].sum())
    return out


# ---------------------------------------------------------------- worker: one checkout

def _cases(n_plans: int) -> list[tuple[str, int | None, str]]:
    randomised = [(SCENARIOS[s % len(SCENARIOS)], s, f) for s in range((n_plans + 1) // 2) for f in FIRSTS][:n_plans]
    builtin = [(name, None, f) for name in SCENARIOS for f in FIRSTS]
    return randomised + builtin


def serve_latency() -> None:
    """Plan built-in cases on request: reads "scenario first" lines, answers the ms of each.

    The parent keeps one such process per checkout and sends them the same case in turn,
    so the checkouts are timed within moments of each other under the same machine load
    (only one of them computes at a time; the other waits on its input).
    """
    from coralguide.planner import PlannerOptions, plan
    from coralguide.scenario import load_scenario

    bases = {name: load_scenario(name) for name in SCENARIOS}
    plan(bases["open"], PlannerOptions(first_vehicle="asv"))  # warm-up (imports, caches)
    print("ready", flush=True)
    for line in sys.stdin:
        name, first = line.split()
        t0 = time.perf_counter()
        try:
            plan(bases[name], PlannerOptions(first_vehicle=first))
            ms = (time.perf_counter() - t0) * 1e3
        except Exception:
            ms = math.nan
        print(f"{ms:.3f}", flush=True)


def interleaved_latency(roots: list[Path], samples: int) -> list[dict[str, list[float]]]:
    """Per checkout, per built-in case "scenario/first": ``samples`` plan times [ms], taken in turns."""
    procs = []
    for root in roots:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "serve"]
        proc = subprocess.Popen(cmd, env=dict(os.environ, PYTHONPATH=str(root)), cwd=root,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"{root}: the latency worker did not start")
        procs.append(proc)
    out: list[dict[str, list[float]]] = [{} for _ in roots]
    try:
        for k in range(samples):
            for name, _, first in _cases(0):
                order = range(len(procs)) if k % 2 == 0 else reversed(range(len(procs)))
                for j in order:
                    procs[j].stdin.write(f"{name} {first}\n")
                    procs[j].stdin.flush()
                    out[j].setdefault(f"{name}/{first}", []).append(float(procs[j].stdout.readline()))
    finally:
        for proc in procs:
            proc.stdin.close()
            proc.wait(timeout=60)
    return out


def run_worker(n_plans: int, repeats: int, moving_m_s: float) -> list[dict[str, Any]]:
    """Plan and verify every case with the coralguide importable in this process."""
    import coralguide
    from coralguide.planner import PlannerOptions, plan
    from coralguide.scenario import load_scenario, randomized

    print(f"# coralguide from {Path(coralguide.__file__).resolve().parent.parent}", file=sys.stderr)
    bases = {name: load_scenario(name) for name in SCENARIOS}
    plan(bases["open"], PlannerOptions(first_vehicle="asv"))  # warm-up (imports, caches)
    rows = []
    for name, seed, first in _cases(n_plans):
        scenario = bases[name] if seed is None else randomized(bases[name], seed)
        row: dict[str, Any] = {"scenario": name, "seed": seed, "first": first}
        times = []
        try:
            for _ in range(repeats if seed is None else 1):
                t0 = time.perf_counter()
                result = plan(scenario, PlannerOptions(first_vehicle=first))
                times.append(time.perf_counter() - t0)
        except Exception as exc:  # a plan that fails is a figure too
            row["error"] = f"{type(exc).__name__}: {str(exc)[:120]}"
            rows.append(row)
            print(f"# {name} {seed} {first}: {row['error']}", file=sys.stderr)
            continue
        row["latency_ms"] = statistics.median(times) * 1e3
        row.update(verify_positions(result.plan, moving_m_s))
        follower = "auv" if first == "asv" else "asv"
        try:
            base = plan(scenario, PlannerOptions(first_vehicle=first, baseline=True))
            base_len = verify_positions(base.plan, moving_m_s)[f"{follower}_length_m"]
            row["follower_m"], row["follower_base_m"] = row[f"{follower}_length_m"], base_len
            row["follower_ratio"] = row[f"{follower}_length_m"] / base_len if base_len > 0 else math.nan
        except Exception as exc:
            row["baseline_error"] = f"{type(exc).__name__}: {str(exc)[:120]}"
        rows.append(row)
    return rows


# ---------------------------------------------------------------- summary table

def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The table's figures for one checkout."""
    ok = [r for r in rows if "error" not in r]
    rnd = [r for r in ok if r["seed"] is not None]
    bi = [r for r in ok if r["seed"] is None]

    def acc(r):
        return max(r["asv_accel_ratio"], r["auv_accel_ratio"])

    def ratios(first, group, key="follower_ratio"):
        xs = [r[key] for r in group if r["first"] == first and math.isfinite(r.get(key, math.nan))]
        return (statistics.mean(xs), max(xs)) if xs else (math.nan, math.nan)

    lat = [r["latency_ms"] for r in bi]
    s: dict[str, Any] = {"failed": len(rows) - len(ok), "plans": len(rows)}
    for tag, group in (("rnd", rnd), ("bi", bi), ("all", ok)):
        s[f"{tag}_n"] = len(group)
        s[f"{tag}_over_accel"] = sum(acc(r) > OVER_ACCEL for r in group)
        s[f"{tag}_over_accel_any"] = sum(acc(r) > 1.0 + 1e-3 for r in group)
        s[f"{tag}_over_accel2"] = sum(max(r["asv_accel2_ratio"], r["auv_accel2_ratio"]) > OVER_ACCEL for r in group)
        s[f"{tag}_worst_accel"] = max((acc(r) for r in group), default=math.nan)
        s[f"{tag}_worst_speed"] = max((max(r["asv_speed_ratio"], r["auv_speed_ratio"]) for r in group), default=math.nan)
        s[f"{tag}_min_radius"] = min((r["asv_min_radius_m"] for r in group), default=math.nan)
        s[f"{tag}_below_radius"] = sum(r["asv_below_radius_m"] > 0 for r in group)
        s[f"{tag}_below_radius_m_max"] = max((r["asv_below_radius_m"] for r in group), default=math.nan)
        s[f"{tag}_vel_disagree"] = max((max(r.get("asv_vel_disagree_m_s", math.nan), r.get("auv_vel_disagree_m_s", math.nan)) for r in group), default=math.nan)
        s[f"{tag}_ratio_auv_first"] = ratios("auv", group)
        s[f"{tag}_ratio_asv_first"] = ratios("asv", group)
        s[f"{tag}_ratio_auv_first_no_tank"] = ratios("auv", [r for r in group if r["scenario"] != "tank"])
        s[f"{tag}_follower_m_auv_first"] = (ratios("auv", group, "follower_m")[0], ratios("auv", group, "follower_base_m")[0])
    s["rnd_latency_p50"] = statistics.median([r["latency_ms"] for r in rnd]) if rnd else math.nan
    s["rnd_latency_max"] = max((r["latency_ms"] for r in rnd), default=math.nan)
    s["bi_latency_p50"] = statistics.median(lat) if lat else math.nan
    s["bi_latency_max"] = max(lat, default=math.nan)
    s["bi_latency_over_100"] = sum(x > 100.0 for x in lat)
    return s


def _fmt(x: Any) -> str:
    if isinstance(x, tuple):
        return f"{x[0]:.2f} / {x[1]:.2f}"
    if isinstance(x, float):
        return f"{x:.3f}" if abs(x) < 10 else f"{x:.1f}"
    return str(x)


def print_table(labels: list[str], summaries: list[dict[str, Any]]) -> None:
    lines = [
        ("plans (randomised + built-in); failed", lambda s: f"{s['rnd_n']} + {s['bi_n']}; {s['failed']}"),
        (f"randomised: plans > {OVER_ACCEL}x max_accel", lambda s: s["rnd_over_accel"]),
        (f"built-in:   plans > {OVER_ACCEL}x max_accel", lambda s: s["bi_over_accel"]),
        ("all: plans > 1.00x max_accel", lambda s: s["all_over_accel_any"]),
        (f"  rnd/built-in > {OVER_ACCEL}x, gradient twice", lambda s: f"{s['rnd_over_accel2']} / {s['bi_over_accel2']}"),
        ("worst accel ratio |a|/max_accel (rnd)", lambda s: s["rnd_worst_accel"]),
        ("worst accel ratio (built-in)", lambda s: s["bi_worst_accel"]),
        ("worst speed ratio (all)", lambda s: s["all_worst_speed"]),
        ("boat min turning radius m (rnd)", lambda s: s["rnd_min_radius"]),
        ("boat min turning radius m (built-in)", lambda s: s["bi_min_radius"]),
        ("share: boat below min radius (all)", lambda s: f"{s['all_below_radius']}/{s['all_n']} = {s['all_below_radius'] / max(s['all_n'], 1):.0%}"),
        ("  longest path below it m", lambda s: s["all_below_radius_m_max"]),
        ("max |velocity col - d(pos)/dt| m/s", lambda s: s["all_vel_disagree"]),
        ("follower/baseline, AUV first mean/max (rnd)", lambda s: s["rnd_ratio_auv_first"]),
        ("  AUV first (built-in)", lambda s: s["bi_ratio_auv_first"]),
        ("  AUV first, rnd without tank (as evaluate)", lambda s: s["rnd_ratio_auv_first_no_tank"]),
        ("  AUV first rnd: mean boat m / baseline's", lambda s: s["rnd_follower_m_auv_first"]),
        ("follower/baseline, ASV first mean/max (rnd)", lambda s: s["rnd_ratio_asv_first"]),
        ("  ASV first (built-in)", lambda s: s["bi_ratio_asv_first"]),
        ("latency ms built-in p50", lambda s: s["bi_latency_p50"]),
        ("latency ms built-in max", lambda s: s["bi_latency_max"]),
        ("built-in cases > 100 ms", lambda s: s["bi_latency_over_100"]),
        ("latency ms randomised p50 / max", lambda s: (s["rnd_latency_p50"], s["rnd_latency_max"])),
    ]
    two = len(summaries) == 2
    width = 44
    head = f"{'':<{width}}" + "".join(f"{lab[-22:]:>24}" for lab in labels) + (f"{'ratio 2/1':>11}" if two else "")
    print(head)
    for title, get in lines:
        vals = [get(s) for s in summaries]
        cells = "".join(f"{(_fmt(v) if not isinstance(v, tuple) else f'{v[0]:.1f} / {v[1]:.1f}' if 'latency' in title else _fmt(v)):>24}" for v in vals)
        ratio = ""
        if two and title.startswith("latency ms built-in"):
            ratio = f"{vals[1] / vals[0]:11.2f}"
        print(f"{title:<{width}}{cells}{ratio}")


def print_rows(label: str, rows: list[dict[str, Any]]) -> None:
    print(f"\n{label}: per plan (accel ratio asv/auv @t, gradient-twice ratio, speed ratio, boat min radius @t, below m, |dv| m/s, follower ratio, ms)")
    for r in rows:
        seed = "-" if r["seed"] is None else r["seed"]
        if "error" in r:
            print(f"  {r['scenario']:<12}{seed!s:>4} {r['first']}  {r['error']}")
            continue
        print(
            f"  {r['scenario']:<12}{seed!s:>4} {r['first']}  {r['asv_accel_ratio']:5.2f}/{r['auv_accel_ratio']:5.2f}"
            f" @{r['asv_accel_t_s'] if r['asv_accel_ratio'] >= r['auv_accel_ratio'] else r['auv_accel_t_s']:5.1f}"
            f"  {max(r['asv_accel2_ratio'], r['auv_accel2_ratio']):5.2f}"
            f"  {max(r['asv_speed_ratio'], r['auv_speed_ratio']):5.2f}  {r['asv_min_radius_m']:6.2f} @{r['asv_min_radius_t_s']:5.1f}"
            f"  {r['asv_below_radius_m']:5.2f}  {max(r.get('asv_vel_disagree_m_s', math.nan), r.get('auv_vel_disagree_m_s', math.nan)):6.3f}"
            f"  {r.get('follower_ratio', math.nan):5.2f}  {r['latency_ms']:6.1f}"
        )


def _child(root: Path, args: argparse.Namespace, mode: str) -> Any:
    """Run this script as a worker on one checkout (PYTHONPATH=root) and read its JSON."""
    env = dict(os.environ, PYTHONPATH=str(root))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", mode, "--plans", str(args.plans),
           "--repeats", str(args.repeats), "--moving", str(args.moving)]
    done = subprocess.run(cmd, env=env, cwd=root, stdout=subprocess.PIPE, check=True, timeout=3600)
    return json.loads(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=int, default=80, help="randomised plans per checkout (default 80)")
    parser.add_argument("--checkout", nargs="+", metavar="PATH", help="checkout(s) to measure, each in its own process (default: this process's coralguide)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per built-in case for its latency median (default 3)")
    parser.add_argument("--rounds", type=int, default=3, help="with checkouts: built-in latency samples per case = rounds x repeats, the checkouts taking turns (default 3)")
    parser.add_argument("--moving", type=float, default=0.05, help="horizontal speed above which the boat's curvature counts [m/s] (default 0.05)")
    parser.add_argument("--per-plan", action="store_true", help="also print every plan's figures")
    parser.add_argument("--worker", choices=("quality", "serve"), help=argparse.SUPPRESS)
    args = parser.parse_args()

    if args.worker == "quality":
        json.dump(run_worker(args.plans, args.repeats, args.moving), sys.stdout)
        return
    if args.worker == "serve":
        serve_latency()
        return
    if not args.checkout:
        labels, all_rows = ["this process"], [run_worker(args.plans, args.repeats, args.moving)]
        summaries = [summarise(all_rows[0])]
    else:
        roots = [Path(p).resolve() for p in args.checkout]
        labels = [str(r) for r in roots]
        all_rows = [_child(r, args, "quality") for r in roots]  # one after the other: the cores are shared
        # Latency of the built-in cases: the checkouts take turns case by case (see
        # serve_latency), so that a change in the machine's load falls on all of them alike.
        lat = interleaved_latency(roots, args.rounds * args.repeats)
        summaries = []
        for rows, cases in zip(all_rows, lat):
            s = summarise(rows)
            per_case = [statistics.median(xs) for xs in cases.values()]
            s["bi_latency_p50"], s["bi_latency_max"] = statistics.median(per_case), max(per_case)
            s["bi_latency_over_100"] = sum(x > 100.0 for x in per_case)
            s["latency_cases"] = {key: (statistics.median(xs), min(xs)) for key, xs in cases.items()}
            summaries.append(s)
    print_table(labels, summaries)
    if "latency_cases" in summaries[0]:
        print(f"\nbuilt-in latency ms, median (min) of {args.rounds * args.repeats} interleaved runs:")
        for key in summaries[0]["latency_cases"]:
            vals = [s["latency_cases"][key] for s in summaries]
            ratio = f"  ratio {vals[1][0] / vals[0][0]:.2f} ({vals[1][1] / vals[0][1]:.2f})" if len(vals) == 2 else ""
            print(f"  {key:<18}" + "".join(f"{m:9.1f} ({lo:6.1f})" for m, lo in vals) + ratio)
    if args.per_plan:
        for label, rows in zip(labels, all_rows):
            print_rows(label, rows)


if __name__ == "__main__":
    main()
