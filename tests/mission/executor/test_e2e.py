"""End to end: plan, fly on the built-in simulator with a 0.2 m/s current, judge by truth.

For each of the paper's four scenarios and both first vehicles: the mission completes, both
vehicles reach every synchronized waypoint within ``MAX_SKEW_S`` of each other (where a plan
brings a vehicle to rest, the goal or where the first waits for the other, it arrives within
``logs.arrivals.ARRIVED_M`` of the waypoint), each ends within ``MAX_GOAL_MM`` of its goal,
the tether never exceeds its length, the mean deviation from the plan per axis is at most
``MAX_MEAN_MM`` (the paper's field figures: ASV 246/345/75 mm, AUV 446/827/951 mm) and nothing
touches anything once arming begins - all by the simulator's own truth. The plan's clock
keeps the vehicles' speed in hand for the current (``current_reserve_m_s``).
"""

import numpy as np
import pytest

from dataclasses import replace

from tests.support.flight_harness import DEFAULT_OPTIONS, fly_scenario

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight, pytest.mark.wall_clock]
CURRENT_M_S = 0.2  # from the east: across the paper's scenarios, not onto the monopile the boat waits beside
MAX_SKEW_S = 1.0  # flown: 0.3-0.65 s moving through, 0.04-0.55 s at stops
MAX_GOAL_MM = 200.0  # the tracking budget; flown: 9-92 mm (the boat held downstream in the current)
MAX_MEAN_MM = {"asv": 200.0, "auv": 200.0}  # flown: the ROV 10-40 mm, the boat 20-85 mm
CASES = [(s, f) for s in ("open", "bop", "turbine", "bop_turbine") for f in ("asv", "auv")]


def _stops(plan) -> set[int]:
    """Waypoints where a vehicle's plan brings it to rest: the last, and each one it then leaves
    at under 0.1 m/s on average (``logs.arrivals``' slow legs)."""
    t = np.asarray(plan.waypoint_t_s)
    out = {len(t) - 1}
    for v in ("asv", "auv"):
        speed = np.linalg.norm(np.diff(np.asarray(plan.waypoints[v]), axis=0), axis=1) / np.diff(t)
        out |= {i for i in range(1, len(t) - 1) if speed[i] < 0.1}
    return out


@pytest.mark.parametrize("scenario, first", CASES)
def test_plan_flown_in_step_within_20_cm(scenario, first):
    # The operator knows the water: the plan's clock keeps both vehicles' speed in hand for it.
    options = replace(DEFAULT_OPTIONS, current_reserve_m_s=CURRENT_M_S)
    flight = fly_scenario(scenario, first=first, current=(0.0, CURRENT_M_S, 0.0), speedup=10.0, stop_on_hold=True, options=options,
                          clock="wall")
    assert flight.result.completed, f"{flight.result.state}: {flight.result.reason}"
    flight.assert_no_contact_in_flight()
    truth = flight.truth
    assert truth["tether"]["ratio_max"] <= 1.0, f"true tether chord {truth['tether']['ratio_max']:.3f} of its length"
    arrivals = truth["arrivals"]
    # Waypoints where a vehicle's plan parks it (a follower waiting at its goal) have no arrival.
    assert arrivals["summary"]["with_both"] >= arrivals["summary"]["both_moving"] - 1, "arrivals at the synchronized waypoints not all seen"
    stops = _stops(flight.plan)
    skews = {w["index"]: w["skew_s"] for w in arrivals["waypoints"] if "skew_s" in w}
    through = max((abs(s) for i, s in skews.items() if i not in stops), default=0.0)
    at_stops = max((abs(s) for i, s in skews.items() if i in stops), default=0.0)
    print(f"{scenario}/{first}: worst |skew| {through:.2f} s moving through, {at_stops:.2f} s at stops; tether {truth['tether']['ratio_max']:.2f}")
    for w in arrivals["waypoints"]:
        if "skew_s" in w:
            assert abs(w["skew_s"]) <= MAX_SKEW_S, f"waypoint {w['index']}{' (a stop)' if w['index'] in stops else ''}: arrival skew {w['skew_s']:.2f} s"
    for vehicle in ("asv", "auv"):
        stats = truth["deviation"][vehicle]
        print(f"  {vehicle}: mean |dev| N/E/D {stats['mean_abs_mm']} mm, max {stats['max_abs_mm']} mm")
        assert stats["samples"] > 100
        assert max(stats["mean_abs_mm"]) <= MAX_MEAN_MM[vehicle], f"{vehicle} mean deviation {stats['mean_abs_mm']} mm"
        goal = truth["goals"][vehicle]
        print(f"  {vehicle}: from its goal {goal['end_mm']} mm at the end, {goal['closest_mm']} mm at the closest")
        assert goal["plan_done"] and goal["end_mm"] <= MAX_GOAL_MM, f"{vehicle} ends {goal['end_mm']} mm from its goal"
