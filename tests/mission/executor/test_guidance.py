"""What the vehicles are sent: the ROV's moving target, the boat's heading and speed."""

import math

import numpy as np
import pytest

from mission.events import Kinematics
from mission.executor.guidance import BoatGuidance, BoatGuidanceOptions, rov_setpoint
from mission.executor.plan_track import PlanPoint

EAST = PlanPoint(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.3, 0.0]), math.pi / 2)


def at(n, e):
    return Kinematics(np.array([n, e, 0.0]), np.zeros(3), math.pi / 2)


def test_rov_velocity_is_scaled_by_the_clock_rate():
    sp = rov_setpoint(PlanPoint(np.array([1.0, 2.0, 7.0]), np.array([0.2, 0.0, 0.1]), 0.3), 0.5)
    assert np.allclose(sp.position_plan_ned, [1, 2, 7]) and np.allclose(sp.velocity_plan_ned, [0.1, 0, 0.05]) and sp.yaw_rad == 0.3


def test_boat_on_its_path_sails_the_plan():
    cmd = BoatGuidance().command(EAST, 1.0, at(0.0, 0.0), 0.1)
    assert cmd.heading_rad == pytest.approx(math.pi / 2) and cmd.speed_m_s == pytest.approx(0.3)


def test_boat_behind_speeds_up_ahead_backs_off():
    behind = BoatGuidance().command(EAST, 1.0, at(0.0, -0.5), 0.1)
    ahead = BoatGuidance().command(EAST, 1.0, at(0.0, 1.0), 0.1)
    assert behind.speed_m_s > 0.3
    assert ahead.speed_m_s < 0.0, "well ahead of a slow plan point: astern"
    assert ahead.heading_rad == pytest.approx(math.pi / 2, abs=0.01), "reversing keeps the bow on the path's heading"


def test_boat_beside_its_path_turns_toward_it_no_more_than_the_correction_cap_allows():
    left = BoatGuidance().command(EAST, 1.0, at(0.5, 0.0), 0.1)  # north of an eastward path: turn right (south)
    o = BoatGuidanceOptions()
    assert math.pi / 2 < left.heading_rad <= math.pi / 2 + math.atan2(o.max_correction_m_s + o.max_integral_m_s, 0.3)
    near = BoatGuidance().command(EAST, 1.0, at(0.05, 0.0), 0.1)
    assert math.pi / 2 < near.heading_rad < left.heading_rad


def test_boat_learns_a_cross_current_and_crabs_into_it():
    guidance = BoatGuidance()
    # sailing east on the path, pushed south by a 0.2 m/s current: its ground velocity has a southward part
    drifting = Kinematics(np.zeros(3), np.array([-0.2, 0.3, 0.0]), math.pi / 2)
    for _ in range(200):
        cmd = guidance.command(EAST, 1.0, drifting, 0.1)
    assert np.allclose(guidance.current_ned_m_s, [-0.2, 0.0], atol=0.02)
    assert cmd.heading_rad < math.pi / 2 - math.radians(20), "the bow turned north, into the current"


def test_boat_at_rest_on_its_point_keeps_its_heading():
    rest = PlanPoint(np.zeros(3), np.zeros(3), 1.0)
    cmd = BoatGuidance().command(rest, 1.0, at(0.0, 0.0), 0.1)
    assert cmd.speed_m_s == 0.0 and cmd.heading_rad == pytest.approx(math.pi / 2), "the bow stays where it is, not turned to the plan's yaw"


def test_boat_a_little_ahead_and_aside_backs_up_with_a_small_turn_rather_than_turning_round():
    cmd = BoatGuidance().command(EAST, 1.0, at(-0.0625, 0.5), 0.1)  # wanted through the water: 0.11 m/s, mostly back
    assert abs(cmd.heading_rad - math.pi / 2) < math.radians(30.0) and cmd.speed_m_s < 0.0


def test_boat_turns_round_when_the_way_back_through_the_water_is_fast():
    guidance = BoatGuidance()
    guidance._current = np.array([0.0, 0.2])  # a following current, learnt earlier
    cmd = guidance.command(EAST, 1.0, at(0.0, 3.0), 0.1)  # far ahead: 0.3 m/s back through the water
    assert cmd.heading_rad == pytest.approx(-math.pi / 2, abs=1e-6)
    assert cmd.speed_m_s < 0.0, "while its bow still points on, it backs (the ground speed along the bow it has)"


def test_integral_removes_a_steady_offset():
    guidance = BoatGuidance(BoatGuidanceOptions(integral_gain_per_s2=0.2, max_integral_m_s=0.25))
    first = guidance.command(EAST, 1.0, at(0.0, -0.2), 0.1).speed_m_s
    for _ in range(100):
        later = guidance.command(EAST, 1.0, at(0.0, -0.2), 0.1).speed_m_s
    assert later > first
    guidance.reset()
    assert guidance.command(EAST, 1.0, at(0.0, -0.2), 0.1).speed_m_s == pytest.approx(first)


def test_position_mode_streams_the_lead_point():
    lead = PlanPoint(np.array([0.0, 0.3, 0.0]), np.array([0.0, 0.3, 0.0]), 0.0)
    cmd = BoatGuidance(BoatGuidanceOptions(mode="position")).command(EAST, 1.0, at(0, 0), 0.1, lead_point=lead)
    assert np.allclose(cmd.position_ned, [0, 0.3, 0])
