"""Setpoint encodings: the masks and frames each firmware honours."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.frames import FrameMap, GeoPoint, geodetic_to_plan
from hardware.setpoints import (MASK_POSITION, MASK_POSVEL, MASK_POSVEL_YAW, MASK_VELOCITY, Setpoint, global_int_target,
                                heading_speed_target, local_ned_target)

ORIGIN = GeoPoint(56.55, 2.25, 0.0)


def _wire(msg):
    """Pack and parse the message, as the vehicle would receive it."""
    mav = mavlink2.MAVLink(None, 255, 190)
    return mavlink2.MAVLink(None, 0, 0).parse_buffer(msg.pack(mav))[0]


def test_documented_mask_values():
    # reference §1.3: position only 0x0DF8, pos+vel 0x0DC0, velocity only 0x0DC7
    assert (MASK_POSITION, MASK_POSVEL, MASK_VELOCITY) == (0x0DF8, 0x0DC0, 0x0DC7)
    assert MASK_POSVEL_YAW == 0x09C0


def test_local_ned_goes_through_the_frame_map():
    fmap = FrameMap((10.0, -5.0, 0.0))
    msg = _wire(local_ned_target(Setpoint(np.array([12.0, -4.0, 7.5]), np.array([0.3, 0.0, -0.1]), 0.5), fmap, 1, 1234))
    assert msg.coordinate_frame == mavlink2.MAV_FRAME_LOCAL_NED
    assert (msg.x, msg.y, msg.z) == pytest.approx((2.0, 1.0, 7.5))
    assert (msg.vx, msg.vy, msg.vz) == pytest.approx((0.3, 0.0, -0.1))
    assert msg.type_mask == MASK_POSVEL_YAW and msg.yaw == pytest.approx(0.5)
    assert msg.type_mask & (0b111 << 6) == 0b111 << 6, "acceleration must be ignored or both firmwares drop it"


def test_position_only_mask_without_velocity():
    msg = _wire(local_ned_target(Setpoint(np.array([1.0, 2.0, 3.0])), FrameMap.identity(), 1, 0))
    assert msg.type_mask == MASK_POSITION


def test_global_int_amsl_and_relative():
    target = np.array([5.0, 3.0, 4.0])
    amsl = _wire(global_int_target(Setpoint(target), ORIGIN, 2, 0))
    assert amsl.coordinate_frame == mavlink2.MAV_FRAME_GLOBAL_INT and amsl.alt == pytest.approx(-4.0)
    back = geodetic_to_plan(GeoPoint(amsl.lat_int * 1e-7, amsl.lon_int * 1e-7, amsl.alt), ORIGIN)
    assert np.allclose(back, target, atol=0.01)  # 1e-7 degrees is ~1 cm
    relative = _wire(global_int_target(Setpoint(target), ORIGIN, 1, 0, relative_alt_home=GeoPoint(56.55, 2.25, -1.0)))
    assert relative.coordinate_frame == mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and relative.alt == pytest.approx(-3.0)


def test_heading_speed_reverse_is_negative_vx():
    ahead = _wire(heading_speed_target(math.radians(30), 0.4, 2, 0))
    astern = _wire(heading_speed_target(math.radians(30), -0.4, 2, 0))
    assert ahead.vx == pytest.approx(0.4) and astern.vx == pytest.approx(-0.4)
    assert ahead.vy == 0.0 and ahead.yaw == pytest.approx(math.radians(30))
    assert ahead.type_mask & 0b111 == 0b111, "position ignored"
    assert not ahead.type_mask & (1 << 10), "yaw used"
