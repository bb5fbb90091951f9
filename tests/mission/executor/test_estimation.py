"""The autopilot's position, and the independent filters that check it."""

import numpy as np

from coralguide.geodesy import GeoPoint, plan_to_geodetic
from hardware.dvl_a50_protocol import VelocityReport
from hardware.telemetry import VehicleState
from mission.events import Kinematics
from mission.executor.estimation import (
    AutopilotEstimator,
    BoatCrossCheck,
    RovCrossCheck,
)

ORIGIN = GeoPoint(56.55, 2.25, 0.0)


def test_boat_estimate_is_on_the_surface():
    est = AutopilotEstimator(surface_down_m=0.0)
    got = est.update(VehicleState(position_plan_ned=np.array([1.0, 2.0, 0.7]), velocity_plan_ned=np.array([0.1, 0.0, 0.2]), yaw_rad=0.5))
    assert np.allclose(got.position_ned, [1, 2, 0]) and np.allclose(got.velocity_ned, [0.1, 0, 0])
    assert est.update(VehicleState()) is got, "no new position: the last one stands"


def _boat_state(t, where_ned, yaw=0.0):
    return VehicleState(gps_position=plan_to_geodetic(where_ned, ORIGIN), gps_time_s=t, gps_eph_m=0.5,
                        gps_speed_m_s=0.0, gps_course_rad=0.0, yaw_rad=yaw, attitude_time_s=t)


def test_boat_autopilot_agreeing_with_its_gps_is_not_divergent_one_far_off_is():
    check = BoatCrossCheck(ORIGIN)
    here = np.array([3.0, -2.0, 0.0])
    for i in range(50):
        result = check.update(_boat_state(i * 0.2, here), Kinematics(here + [0.1, 0.0, 0.0]))
    assert result is not None and not result.divergent and result.gap_m < 0.5
    result = check.update(_boat_state(10.2, here), Kinematics(here + [6.0, 0.0, 0.0]))
    assert result.divergent and result.gap_m > 5.0


def test_rov_dead_reckoning_follows_the_dvl_and_flags_an_autopilot_that_jumps():
    start = np.array([0.0, 0.0, 5.0])
    check = RovCrossCheck(start, 0.0)
    forward = VelocityReport((0.2, 0.0, 0.0), 0.002, None, 3.0, True, (), 100.0, 0, None, None, "bottom", "json_v3.1", "velocity")
    for i in range(1, 101):  # 10 s north at 0.2 m/s, heading north
        t = i * 0.1
        check.on_dvl(t, forward)
        state = VehicleState(roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, yaw_rate_rad_s=0.0, attitude_time_s=t, depth_m=5.0)
        result = check.update(state, Kinematics(start + [0.2 * t, 0.0, 0.0]))
    assert abs(check.ekf.position_ned[0] - 2.0) < 0.1 and not result.divergent
    state = VehicleState(roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, yaw_rate_rad_s=0.0, attitude_time_s=10.1, depth_m=5.0)
    assert check.update(state, Kinematics(start + [2.0, 5.0, 0.0])).divergent
