"""Replanning from where a current has set a vehicle: inside the planner's margin of an obstacle."""

import numpy as np

from coralguide.planfile import parse_plan
from coralguide.planner import PlannerOptions, plan
from coralguide.scenario import load_scenario
from coralguide.uncertainty import UncertaintyBudget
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


def test_a_boat_inside_its_uncertainty_budget_of_the_monopile_is_moved_out_of_the_budget_too():
    # As a sea sweep's run (bop_turbine, the boat's realistic GPS budgeted; k = 2 there): the boat drifted
    # while it booted to 0.55 m from the monopile; a start nudged only out of the bare margin
    # (0.9 m) was one the budgeted search refused ("the ASV's start is 0.55 m clear, the budget
    # needs 1.70 m"), and the mission held where it was.
    # The ROV's sigma of that sweep (its dead reckoning alone, before the realistic preset counted its
    # registration too): with today's 0.34 m bop_turbine has no plan at k = 1.5.
    budget = UncertaintyBudget(asv_sigma_h_m=0.7, auv_sigma_h_m=0.17, k=1.5, source="the sweep's run")
    result = plan(load_scenario("bop_turbine"), PlannerOptions(first_vehicle="asv", uncertainty=budget))
    data = parse_plan(result.plan, "bop_turbine.json")
    budget = data.uncertainty.clearance_margin_m("asv")
    need = data.limits["asv"].radius_m + data.limits["asv"].clearance_m + budget
    monopile = data.world.obstacles[0]  # Cylinder at N 2.5 E 3.0, radius 1 m
    centre = np.array([*monopile.center_ne, 0.0])
    boat_path = np.asarray(data.position["asv"])
    k = int(np.argmin(data.world.clearance(boat_path)))  # where the boat's plan passes the monopile closest
    towards_path = boat_path[k] - centre
    boat = centre + (monopile.radius_m + 0.55) * towards_path / np.linalg.norm(towards_path)
    assert abs(data.world.clearance(boat[None])[0] - 0.55) < 1e-6 and 0.55 < need
    starts = {"asv": boat, "auv": np.asarray(data.position["auv"][k])}  # the ROV where the plan had it then
    new = replan(data, starts, {"asv": 0.0, "auv": 0.0})
    assert data.world.clearance(np.asarray(new.position["asv"][0])[None])[0] >= need - 1e-6
    assert new.uncertainty == data.uncertainty  # the budget holds for the replan
