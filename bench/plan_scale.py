"""Planning time and peak memory as the site grows from a tank to a 1 km wind farm.

Each size is a square site with a sloping, undulating seabed 30-50 m deep (the tank
keeps its own 3 m), a grid of monopiles 100 m apart (radius 3 m, piercing the
surface, standing on the seabed), and a transit of half the site's width for the
pair: the BlueBoat on the surface, the BlueROV2 20 m down on a 30 m tether, both
weaving between the turbines. The figures are the full pipeline's wall time (both
vehicles, every step, the final check) and the peak memory traced while planning;
the tank's run is the baseline the ratios refer to.

    python bench/plan_scale.py [--sizes 50 200 500 1000]
"""

from __future__ import annotations

import os

# One BLAS thread: on 2 shared cores a threaded BLAS spends more time contending
# than computing on these small dense solves (measured: seconds lost per plan).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import math
import time
import tracemalloc

import numpy as np

from coralguide.geodesy import GeoPoint
from coralguide.obstacles import Cylinder
from coralguide.planner import PlannerOptions, plan
from coralguide.scenario import Scenario, TetherSpec, VehicleTask, load_scenario
from coralguide.world import Bounds, Seabed, World

TURBINE_SPACING_M = 100.0
AUV_DEPTH_M = 20.0


def wind_farm(size_m: float) -> Scenario:
    """A ``size_m`` square site with monopiles and a diagonal transit of size/2."""
    half = size_m / 2.0
    n = np.linspace(-half, half, 41)
    e = np.linspace(-half, half, 41)
    nn, ee = np.meshgrid(n, e, indexing="ij")
    depths = 40.0 + 8.0 * (nn + ee) / size_m + 2.0 * np.sin(nn / 37.0) * np.cos(ee / 53.0)
    seabed = Seabed(north_m=n.tolist(), east_m=e.tolist(), depths_m=depths.tolist())
    piles = []
    ticks = np.arange(-half + TURBINE_SPACING_M / 2, half, TURBINE_SPACING_M)
    for pn in ticks:
        for pe in ticks:
            piles.append(Cylinder((float(pn), float(pe)), 3.0, (-20.0, float(depths.max()) + 1.0)))
    world = World(Bounds((-half, half), (-half, half), float(depths.max())), seabed, piles)
    # The transit runs between turbine rows and crosses them, half the site long.
    leg = size_m / 2.0 / math.sqrt(2.0)
    a = np.array([-leg / 2 + 7.0, -leg / 2 - 11.0])
    b = np.array([leg / 2 + 7.0, leg / 2 - 11.0])
    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    asv = VehicleTask((a[0], a[1], 0.0), (b[0], b[1], 0.0), yaw, None, 1.5, 0.4, 1.0, 0.6, 3.0)
    auv = VehicleTask((a[0] - 4.0, a[1], AUV_DEPTH_M), (b[0] - 4.0, b[1], AUV_DEPTH_M), yaw, None, 1.0, 0.3, 1.0, 0.35, 0.0)
    tether = TetherSpec(30.0, (0.0, 0.0, 0.15), (0.0, 0.0, -0.1), 0.5, 32)
    return Scenario(f"farm-{size_m:.0f}m", f"<wind farm {size_m:.0f} m>", GeoPoint(54.0, 7.0), world, 2.0, tether, asv, auv, "asv")


def measure(scenario: Scenario) -> tuple[float, float, dict]:
    """(wall seconds, peak traced MiB, metrics) of one full plan."""
    t0 = time.perf_counter()
    result = plan(scenario, PlannerOptions(), stopwatch=time.perf_counter)
    wall = time.perf_counter() - t0
    tracemalloc.start()
    plan(scenario, PlannerOptions())
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return wall, peak / 2**20, result.metrics


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", type=float, default=[50.0, 200.0, 500.0, 1000.0])
    args = parser.parse_args()
    rows = [("tank 12x10x3", load_scenario("tank"), 12.0)] + [(f"farm {s:.0f} m", wind_farm(s), s) for s in args.sizes]
    print(f"{'site':<14} {'piles':>5} {'transit m':>9} {'plan s':>7} {'peak MiB':>8} {'time x':>7} {'mem x':>6} {'site area x':>11}  NC NT")
    base = None
    for label, scenario, size in rows:
        wall, peak, m = measure(scenario)
        if base is None:
            base = (wall, peak, size)
        print(
            f"{label:<14} {len(scenario.world.obstacles):5d} {m['LASV']:9.1f} {wall:7.2f} {peak:8.1f} "
            f"{wall / base[0]:7.1f} {peak / base[1]:6.1f} {(size / base[2]) ** 2:11.0f}  {m['NC']:>2} {m['NT']:>2}"
        )
    print("target: the 500 m transit of the 1 km farm within 2 s; memory far below the site's cube")


if __name__ == "__main__":
    main()
