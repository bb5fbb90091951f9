"""Straight approach legs to the plan: timing, shape, and refusing a leg through an obstacle."""

import numpy as np
import pytest

from coralguide.constraints import TetherConstraint
from mission.executor.approach import ApproachError, ApproachTrack
from mission.executor.vehicle_profile import Role
from tests.support.mission_samples import planned

PLAN = planned("bop")
ROLES = {"asv": Role(surface=True), "auv": Role(surface=False)}


def test_legs_start_and_end_where_asked_at_rest_within_the_limits():
    here = {"asv": np.array([-6.0, -1.5, 0.0]), "auv": np.array([-3.0, -4.0, 2.0])}
    there = {"asv": PLAN.position["asv"][0], "auv": PLAN.position["auv"][0]}
    track = ApproachTrack(PLAN, here, there, {"asv": 0.7, "auv": 0.0}, roles=ROLES)
    for v in ("asv", "auv"):
        assert np.allclose(track.at(v, 0.0).position_ned, here[v])
        end = track.at(v, track.duration_s)
        assert np.allclose(end.position_ned, there[v]) and not end.velocity_ned.any()
        t = np.linspace(0, track.duration_s, 400)
        speeds = [np.linalg.norm(track.at(v, x).velocity_ned) for x in t]
        assert max(speeds) <= 0.6 * PLAN.limits[v].max_speed_m_s + 1e-9
        positions = np.array([track.at(v, x).position_ned for x in t])
        steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
        assert np.allclose(steps.sum(), np.linalg.norm(there[v] - here[v]), rtol=1e-3)


def test_a_leg_through_the_bop_is_refused():
    here = {"asv": PLAN.position["asv"][0], "auv": np.array([-4.0, 0.0, 8.0])}
    there = {"asv": PLAN.position["asv"][0], "auv": np.array([4.0, 0.0, 8.0])}
    with pytest.raises(ApproachError, match="auv: the straight way"):
        ApproachTrack(PLAN, here, there, {"asv": 0.0, "auv": 0.0}, roles=ROLES)


def test_legs_that_would_drag_the_tether_across_the_bop_are_refused():
    """Each leg is clear of the BOP and the tether hangs clear at both ends, but on the way the
    boat crosses over the BOP while the ROV passes beside it: the cable would catch on its top."""
    here = {"auv": np.array([2.5, 0.4, 4.3]), "asv": np.array([3.5, -2.4, 0.0])}
    there = {"auv": np.array([-0.5, -3.7, 4.8]), "asv": np.array([-3.6, -2.9, 0.0])}
    tether = TetherConstraint(PLAN.world, PLAN.tether_length_m, tuple(PLAN.asv_attach_ned), tuple(PLAN.auv_attach_ned),
                              clearance_m=0.0, n_points=int(PLAN.lumped_points), max_chord_ratio=1.0)
    ends = tether.shapes(np.array([here["asv"], there["asv"]]), np.array([here["auv"], there["auv"]])).points[:, 1:-1]
    assert PLAN.world.obstacle_distance(ends).min() > 0.1, "the tether hangs clear where the legs start and end"
    ApproachTrack(PLAN, here, there, {"asv": 0.0, "auv": 0.0}, roles=ROLES, check_clear=False)  # each leg on its own is flyable
    for v in ("asv", "auv"):
        ApproachTrack(PLAN, {v: here[v]}, {v: there[v]}, {v: 0.0}, roles=ROLES)
    with pytest.raises(ApproachError, match=r"the tether would catch on an obstacle at \[1.2"):
        ApproachTrack(PLAN, here, there, {"asv": 0.0, "auv": 0.0}, roles=ROLES)


def test_a_leg_keeps_the_plans_margin_from_obstacles_but_a_vehicle_inside_it_may_leave():
    """The ROV (radius 0.35 m, clearance 0.3 m) passing 0.5 m from the BOP's side is refused: a
    current sets a vehicle off its leg, and the planner keeps 0.65 m. One that drifted to 0.5 m
    from it may fly away from it."""
    beside = np.array([-1.7, 0.0, 8.0])  # 0.5 m west of the BOP's west face (north -1.2)
    along = {"auv": np.array([-1.7, -4.0, 8.0])}, {"auv": np.array([-1.7, 4.0, 8.0])}
    line = along[0]["auv"] + np.linspace(0.0, 1.0, 81)[:, None] * (along[1]["auv"] - along[0]["auv"])
    assert PLAN.world.clearance(line).min() == pytest.approx(0.5, abs=0.01)  # clear of the body (0.35 m)
    with pytest.raises(ApproachError, match=r"auv: the straight way to the plan passes within 0\.\d\d m"):
        ApproachTrack(PLAN, along[0], along[1], {"auv": 0.0}, roles=ROLES)
    away = ApproachTrack(PLAN, {"auv": beside}, {"auv": np.array([-4.0, 0.0, 8.0])}, {"auv": 0.0}, roles=ROLES)
    assert np.allclose(away.at("auv", away.duration_s).position_ned, [-4.0, 0.0, 8.0])
