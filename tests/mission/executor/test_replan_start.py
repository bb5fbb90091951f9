"""Replanning from where a current has set a vehicle: inside the planner's margin of an obstacle."""

import numpy as np

from mission.executor.replan import replan, scenario_from_plan
from tests.support.mission_samples import planned

PLAN = planned("bop")


def test_a_start_inside_the_margin_of_the_bop_is_moved_just_out_of_it_and_a_plan_is_found():
    beside = np.array([-1.7, 0.0, 8.0])  # 0.5 m west of the BOP; the ROV's margin is 0.35 + 0.3 m
    margin = PLAN.limits["auv"].radius_m + PLAN.limits["auv"].clearance_m
    assert PLAN.world.clearance(beside[None])[0] < margin
    starts = {"asv": np.asarray(PLAN.position["asv"][0]), "auv": beside}
    scenario = scenario_from_plan(PLAN, starts, {"asv": 0.0, "auv": 0.0})
    start = np.asarray(scenario.auv.start_ned)
    assert margin <= PLAN.world.clearance(start[None])[0] <= margin + 0.1
    assert np.linalg.norm(start - beside) < 0.3 and start[0] < beside[0]  # straight away from the BOP's west face
    assert np.allclose(scenario.asv.start_ned, starts["asv"])  # a start already clear is left where it is
    data = replan(PLAN, starts, {"asv": 0.0, "auv": 0.0})  # the search could not leave a start inside the margin
    assert np.allclose(data.position["auv"][0], start, atol=0.05)
