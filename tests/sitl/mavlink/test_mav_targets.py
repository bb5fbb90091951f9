"""Decoding SET_POSITION_TARGET_* the way ArduSub and ArduRover do (frames, type_mask, drops)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind
from sitl.mavlink.frames import EkfFrame, SimFrame
from sitl.mavlink.targets import Pose, rover_global_int, rover_local_ned, sub_global_int, sub_local_ned

POS_ONLY, POS_YAW, VEL_ONLY, VEL_YAW_RATE, POS_VEL = 0x0DF8, 0x09F8, 0x0DC7, 0x05C7, 0x0DC0
SIM = SimFrame(GeoPoint(47.0, 8.0, 0.0))
# EKF origin 10 m north, 20 m east of the simulator origin
EKF = EkfFrame(SIM, SIM.to_geodetic(np.array([10.0, 20.0, 0.0])))
HERE = Pose(np.array([1.0, 2.0, 3.0]), math.pi / 2)  # facing east


def local(frame: int, mask: int, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, yaw=0.0, yaw_rate=0.0):
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, x, y, z, vx, vy, vz, 0, 0, 0, yaw, yaw_rate
    )


def glob(frame: int, mask: int, lat: float, lon: float, alt: float, vx=0.0, vy=0.0, vz=0.0):
    return mavlink2.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, int(lat * 1e7), int(lon * 1e7), alt, vx, vy, vz, 0, 0, 0, 0, 0
    )


def test_sub_local_ned_is_relative_to_the_ekf_origin_with_z_down() -> None:
    target = sub_local_ned(local(1, POS_ONLY, 5.0, -3.0, 2.0), HERE, EKF).target
    assert target is not None and target.kind is ControlKind.POSITION and not target.times_out
    np.testing.assert_allclose(target.position_ned, [15.0, 17.0, 2.0], atol=1e-6)


def test_sub_offset_and_body_frames() -> None:
    offset = sub_local_ned(local(7, POS_ONLY, 1.0, 0.0, 0.5), HERE, EKF).target
    np.testing.assert_allclose(offset.position_ned, [2.0, 2.0, 3.5], atol=1e-9)
    body = sub_local_ned(local(8, POS_ONLY, 1.0, 0.0, 0.0), HERE, EKF).target  # forward = east
    np.testing.assert_allclose(body.position_ned, [1.0, 3.0, 3.0], atol=1e-9)
    frd = sub_local_ned(local(12, VEL_ONLY, vx=0.5), HERE, EKF).target
    np.testing.assert_allclose(frd.velocity_ned, [0.0, 0.5, 0.0], atol=1e-9)
    relative_yaw = sub_local_ned(local(9, POS_YAW, yaw=math.pi / 2), HERE, EKF).target
    assert relative_yaw.yaw_rad == pytest.approx(math.pi)


def test_sub_mask_combinations() -> None:
    vel = sub_local_ned(local(1, VEL_ONLY, vx=0.3), HERE, EKF).target
    assert vel.kind is ControlKind.VELOCITY and vel.times_out
    posvel = sub_local_ned(local(1, POS_VEL, 1, 1, 1, 0.2, 0, 0), HERE, EKF).target
    assert posvel.kind is ControlKind.POSVEL and posvel.times_out
    yaw_rate = sub_local_ned(local(1, VEL_YAW_RATE, vx=0.1, yaw_rate=0.2), HERE, EKF).target
    assert yaw_rate.yaw_rate_rad_s == pytest.approx(0.2) and yaw_rate.yaw_rad is None
    # z ignored makes the whole position "ignored"; with velocity ignored too nothing is left
    assert sub_local_ned(local(1, 0x0DF8 | 0b100, 1, 1), HERE, EKF).target is None


@pytest.mark.parametrize(
    "msg",
    [
        local(1, 0x0038, 1, 1, 1),  # accelerations not ignored
        local(0, POS_ONLY, 1, 1, 1),  # MAV_FRAME_GLOBAL is not a local frame
        local(1, 0x0FFF),  # everything ignored
        local(1, POS_ONLY, math.nan, 0, 0),
    ],
)
def test_sub_drops_what_the_firmware_drops(msg) -> None:
    assert sub_local_ned(msg, HERE, EKF).target is None


def test_sub_needs_an_origin() -> None:
    assert sub_local_ned(local(1, POS_ONLY, 1, 1, 1), HERE, None).target is None


def test_sub_global_int_relative_alt_and_alt_hold_depth() -> None:
    home = GeoPoint(47.0, 8.0, 0.0)
    where = SIM.to_geodetic(np.array([30.0, -5.0, 0.0]))
    target = sub_global_int(glob(6, POS_ONLY, where.lat_deg, where.lon_deg, -4.0), HERE, EKF, home, alt_hold=False).target
    np.testing.assert_allclose(target.position_ned, [30.0, -5.0, 4.0], atol=0.02)
    assert sub_global_int(glob(11, POS_ONLY, where.lat_deg, where.lon_deg, 2.0), HERE, EKF, home, alt_hold=False).target is None
    assert sub_global_int(glob(1, POS_ONLY, where.lat_deg, where.lon_deg, -4.0), HERE, EKF, home, alt_hold=False).target is None
    depth = sub_global_int(glob(5, 0x0DFB, 0, 0, -7.5), HERE, EKF, home, alt_hold=True)
    assert depth.depth_m == pytest.approx(7.5) and depth.target is None
    assert sub_global_int(glob(5, POS_ONLY | 0b100, 0, 0, -7.5), HERE, EKF, home, alt_hold=True).depth_m is None
    assert sub_global_int(glob(6, POS_ONLY, 95.0, 8.0, 0.0), HERE, EKF, home, alt_hold=False).target is None


@settings(max_examples=40, deadline=None)
@given(north=st.floats(-200, 200), east=st.floats(-200, 200), alt_amsl=st.floats(-100, 10),
       home_alt=st.floats(-5, 50), frame=st.sampled_from([0, 5]))
def test_sub_global_int_amsl_frames_take_the_altitude_above_sea_level(north, east, alt_amsl, home_alt, frame) -> None:
    """GLOBAL / GLOBAL_INT: the altitude is above mean sea level whatever home's altitude
    (real ArduSub 4.7 flies it; differential step sub.guided.global_int.pos_amsl)."""
    where = SIM.to_geodetic(np.array([north, east, 0.0]))
    home = GeoPoint(47.0, 8.0, home_alt)
    target = sub_global_int(glob(frame, POS_ONLY, where.lat_deg, where.lon_deg, alt_amsl), HERE, EKF, home,
                            alt_hold=False).target
    assert target is not None and target.kind is ControlKind.POSITION
    np.testing.assert_allclose(target.position_ned, [north, east, SIM.origin.alt_m - alt_amsl], atol=0.02)
    relative = sub_global_int(glob(frame + 1 if frame == 5 else 3, POS_ONLY, where.lat_deg, where.lon_deg, alt_amsl),
                              HERE, EKF, home, alt_hold=False).target
    assert relative.position_ned[2] == pytest.approx(SIM.origin.alt_m - home_alt - alt_amsl, abs=0.02)


def test_rover_local_ned_ignores_z_and_velocity_becomes_heading_and_speed() -> None:
    boat = Pose(np.array([0.0, 0.0, 0.0]), 0.0)
    pos = rover_local_ned(local(1, POS_ONLY, 5, 5, 9), boat, EKF, speed_max_m_s=2.0).target
    np.testing.assert_allclose(pos.position_ned, [15.0, 25.0, 0.0], atol=1e-6)
    vel = rover_local_ned(local(1, VEL_ONLY, vx=0.0, vy=3.0), boat, EKF, speed_max_m_s=2.0).target
    assert vel.kind is ControlKind.VELOCITY and vel.times_out
    np.testing.assert_allclose(vel.velocity_ned, [0.0, 2.0, 0.0], atol=1e-9)  # capped at the default speed
    assert vel.yaw_rad == pytest.approx(math.pi / 2)


def test_rover_rejections() -> None:
    boat = Pose(np.zeros(3), 0.0)
    accel = rover_local_ned(local(1, 0x0038, 1, 1), boat, EKF, speed_max_m_s=2.0)
    assert accel.target is None and accel.statustext == "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask"
    assert rover_local_ned(local(12, POS_ONLY, 1, 1), boat, EKF, speed_max_m_s=2.0).target is None  # no BODY_FRD
    assert rover_local_ned(local(1, POS_ONLY, 1, 1), boat, None, speed_max_m_s=2.0).target is None


def test_rover_global_int_any_global_frame_altitude_ignored() -> None:
    boat = Pose(np.array([0.0, 0.0, 0.1]), 0.0)
    where = SIM.to_geodetic(np.array([-12.0, 40.0, 0.0]))
    for frame in (0, 5, 6, 11):
        t = rover_global_int(glob(frame, POS_ONLY, where.lat_deg, where.lon_deg, 123.0), boat, EKF, speed_max_m_s=2.0).target
        np.testing.assert_allclose(t.position_ned, [-12.0, 40.0, 0.1], atol=0.02)
    assert rover_global_int(glob(1, POS_ONLY, where.lat_deg, where.lon_deg, 0), boat, EKF, speed_max_m_s=2.0).target is None
