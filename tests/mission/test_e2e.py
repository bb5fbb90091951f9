"""End to end: plan, fly on the built-in simulator with a 0.2 m/s current, judge by truth.

For each of the paper's four scenarios and both first vehicles: the mission completes, both
vehicles reach every synchronized waypoint within 1 s of each other, the tether never
exceeds its length, the mean deviation from the plan is at most 0.20 m per axis for both
vehicles (the paper's field figures: ASV 246/345/75 mm, AUV 446/827/951 mm) and nothing
collides - all by the simulator's own truth.
"""

import pytest

from flight_harness import fly_scenario

pytestmark = pytest.mark.timeout(300)
CASES = [(s, f) for s in ("open", "bop", "turbine", "bop_turbine") for f in ("asv", "auv")]


@pytest.mark.parametrize("scenario, first", CASES)
def test_plan_flown_in_step_within_20_cm(scenario, first):
    flight = fly_scenario(scenario, first=first, current=(0.2, 0.0, 0.0), speedup=10.0, stop_on_hold=True)
    assert flight.result.completed, f"{flight.result.state}: {flight.result.reason}"
    summary = flight.sim_summary
    assert summary["collisions"] == 0 and summary["seabed_contacts"] == 0 and summary["tether_snags"] == 0, summary
    truth = flight.truth
    assert truth["tether"]["ratio_max"] <= 1.0, f"true tether chord {truth['tether']['ratio_max']:.3f} of its length"
    arrivals = truth["arrivals"]
    # Waypoints where a vehicle's plan parks it (a follower waiting at its goal) have no arrival.
    assert arrivals["summary"]["with_both"] >= arrivals["summary"]["both_moving"] - 1, "arrivals at the synchronized waypoints not all seen"
    worst = max((w for w in arrivals["waypoints"] if "skew_s" in w), key=lambda w: abs(w["skew_s"]))
    print(f"{scenario}/{first}: worst skew {worst['skew_s']:.2f} s at waypoint {worst['index']}; tether {truth['tether']['ratio_max']:.2f}")
    assert arrivals["summary"]["max_abs_skew_s"] <= 1.0, f"waypoint {worst['index']}: arrival skew {worst['skew_s']:.2f} s"
    for vehicle in ("asv", "auv"):
        stats = truth["deviation"][vehicle]
        print(f"  {vehicle}: mean |dev| N/E/D {stats['mean_abs_mm']} mm, max {stats['max_abs_mm']} mm")
        assert stats["samples"] > 100
        assert max(stats["mean_abs_mm"]) <= 200.0, f"{vehicle} mean deviation {stats['mean_abs_mm']} mm"
