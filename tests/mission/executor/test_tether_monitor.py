"""The tether seen from the estimates: ratio, slack, clearance, levels."""

import numpy as np
import pytest

from mission.executor.tether_monitor import TetherLimits, TetherMonitor
from tests.support.mission_samples import planned

PLAN = planned("bop")


def test_ratio_and_slack_from_the_attachment_points():
    monitor = TetherMonitor(PLAN)
    asv, auv = np.array([-4.0, -4.0, 0.0]), np.array([-4.0, -4.0, 5.0])
    state = monitor.evaluate(asv, auv)
    chord = np.linalg.norm((auv + PLAN.auv_attach_ned) - (asv + PLAN.asv_attach_ned))
    assert state.distance_m == pytest.approx(chord)
    assert state.ratio == pytest.approx(chord / PLAN.tether_length_m) and state.slack_m == pytest.approx(PLAN.tether_length_m - chord)
    assert state.level == "ok" and state.points_ned.shape == (PLAN.lumped_points, 3)
    assert np.allclose(state.points_ned[0], asv + PLAN.asv_attach_ned, atol=1e-6)


def test_levels():
    monitor = TetherMonitor(PLAN, TetherLimits(near_ratio=0.9, limit_ratio=0.98))
    for down, level in ((8.4, "near"), (9.1, "limit"), (9.5, "over")):  # chord = down - 0.25 m of attachments
        assert monitor.evaluate(np.array([-8.0, -8.0, 0.0]), np.array([-8.0, -8.0, down])).level == level


def test_clearance_sees_the_bop_under_the_cable():
    monitor = TetherMonitor(PLAN)
    over_bop = monitor.evaluate(np.array([-4.0, 0.0, 0.0]), np.array([4.0, 0.0, 2.0]))
    far = monitor.evaluate(np.array([-8.0, -8.0, 0.0]), np.array([-8.0, -4.0, 2.0]))
    assert over_bop.clearance_m < far.clearance_m
