"""The second vehicle's coordinated search (pairing): synchronized, tether-feasible, short."""

from __future__ import annotations

import numpy as np
import pytest

from coralguide.constraints import TetherConstraint, VehicleConstraint
from coralguide.motion import ArcMotion
from coralguide.pairing import pair_follower
from coralguide.planner import PlannerOptions, plan
from coralguide.scenario import load_scenario, randomized
from coralguide.world import Bounds, Seabed, World


def _open_world() -> World:
    return World(Bounds((-10.0, 10.0), (-10.0, 10.0), 10.0), Seabed(10.0), [])


def test_a_boat_that_arrives_first_parks_at_its_goal_while_the_leader_goes_on() -> None:
    world = _open_world()
    tether = TetherConstraint(world, 9.0, (0.0, 0.0, 0.15), (0.0, 0.0, -0.1))
    boat = ArcMotion(VehicleConstraint(world, 0.6, 0.3, surface=True), 0.5, 1.0)
    # The AUV leader crosses 6 m at 3 m depth; the boat's goal is 2 m ahead of it.
    lead = np.column_stack([np.linspace(-3.0, 3.0, 13), np.zeros(13), np.full(13, 3.0)])
    goal = np.array([2.0, 2.0, 0.0])
    pairing = pair_follower(lead, 0.5, boat, (0.0, 2.0, 0.0), goal, 0.8, tether, leader_is_asv=False)
    idx = pairing.leader_index
    assert idx[0] == 0 and idx[-1] == len(lead) - 1 and np.all(np.diff(idx) >= 0)
    np.testing.assert_allclose(pairing.follower_points[-1], goal)
    # The boat is at its goal before the leader's last waypoint and stays there.
    at_goal = np.linalg.norm(pairing.follower_points - goal, axis=1) < 1e-9
    first = int(np.argmax(at_goal))
    assert at_goal[first:].all() and idx[first] < len(lead) - 1
    # Its path is the direct one (2 m ahead, start heading north): no loop.
    length = sum(float(np.linalg.norm(np.diff(np.vstack([a[None], g]), axis=0), axis=1).sum())
                 for a, g in zip(pairing.follower_points[:-1], pairing.follower_geometry))
    assert length == pytest.approx(2.0, abs=0.05)


@pytest.mark.parametrize("seed", range(6))
def test_with_the_auv_first_the_boat_in_open_water_drives_as_short_a_path_as_plain_a_star(seed: int) -> None:
    scenario = randomized(load_scenario("open"), seed)
    ours = plan(scenario, PlannerOptions(first_vehicle="auv"))
    plain = plan(scenario, PlannerOptions(first_vehicle="auv", baseline=True))
    assert ours.report.ok
    assert ours.metrics["LASV"] <= 1.05 * plain.metrics["LASV"]


def test_a_boat_that_overshot_its_goal_connects_from_an_earlier_pose_instead_of_looping() -> None:
    # bop, seed 2, AUV first: the lattice search brings the boat past its goal while it
    # must wait for the AUV, and its last moves loop back (17 m against 10 m of plain A*).
    scenario = randomized(load_scenario("bop"), 2)
    ours = plan(scenario, PlannerOptions(first_vehicle="auv"))
    plain = plan(scenario, PlannerOptions(first_vehicle="auv", baseline=True))
    assert ours.report.ok
    assert ours.metrics["LASV"] <= 1.1 * plain.metrics["LASV"]


def test_the_plan_keeps_slack_in_the_tether_where_its_ends_allow() -> None:
    scenario = load_scenario("bop")
    default = plan(scenario, PlannerOptions(first_vehicle="auv"))
    loose = plan(scenario, PlannerOptions(first_vehicle="auv", tether_slack_ratio=0.95))
    ratio = lambda r: r.report.inspection.chord_m / r.data.tether_length_m  # noqa: E731
    assert default.report.ok and loose.report.ok
    # The goal pair itself is at 0.91 of the tether: the plan keeps within 0.93.
    assert ratio(default)[-1] == pytest.approx(0.91, abs=0.005)
    assert ratio(default).max() <= 0.93 + 1e-6 < ratio(loose).max()
