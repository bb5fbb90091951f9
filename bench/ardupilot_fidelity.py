"""How faithful real ArduPilot SITL through the JSON bridge is, against two baselines run here.

Plan (default): the scenario's plan is flown by the tests' small ground station
(``tests/sitl/plan_flier.py``: GUIDED, arm, dive to the start, position + velocity at
10 Hz, judged by SIM_STATE truth) through

1. the built-in simulator (``coralguide sitl``),
2. real ArduSub / ArduRover on this project's world through the JSON bridge
   (``coralguide sitl --ardupilot DIR --physics coralguide``),
3. the same binaries on their own physics, ``vectored`` and ``motorboat``
   (``--physics builtin``),

and the mean deviation per axis (mm) and each vehicle's distance to its goal at the end are
printed, with each row's ratio to row 1.

Steps (``--steps``): the same held MANUAL inputs (``tests/sitl/manual_steps.py``) through 2 and 3:
top speed (or yaw rate) and 10-90 % rise time per axis, and their ratio 2 / 3.

    ARDUPILOT_SITL_DIR=../shared/ardupilot-sitl python bench/ardupilot_fidelity.py [--steps] [--no-plan]
        [--scenario bop] [--speedup 8]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path[:0] = [str(Path(__file__).resolve().parent.parent), str(Path(__file__).resolve().parent.parent / "tests" / "sitl" / "ardupilot")]

from manual_steps import run_both, slack_tether  # noqa: E402
from plan_flier import PlanFlier, VehicleFlight, tracks_from_plan  # noqa: E402
from tests.support.sim_fixtures import running_simulator  # noqa: E402

from coralguide.planner import plan  # noqa: E402
from coralguide.scenario import load_scenario  # noqa: E402
from coralguide.vehicles import ROV_FIRST  # noqa: E402
from sitl.ardupilot.launcher import SITL_DIR_ENV, PairOptions  # noqa: E402
from sitl.ardupilot.params import Physics  # noqa: E402
from sitl.ardupilot.session import start_ardupilot  # noqa: E402

ROWS = {"builtin-sim": "built-in simulator", Physics.JSON: "real firmware, JSON bridge, this project's world",
        Physics.BUILTIN: "real firmware, its own physics (vectored, motorboat)"}


def _fly(where: object, scenario_name: str, sitl_dir: str, speedup: float) -> tuple[dict[str, VehicleFlight], float]:
    scenario = load_scenario(scenario_name)
    tracks = tracks_from_plan(plan(scenario).data)
    started = time.monotonic()
    if where == "builtin-sim":
        with running_simulator(scenario_name, speedup=speedup, max_wall_s=600.0) as sim:
            flights = PlanFlier(sim.urls, tracks, boot_timeout_s=300.0).fly(timeout_s=580.0)
    else:
        with tempfile.TemporaryDirectory(prefix="coralguide-fidelity-") as work, \
                start_ardupilot(sitl_dir, scenario, physics=where, workdir=work,  # type: ignore[arg-type]
                                options=PairOptions(speedup=speedup)) as session:
            flights = PlanFlier({"auv": session.auv_url, "asv": session.asv_url}, tracks,
                                boot_timeout_s=300.0).fly(timeout_s=580.0)
    return flights, time.monotonic() - started


def plan_table(scenario_name: str, sitl_dir: str, speedup: float) -> None:
    print(f"plan '{scenario_name}', flown at speed-up {speedup:g}; mean |truth - plan| per axis (mm), "
          "end = distance to the goal after a 5 s settle (m)")
    print(f"{'':52s} {'boat N / E':>14s} {'ROV N / E / D':>18s} {'boat end':>9s} {'ROV end':>8s} {'wall s':>7s}")
    baseline = None
    for where, label in ROWS.items():
        flights, wall_s = _fly(where, scenario_name, sitl_dir, speedup)
        boat, rov = flights["asv"].mean_abs_deviation_ned_m() * 1000, flights["auv"].mean_abs_deviation_ned_m() * 1000
        print(f"{label:52s} {boat[0]:6.0f} / {boat[1]:<5.0f} {rov[0]:6.0f} / {rov[1]:3.0f} / {rov[2]:<4.0f} "
              f"{flights['asv'].end_distance_m():9.2f} {flights['auv'].end_distance_m():8.2f} {wall_s:7.0f}")
        if baseline is None:
            baseline = (boat, rov)
        else:
            b = [boat[k] / baseline[0][k] for k in range(2)]
            r = [rov[k] / baseline[1][k] for k in range(3)]
            print(f"{'  ratio to the built-in simulator':52s} {b[0]:6.2f} / {b[1]:<5.2f} {r[0]:6.2f} / {r[1]:3.1f} / {r[2]:<4.1f}")


def step_table(sitl_dir: str, speedup: float) -> None:
    scenario = slack_tether(load_scenario("open"))  # open water 10 m deep, the tether never taut
    o = scenario.origin
    results = {}
    for physics in (Physics.JSON, Physics.BUILTIN):
        with tempfile.TemporaryDirectory(prefix="coralguide-fidelity-") as work, \
                start_ardupilot(sitl_dir, scenario, physics=physics, workdir=work, options=PairOptions(speedup=speedup)) as session:
            results[physics] = run_both({"auv": session.auv_url, "asv": session.asv_url}, (o.lat_deg, o.lon_deg, o.alt_m),
                                        rest_s=4.0, hold_s=10.0)
    print("MANUAL steps held 10 s: steady speed (m/s; yaw rad/s) and 10-90 % rise time (s), "
          "JSON bridge / firmware's own model")
    print(f"{'':6s} {'step':24s} {'bridge':>16s} {'own model':>16s} {'ratio':>12s}")
    for vehicle in ROV_FIRST:
        for ours, theirs in zip(results[Physics.JSON][vehicle], results[Physics.BUILTIN][vehicle]):
            rise_a, rise_b = ours.rise_time_s, theirs.rise_time_s
            rise_ratio = f"{rise_a / rise_b:5.2f}" if rise_a and rise_b else "  -  "
            print(f"{vehicle:6s} {ours.step.name:24s} {ours.top:7.3f} {rise_a or float('nan'):6.2f} s "
                  f"{theirs.top:7.3f} {rise_b or float('nan'):6.2f} s {ours.top / theirs.top:6.2f} {rise_ratio}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sitl", default=os.environ.get(SITL_DIR_ENV), help=f"folder with the binaries (default ${SITL_DIR_ENV})")
    parser.add_argument("--scenario", default="bop")
    parser.add_argument("--speedup", type=float, default=8.0)
    parser.add_argument("--steps", action="store_true", help="also the MANUAL step responses")
    parser.add_argument("--no-plan", action="store_true", help="skip the plan table")
    args = parser.parse_args()
    if not args.sitl:
        parser.error(f"give --sitl DIR or set {SITL_DIR_ENV} to a folder with ardusub and ardurover")
    if not args.no_plan:
        plan_table(args.scenario, args.sitl, args.speedup)
    if args.steps:
        step_table(args.sitl, args.speedup)


if __name__ == "__main__":
    main()
