"""Straight approach legs to the plan: timing, shape, and refusing a leg through an obstacle."""

import numpy as np
import pytest

from mission.approach import ApproachError, ApproachTrack
from mission_samples import planned

PLAN = planned("bop")


def test_legs_start_and_end_where_asked_at_rest_within_the_limits():
    here = {"asv": np.array([-6.0, -1.5, 0.0]), "auv": np.array([-3.0, -4.0, 2.0])}
    there = {"asv": PLAN.position["asv"][0], "auv": PLAN.position["auv"][0]}
    track = ApproachTrack(PLAN, here, there, {"asv": 0.7, "auv": 0.0})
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
        ApproachTrack(PLAN, here, there, {"asv": 0.0, "auv": 0.0})
