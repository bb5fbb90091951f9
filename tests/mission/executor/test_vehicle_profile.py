"""A vehicle's role as the executor's phases judge it: the surface role's depth is the surface's,
and it turns onto its approach leg; the vehicle below is judged in three axes and keeps its yaw."""

from __future__ import annotations

import numpy as np

from mission.executor.vehicle_profile import Role

SURFACE, BELOW = Role(surface=True), Role(surface=False)


def test_the_surface_role_is_judged_without_its_depth():
    points = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, -6.0]])
    assert SURFACE.flattened(points).tolist() == [[1.0, 2.0, 0.0], [4.0, 5.0, 0.0]]
    assert SURFACE.flattened([1.0, 2.0, 3.0]).tolist() == [1.0, 2.0, 0.0]
    assert BELOW.flattened(points).tolist() == points.tolist()
    assert points[0, 2] == 3.0, "flattened returns a copy"


def test_the_surface_role_turns_onto_its_approach_leg_and_the_rov_keeps_its_yaw():
    assert SURFACE.approach_yaw_rad(1.2, 0.3) == 1.2
    assert BELOW.approach_yaw_rad(1.2, 0.3) == 0.3


def test_only_the_role_below_has_its_depth_judged():
    assert SURFACE.depth_range_m(12.0, 1.0) is None
    assert BELOW.depth_range_m(12.0, 1.0) == (-1.0, 13.0)
