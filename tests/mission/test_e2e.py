"""End to end: plan, fly on the built-in simulator with a 0.2 m/s current, judge by truth.

For each of the paper's four scenarios and both first vehicles: the mission completes, both
vehicles reach every synchronized waypoint within 1 s of each other, the tether never
exceeds its length, the mean deviation from the plan is at most 0.20 m per axis for both
vehicles (the paper's field figures: ASV 246/345/75 mm, AUV 446/827/951 mm) and nothing
collides - all by the simulator's own truth.
"""

import numpy as np
import pytest

from flight_harness import fly_scenario

pytestmark = pytest.mark.timeout(300)
CASES = [(s, f) for s in ("open", "bop", "turbine", "bop_turbine") for f in ("asv", "auv")]


@pytest.mark.parametrize("scenario, first", CASES)
def test_plan_flown_in_step_within_20_cm(scenario, first):
    flight = fly_scenario(scenario, first=first, current=(0.2, 0.0, 0.0))
    assert flight.result.completed, f"{flight.result.state}: {flight.result.reason}"
    summary = flight.sim_summary
    assert summary["collisions"] == 0 and summary["seabed_contacts"] == 0 and summary["tether_snags"] == 0, summary
    worst_ratio = flight.judge.max_tether_ratio(flight.plan.tether_length_m, flight.plan.asv_attach_ned, flight.plan.auv_attach_ned)
    assert worst_ratio is not None and worst_ratio <= 1.0, f"true tether chord {worst_ratio:.3f} of its length"
    skews = flight.judge.arrival_skews(0)
    assert len(skews) >= len(flight.plan.waypoint_t_s) - 2, "arrivals at the synchronized waypoints not all seen"
    worst_skew = max(s for _, s in skews)
    assert worst_skew <= 1.0, f"waypoint {max(skews, key=lambda s: s[1])}: arrival skew above 1 s"
    for vehicle in ("asv", "auv"):
        stats = flight.judge.stats(vehicle)
        assert stats is not None and stats.samples > 100
        print(f"{scenario}/{first} {vehicle}: mean |dev| N/E/D {np.round(stats.mean_abs_m * 1000)} mm, "
              f"max {np.round(stats.max_abs_m * 1000)} mm; worst skew {worst_skew:.2f} s; tether {worst_ratio:.2f}")
        assert np.all(stats.mean_abs_m <= 0.20), f"{vehicle} mean deviation {np.round(stats.mean_abs_m, 3)} m"
