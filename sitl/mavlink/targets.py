"""Decoding SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT the way ArduSub and ArduRover do.

Pure functions: a message plus the vehicle's pose and frames in, a ``TargetResult``
out. Anything the firmware silently drops gives an empty result; Rover's accel
complaint comes back as ``statustext``. Whether the current mode accepts targets at
all is the caller's business. Positions returned are simulator-frame NED metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind, Vec3
from sitl.mavlink.frames import EkfFrame, valid_lat_lon

# POSITION_TARGET_TYPEMASK bits (MAVLink common.xml)
POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
Z_IGNORE = 1 << 2

# MAV_FRAME values
FRAME_GLOBAL = 0
FRAME_LOCAL_NED = 1
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_LOCAL_OFFSET_NED = 7
FRAME_BODY_NED = 8
FRAME_BODY_OFFSET_NED = 9
FRAME_GLOBAL_TERRAIN_ALT = 10
FRAME_GLOBAL_TERRAIN_ALT_INT = 11
FRAME_BODY_FRD = 12

_SUB_LOCAL_FRAMES = {FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_BODY_FRD}
_ROVER_LOCAL_FRAMES = {FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED}
_ROVER_GLOBAL_FRAMES = {
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT,
    FRAME_GLOBAL_TERRAIN_ALT_INT,
}
_BODY_FRAMES = {FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_BODY_FRD}


@dataclass(frozen=True)
class Pose:
    """Where the vehicle is now: simulator-frame NED metres, yaw radians (0 north, clockwise)."""

    position_ned: Vec3
    yaw_rad: float


@dataclass
class GuidedTarget:
    """A GUIDED target as the firmware stores it.

    ``times_out`` marks targets whose velocity part lapses after 3 s without an update
    (ArduSub: velocity and posvel; ArduRover: heading/speed and turn-rate/speed).
    """

    kind: ControlKind
    position_ned: Vec3 | None = None
    velocity_ned: Vec3 | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    times_out: bool = False


@dataclass
class TargetResult:
    """What one SET_POSITION_TARGET_* message does: a target, a depth target, or nothing."""

    target: GuidedTarget | None = None
    depth_m: float | None = None
    statustext: str | None = None


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _rotate_body_to_ned(x: float, y: float, yaw_rad: float) -> tuple[float, float]:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return x * c - y * s, x * s + y * c


def _wrap_pi(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def _flags(type_mask: int) -> tuple[bool, bool, bool, bool, bool]:
    return (
        bool(type_mask & POS_IGNORE),
        bool(type_mask & VEL_IGNORE),
        bool(type_mask & ACC_IGNORE),
        bool(type_mask & YAW_IGNORE),
        bool(type_mask & YAW_RATE_IGNORE),
    )


def sub_local_ned(msg, pose: Pose, ekf: EkfFrame | None) -> TargetResult:
    """ArduSub SET_POSITION_TARGET_LOCAL_NED (GCS_MAVLink_Sub.cpp)."""
    frame = msg.coordinate_frame
    if frame not in _SUB_LOCAL_FRAMES or ekf is None:
        return TargetResult()
    pos_ignore, vel_ignore, acc_ignore, yaw_ignore, yaw_rate_ignore = _flags(msg.type_mask)
    if not acc_ignore or (pos_ignore and vel_ignore):
        return TargetResult()
    body = frame in _BODY_FRAMES
    position = None
    if not pos_ignore:
        if not _finite(msg.x, msg.y, msg.z):
            return TargetResult()
        x, y = _rotate_body_to_ned(msg.x, msg.y, pose.yaw_rad) if body else (msg.x, msg.y)
        if frame == FRAME_LOCAL_NED:
            position = ekf.to_sim(np.array([x, y, msg.z]))
        else:
            position = np.asarray(pose.position_ned, dtype=float) + np.array([x, y, msg.z])
    velocity = None
    if not vel_ignore:
        if not _finite(msg.vx, msg.vy, msg.vz):
            return TargetResult()
        vx, vy = _rotate_body_to_ned(msg.vx, msg.vy, pose.yaw_rad) if body else (msg.vx, msg.vy)
        velocity = np.array([vx, vy, msg.vz])
    yaw = None
    if not yaw_ignore and math.isfinite(msg.yaw):
        yaw = _wrap_pi(msg.yaw + (pose.yaw_rad if frame == FRAME_BODY_OFFSET_NED else 0.0))
    yaw_rate = msg.yaw_rate if not yaw_rate_ignore and math.isfinite(msg.yaw_rate) else None
    if position is not None and velocity is not None:
        kind, times_out = ControlKind.POSVEL, True
    elif velocity is not None:
        kind, times_out = ControlKind.VELOCITY, True
    else:
        kind, times_out = ControlKind.POSITION, False
    return TargetResult(GuidedTarget(kind, position, velocity, yaw, yaw_rate, times_out))


def sub_global_int(msg, pose: Pose, ekf: EkfFrame | None, home: GeoPoint | None, *, alt_hold: bool) -> TargetResult:
    """ArduSub SET_POSITION_TARGET_GLOBAL_INT (GCS_MAVLink_Sub.cpp).

    The altitude's frame is the coordinate frame's (``mavlink_coordinate_frame_to_location_alt_frame``):
    GLOBAL / GLOBAL_INT metres above mean sea level, GLOBAL_RELATIVE_ALT(_INT) above home;
    terrain frames need terrain data the vehicle has not, any other frame is ignored. In
    ALT_HOLD only the depth is used: ``alt`` is metres up from the EKF datum.
    """
    mask = msg.type_mask
    if alt_hold:
        if mask & Z_IGNORE or not math.isfinite(msg.alt):
            return TargetResult()
        return TargetResult(depth_m=-float(msg.alt))
    pos_ignore, vel_ignore, acc_ignore, _, _ = _flags(mask)
    if not acc_ignore or ekf is None:
        return TargetResult()
    velocity = None
    if not vel_ignore:
        if not _finite(msg.vx, msg.vy, msg.vz):
            return TargetResult()
        velocity = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
    if pos_ignore:
        if velocity is None:
            return TargetResult()
        return TargetResult(GuidedTarget(ControlKind.VELOCITY, velocity_ned=velocity, times_out=True))
    lat_deg, lon_deg = msg.lat_int * 1e-7, msg.lon_int * 1e-7
    if not valid_lat_lon(lat_deg, lon_deg) or not math.isfinite(msg.alt):
        return TargetResult()
    frame = msg.coordinate_frame
    if frame in (FRAME_GLOBAL, FRAME_GLOBAL_INT):
        alt_amsl_m = float(msg.alt)
    elif frame in (FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT) and home is not None:
        alt_amsl_m = home.alt_m + float(msg.alt)
    else:
        return TargetResult()  # terrain frames need terrain data; other frames are not locations
    position = ekf.geodetic_to_sim(GeoPoint(lat_deg, lon_deg, alt_amsl_m))
    if velocity is None:
        return TargetResult(GuidedTarget(ControlKind.POSITION, position_ned=position))
    return TargetResult(GuidedTarget(ControlKind.POSVEL, position, velocity, times_out=True))


def _rover_target(
    position: Vec3 | None,
    vx: float,
    vy: float,
    flags: tuple[bool, bool, bool, bool, bool],
    yaw: float,
    yaw_rate: float,
    pose: Pose,
    body: bool,
    speed_max_m_s: float,
    message_name: str,
) -> TargetResult:
    """Common tail of Rover's two handlers: velocity -> heading + speed, then the case table."""
    pos_ignore, vel_ignore, acc_ignore, yaw_ignore, yaw_rate_ignore = flags
    speed = 0.0
    heading = 0.0
    if not vel_ignore:
        if not _finite(vx, vy):
            return TargetResult()
        speed = min(math.hypot(vx, vy), speed_max_m_s)
        heading = math.atan2(vy, vx) + (pose.yaw_rad if body else 0.0)
    if not yaw_ignore:
        if not math.isfinite(yaw):
            return TargetResult()
        heading = yaw + (pose.yaw_rad if body else 0.0)
    turn_rate = 0.0
    if not yaw_rate_ignore:
        if not math.isfinite(yaw_rate):
            return TargetResult()
        turn_rate = yaw_rate
    direction = -1.0 if (not vel_ignore and (not yaw_ignore or not yaw_rate_ignore) and vx < 0) else 1.0
    if not acc_ignore:
        return TargetResult(statustext=f"Ignoring {message_name}; set ACC_IGNORE in mask")
    if not pos_ignore:
        return TargetResult(GuidedTarget(ControlKind.POSITION, position_ned=position))
    heading = _wrap_pi(heading)
    if not vel_ignore and yaw_rate_ignore:
        # heading and speed (heading from the velocity vector or from yaw)
        v = direction * speed * np.array([math.cos(heading), math.sin(heading), 0.0])
        return TargetResult(GuidedTarget(ControlKind.VELOCITY, velocity_ned=v, yaw_rad=heading, times_out=True))
    if not vel_ignore and yaw_ignore and not yaw_rate_ignore:
        v = direction * speed * np.array([math.cos(pose.yaw_rad), math.sin(pose.yaw_rad), 0.0])
        return TargetResult(GuidedTarget(ControlKind.VELOCITY, velocity_ned=v, yaw_rate_rad_s=turn_rate, times_out=True))
    if vel_ignore and not yaw_ignore and yaw_rate_ignore:
        return TargetResult(GuidedTarget(ControlKind.VELOCITY, velocity_ned=np.zeros(3), yaw_rad=heading, times_out=True))
    if vel_ignore and yaw_ignore and not yaw_rate_ignore:
        return TargetResult(
            GuidedTarget(ControlKind.VELOCITY, velocity_ned=np.zeros(3), yaw_rate_rad_s=turn_rate, times_out=True)
        )
    return TargetResult()


def rover_local_ned(msg, pose: Pose, ekf: EkfFrame | None, *, speed_max_m_s: float) -> TargetResult:
    """ArduRover SET_POSITION_TARGET_LOCAL_NED (GCS_MAVLink_Rover.cpp); z is ignored."""
    frame = msg.coordinate_frame
    if ekf is None or frame not in _ROVER_LOCAL_FRAMES:
        return TargetResult()
    flags = _flags(msg.type_mask)
    body = frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)
    here = np.asarray(pose.position_ned, dtype=float)
    position = None
    if not flags[0]:
        if not _finite(msg.x, msg.y):
            return TargetResult()
        if frame == FRAME_LOCAL_NED:
            position = ekf.to_sim(np.array([msg.x, msg.y, 0.0]))
        else:
            x, y = _rotate_body_to_ned(msg.x, msg.y, pose.yaw_rad) if body else (msg.x, msg.y)
            position = here + np.array([x, y, 0.0])
        position[2] = here[2]
    return _rover_target(
        position, msg.vx, msg.vy, flags, msg.yaw, msg.yaw_rate, pose, body, speed_max_m_s, "SET_POSITION_TARGET_LOCAL_NED"
    )


def rover_global_int(msg, pose: Pose, ekf: EkfFrame | None, *, speed_max_m_s: float) -> TargetResult:
    """ArduRover SET_POSITION_TARGET_GLOBAL_INT: lat/lon used, altitude ignored."""
    if msg.coordinate_frame not in _ROVER_GLOBAL_FRAMES or ekf is None:
        return TargetResult()
    flags = _flags(msg.type_mask)
    position = None
    if not flags[0]:
        lat_deg, lon_deg = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        if not valid_lat_lon(lat_deg, lon_deg):
            return TargetResult()
        position = ekf.geodetic_to_sim(GeoPoint(lat_deg, lon_deg, ekf.origin.alt_m))
        position[2] = float(pose.position_ned[2])
    return _rover_target(
        position, msg.vx, msg.vy, flags, msg.yaw, msg.yaw_rate, pose, False, speed_max_m_s, "SET_POSITION_TARGET_GLOBAL_INT"
    )
