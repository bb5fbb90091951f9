"""GUIDED setpoints and their MAVLink encodings, with the type masks each firmware honours.

A ``Setpoint`` is in the plan frame. Encoding turns it into
SET_POSITION_TARGET_LOCAL_NED (the vehicle's EKF frame, through its ``FrameMap``) or
SET_POSITION_TARGET_GLOBAL_INT (geodetic, through the plan's origin). Both firmwares drop a
target whose acceleration is not ignored, so every mask here ignores it. ArduSub honours
position + velocity (+ yaw) as a moving target; ArduRover takes the position alone when one is
given (velocity and yaw ignored), or velocity alone as heading + speed (reference §1.3, §2.3).
Position-only targets re-sent faster than about 3 Hz make ArduSub crawl (each restarts a leg
from rest, reference §8): stream position **and** velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.frames import FrameMap, GeodeticLike, plan_to_geodetic
from hardware.link import AUTOPILOT_COMPONENT_ID

POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11

MASK_POSITION = VEL_IGNORE | ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE  # 0x0DF8
MASK_POSITION_YAW = VEL_IGNORE | ACC_IGNORE | YAW_RATE_IGNORE  # 0x09F8
MASK_POSVEL = ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE  # 0x0DC0
MASK_POSVEL_YAW = ACC_IGNORE | YAW_RATE_IGNORE  # 0x09C0
MASK_VELOCITY = POS_IGNORE | ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE  # 0x0DC7
MASK_VELOCITY_YAW = POS_IGNORE | ACC_IGNORE | YAW_RATE_IGNORE  # 0x09C7


@dataclass(frozen=True)
class Setpoint:
    """A target in the plan frame: position NED [m], velocity feed-forward NED [m/s] or None
    (the plan's axes are the vehicle's: a velocity needs no mapping), yaw [rad, 0 north,
    clockwise] or None."""

    position_plan_ned: np.ndarray
    velocity_plan_ned: np.ndarray | None = None
    yaw_rad: float | None = None

    def is_finite(self) -> bool:
        parts = [self.position_plan_ned] + ([self.velocity_plan_ned] if self.velocity_plan_ned is not None else [])
        return all(np.all(np.isfinite(p)) for p in parts) and (self.yaw_rad is None or math.isfinite(self.yaw_rad))


def _mask(setpoint: Setpoint) -> int:
    if setpoint.velocity_plan_ned is None:
        return MASK_POSITION if setpoint.yaw_rad is None else MASK_POSITION_YAW
    return MASK_POSVEL if setpoint.yaw_rad is None else MASK_POSVEL_YAW


def local_ned_target(setpoint: Setpoint, frame_map: FrameMap, target_system: int, time_boot_ms: int) -> mavlink2.MAVLink_message:
    """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (the vehicle's EKF frame)."""
    vehicle_north_m, vehicle_east_m, vehicle_down_m = frame_map.to_vehicle(setpoint.position_plan_ned)
    vx, vy, vz = setpoint.velocity_plan_ned if setpoint.velocity_plan_ned is not None else (0.0, 0.0, 0.0)
    yaw = setpoint.yaw_rad if setpoint.yaw_rad is not None else 0.0
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        time_boot_ms & 0xFFFFFFFF, target_system, AUTOPILOT_COMPONENT_ID, mavlink2.MAV_FRAME_LOCAL_NED, _mask(setpoint),
        float(vehicle_north_m), float(vehicle_east_m), float(vehicle_down_m), float(vx), float(vy), float(vz), 0.0, 0.0, 0.0, float(yaw), 0.0,
    )


def global_int_target(setpoint: Setpoint, plan_origin: GeodeticLike, target_system: int, time_boot_ms: int,
                      *, relative_alt_home: GeodeticLike | None = None) -> mavlink2.MAVLink_message:
    """SET_POSITION_TARGET_GLOBAL_INT: AMSL altitude (MAV_FRAME_GLOBAL_INT), or above home
    (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, what newer ArduSub requires) when ``relative_alt_home`` is given."""
    where = plan_to_geodetic(setpoint.position_plan_ned, plan_origin)
    if relative_alt_home is not None:
        frame, alt = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, where.alt_m - relative_alt_home.alt_m
    else:
        frame, alt = mavlink2.MAV_FRAME_GLOBAL_INT, where.alt_m
    vx, vy, vz = setpoint.velocity_plan_ned if setpoint.velocity_plan_ned is not None else (0.0, 0.0, 0.0)
    yaw = setpoint.yaw_rad if setpoint.yaw_rad is not None else 0.0
    return mavlink2.MAVLink_set_position_target_global_int_message(
        time_boot_ms & 0xFFFFFFFF, target_system, AUTOPILOT_COMPONENT_ID, frame, _mask(setpoint),
        int(round(where.lat_deg * 1e7)), int(round(where.lon_deg * 1e7)), float(alt),
        float(vx), float(vy), float(vz), 0.0, 0.0, 0.0, float(yaw), 0.0,
    )


def heading_speed_target(heading_rad: float, speed_m_s: float, target_system: int, time_boot_ms: int) -> mavlink2.MAVLink_message:
    """ArduRover heading + signed speed: velocity and yaw given, so speed = |vx| and, as the
    firmware reads it, vx < 0 means reverse (GCS_MAVLink_Rover.cpp); ``heading_rad`` is the bow's."""
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        time_boot_ms & 0xFFFFFFFF, target_system, AUTOPILOT_COMPONENT_ID, mavlink2.MAV_FRAME_LOCAL_NED, MASK_VELOCITY_YAW,
        0.0, 0.0, 0.0, float(speed_m_s), 0.0, 0.0, 0.0, 0.0, 0.0, float(heading_rad), 0.0,
    )
