"""Builders of the telemetry messages an ArduPilot vehicle sends, from simulator state.

Every builder returns the message as an ``Outgoing`` (its pymavlink class and the
arguments of its constructor: ``packing`` packs it without building the object) with its
integer fields clamped to their wire ranges (a simulator glitch must not crash the packer). Units on input are
SI (m, m/s, rad, Pa, A, V); conversions to MAVLink units happen here only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint
from sitl.interface import GpsFix, SensorFrame, Truth, Vec3
from sitl.mavlink.packing import Outgoing
from sitl.physics.body import ned_to_frd

GRAVITY_M_S2 = 9.80665
UINT16_MAX = 65535
INT16 = (-32768, 32767)
INT32 = (-(2**31), 2**31 - 1)
UINT32 = (0, 2**32 - 1)
UINT64 = (0, 2**64 - 1)

# MAV_SYS_STATUS_SENSOR bits (pymavlink's enum values)
SENSOR_GYRO = mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
SENSOR_ACCEL = mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
SENSOR_MAG = mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
SENSOR_ABS_PRESSURE = mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
SENSOR_GPS = mavlink2.MAV_SYS_STATUS_SENSOR_GPS
SENSOR_ANGULAR_RATE_CONTROL = mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
SENSOR_ATTITUDE_STABILIZATION = mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
SENSOR_YAW_POSITION = mavlink2.MAV_SYS_STATUS_SENSOR_YAW_POSITION
SENSOR_Z_ALTITUDE_CONTROL = mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
SENSOR_XY_POSITION_CONTROL = mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
SENSOR_MOTOR_OUTPUTS = mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
SENSOR_GEOFENCE = mavlink2.MAV_SYS_STATUS_GEOFENCE
SENSOR_AHRS = mavlink2.MAV_SYS_STATUS_AHRS
SENSOR_BATTERY = mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
SENSOR_PREARM_CHECK = mavlink2.MAV_SYS_STATUS_PREARM_CHECK


def clamp_int(value: float, bounds: tuple[int, int]) -> int:
    """Round ``value`` to an int inside ``bounds``; non-finite becomes 0 (or the low bound if 0 is outside)."""
    low, high = bounds
    if not math.isfinite(value):
        return 0 if low <= 0 <= high else low
    return int(min(max(round(value), low), high))


def _f(value: float) -> float:
    return float(value) if math.isfinite(value) else 0.0


def _fs(vector: Vec3) -> list[float]:
    """A 3-vector as finite Python floats (numpy scalars cost ten times more per operation)."""
    values = vector.tolist() if hasattr(vector, "tolist") else [float(v) for v in vector]
    return [v if math.isfinite(v) else 0.0 for v in values]


def _yaw_cdeg(yaw_rad: float) -> int:
    return clamp_int(math.degrees(yaw_rad) % 360.0 * 100.0, (0, 35999))


def _quaternion_xyzw(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Body-to-NED rotation of ZYX Euler angles as a quaternion (x, y, z, w)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def heartbeat(mav_type: int, base_mode: int, custom_mode: int, system_status: int) -> Outgoing:
    """HEARTBEAT of an ArduPilot autopilot (MAV_AUTOPILOT_ARDUPILOTMEGA, MAVLink version 3)."""
    return Outgoing(mavlink2.MAVLink_heartbeat_message, (mav_type, 3, base_mode & 0xFF, clamp_int(custom_mode, UINT32), system_status, 3))


def statustext(severity: int, text: str, *, message_id: int = 0, chunk_seq: int = 0) -> Outgoing:
    """One STATUSTEXT chunk (``text`` at most 50 characters)."""
    return Outgoing(mavlink2.MAVLink_statustext_message, (severity, text[:50].encode("ascii", errors="replace"), message_id, chunk_seq))


def attitude(time_boot_ms: int, truth: Truth) -> Outgoing:
    """ATTITUDE: roll/pitch/yaw (rad, yaw wrapped to +-pi) and body rates (rad/s)."""
    roll, pitch, yaw = _fs(truth.attitude_rpy_rad)
    p, q, r = _fs(truth.angular_rate_frd_rad_s)
    return Outgoing(mavlink2.MAVLink_attitude_message, (time_boot_ms, roll, pitch, math.atan2(math.sin(yaw), math.cos(yaw)), p, q, r))


def local_position_ned(time_boot_ms: int, position_ekf_ned: Vec3, velocity_ned: Vec3) -> Outgoing:
    """LOCAL_POSITION_NED relative to the EKF origin (m, m/s)."""
    x, y, z = _fs(position_ekf_ned)
    vx, vy, vz = _fs(velocity_ned)
    return Outgoing(mavlink2.MAVLink_local_position_ned_message, (time_boot_ms, x, y, z, vx, vy, vz))


def global_position_int(
    time_boot_ms: int, where: GeoPoint | None, alt_msl_m: float, relative_alt_m: float, velocity_ned: Vec3, yaw_rad: float
) -> Outgoing:
    """GLOBAL_POSITION_INT; lat/lon 0 while the EKF has no position (as ArduPilot's stale location)."""
    lat = clamp_int(where.lat_deg * 1e7, INT32) if where else 0
    lon = clamp_int(where.lon_deg * 1e7, INT32) if where else 0
    vx, vy, vz = (clamp_int(v * 100.0, INT16) for v in _fs(velocity_ned))
    return Outgoing(mavlink2.MAVLink_global_position_int_message, (
        time_boot_ms, lat, lon, clamp_int(alt_msl_m * 1000.0, INT32), clamp_int(relative_alt_m * 1000.0, INT32), vx, vy, vz, _yaw_cdeg(yaw_rad),
    ))


def gps_raw_int(time_usec: int, gps: GpsFix | None) -> Outgoing:
    """GPS_RAW_INT from the receiver's fix (fix_type 1 = no fix when the antenna has none)."""
    if gps is None:
        return Outgoing(mavlink2.MAVLink_gps_raw_int_message, (time_usec, 1, 0, 0, 0, UINT16_MAX, UINT16_MAX, 0, UINT16_MAX, 0))
    vn, ve = _f(gps.velocity_ned[0]), _f(gps.velocity_ned[1])
    speed = math.hypot(vn, ve)
    cog = clamp_int(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0, (0, 35999)) if speed > 0.1 else UINT16_MAX
    return Outgoing(mavlink2.MAVLink_gps_raw_int_message, (
        time_usec,
        clamp_int(gps.fix_type, (0, 255)),
        clamp_int(gps.lat_deg * 1e7, INT32),
        clamp_int(gps.lon_deg * 1e7, INT32),
        clamp_int(gps.alt_m * 1000.0, INT32),
        clamp_int(gps.eph_m * 100.0, (0, UINT16_MAX)),
        clamp_int(gps.epv_m * 100.0, (0, UINT16_MAX)),
        clamp_int(speed * 100.0, (0, UINT16_MAX)),
        cog,
        clamp_int(gps.satellites, (0, 255)),
    ))


def imu_fields(sensors: SensorFrame) -> list[int]:
    """The nine IMU fields RAW_IMU and SCALED_IMU2 share: accel mG, gyro mrad/s, mag mGauss (FRD)."""
    acc = [clamp_int(a * (1000.0 / GRAVITY_M_S2), INT16) for a in _fs(sensors.accel_frd_m_s2)]  # mG
    gyr = [clamp_int(w * 1000.0, INT16) for w in _fs(sensors.gyro_frd_rad_s)]  # mrad/s
    mag = [clamp_int(m * 1000.0, INT16) for m in _fs(sensors.mag_frd_gauss)]  # mGauss
    return acc + gyr + mag


def raw_imu(time_usec: int, imu: list[int], temperature_c: float) -> Outgoing:
    """RAW_IMU (ArduPilot fills it with scaled values: mG, mrad/s, mGauss; ``imu`` from ``imu_fields``)."""
    return Outgoing(mavlink2.MAVLink_raw_imu_message, (time_usec, *imu, 0, clamp_int(temperature_c * 100.0, INT16)))


def scaled_imu2(time_boot_ms: int, imu: list[int], temperature_c: float) -> Outgoing:
    """SCALED_IMU2 (second IMU; same readings)."""
    return Outgoing(mavlink2.MAVLink_scaled_imu2_message, (time_boot_ms, *imu, clamp_int(temperature_c * 100.0, INT16)))


def scaled_pressure(time_boot_ms: int, pressure_pa: float, temperature_c: float, *, instance: int) -> Outgoing:
    """SCALED_PRESSURE (instance 0) or SCALED_PRESSURE2 (instance 1): hPa and cdegC."""
    cls = mavlink2.MAVLink_scaled_pressure_message if instance == 0 else mavlink2.MAVLink_scaled_pressure2_message
    return Outgoing(cls, (time_boot_ms, _f(pressure_pa) / 100.0, 0.0, clamp_int(temperature_c * 100.0, INT16)))


def vfr_hud(truth: Truth, alt_msl_m: float, throttle_pct: int) -> Outgoing:
    """VFR_HUD: speeds m/s, heading deg, throttle %, alt m MSL (negative underwater), climb m/s up."""
    vn, ve, vd = _fs(truth.velocity_ned)
    speed = math.hypot(vn, ve)
    heading = clamp_int(math.degrees(_f(truth.attitude_rpy_rad[2])) % 360.0, (0, 359))
    return Outgoing(mavlink2.MAVLink_vfr_hud_message, (speed, speed, heading, clamp_int(throttle_pct, (0, 100)), _f(alt_msl_m), -vd))


def sys_status(sensors_mask: int, healthy_mask: int, sensors: SensorFrame, *, enabled_mask: int | None = None) -> Outgoing:
    """SYS_STATUS with battery voltage (mV), current (cA) and remaining (%); enabled
    defaults to present."""
    return Outgoing(mavlink2.MAVLink_sys_status_message, (
        sensors_mask,
        sensors_mask if enabled_mask is None else enabled_mask,
        healthy_mask & 0xFFFFFFFF,
        100,
        clamp_int(sensors.battery_voltage_v * 1000.0, (0, UINT16_MAX)),
        clamp_int(sensors.battery_current_a * 100.0, INT16),
        clamp_int(sensors.battery_remaining_pct, (-1, 100)),
        0,
        0,
        0,
        0,
        0,
        0,
    ))


def battery_status(sensors: SensorFrame, consumed_mah: float) -> Outgoing:
    """BATTERY_STATUS: total voltage in the first cell slot (cells unknown), as ArduPilot does."""
    voltages = [clamp_int(sensors.battery_voltage_v * 1000.0, (0, UINT16_MAX - 1))] + [UINT16_MAX] * 9
    return Outgoing(mavlink2.MAVLink_battery_status_message, (
        0,
        0,
        1,
        INT16[1],
        voltages,
        clamp_int(sensors.battery_current_a * 100.0, INT16),
        clamp_int(consumed_mah, INT32),
        -1,
        clamp_int(sensors.battery_remaining_pct, (-1, 100)),
    ))


def ekf_status_report(flags: int, velocity: float, pos_horiz: float, pos_vert: float, compass: float) -> Outgoing:
    """EKF_STATUS_REPORT with the given EKF_STATUS_FLAGS and innovation test ratios (terrain 0)."""
    return Outgoing(mavlink2.MAVLink_ekf_status_report_message, (flags & 0xFFFF, _f(velocity), _f(pos_horiz), _f(pos_vert), _f(compass), 0.0))


def system_time(time_unix_usec: int, time_boot_ms: int) -> Outgoing:
    """SYSTEM_TIME (unix time 0 when the vehicle has no clock source)."""
    return Outgoing(mavlink2.MAVLink_system_time_message, (clamp_int(time_unix_usec, UINT64), clamp_int(time_boot_ms, UINT32)))


class TrueMotion(NamedTuple):
    """Ground truth as SIMSTATE and SIM_STATE report it, as finite floats: attitude (rad),
    specific force (body FRD, m/s^2, what an ideal accelerometer reads), body rates (rad/s)
    and velocity (NED, m/s); ``true_motion`` converts it once for both messages."""

    rpy_rad: list[float]
    specific_force_frd_m_s2: list[float]
    rate_frd_rad_s: list[float]
    velocity_ned_m_s: list[float]


def true_motion(truth: Truth) -> TrueMotion:
    return TrueMotion(_fs(truth.attitude_rpy_rad), _specific_force_frd(truth), _fs(truth.angular_rate_frd_rad_s), _fs(truth.velocity_ned))


def simstate(motion: TrueMotion, where: GeoPoint) -> Outgoing:
    """SIMSTATE (ardupilotmega): ground-truth attitude, body specific force, rates, position."""
    roll, pitch, yaw = motion.rpy_rad
    return Outgoing(mavlink2.MAVLink_simstate_message, (
        roll, pitch, yaw, *motion.specific_force_frd_m_s2, *motion.rate_frd_rad_s,
        clamp_int(where.lat_deg * 1e7, INT32), clamp_int(where.lon_deg * 1e7, INT32),
    ))  # fmt: skip


def sim_state(motion: TrueMotion, where: GeoPoint) -> Outgoing:
    """SIM_STATE (common): ground truth with quaternion, velocity NED and altitude."""
    roll, pitch, yaw = motion.rpy_rad
    x, y, z, w = _quaternion_xyzw(roll, pitch, yaw)
    vn, ve, vd = motion.velocity_ned_m_s
    return Outgoing(mavlink2.MAVLink_sim_state_message, (
        float(w), float(x), float(y), float(z), roll, pitch, yaw, *motion.specific_force_frd_m_s2, *motion.rate_frd_rad_s,
        float(where.lat_deg), float(where.lon_deg), float(where.alt_m), 0.0, 0.0, vn, ve, vd,
        clamp_int(where.lat_deg * 1e7, INT32), clamp_int(where.lon_deg * 1e7, INT32),
    ))  # fmt: skip


def _specific_force_frd(truth: Truth) -> list[float]:
    an, ae, ad = _fs(truth.accel_ned_m_s2)
    roll, pitch, yaw = _fs(truth.attitude_rpy_rad)
    return list(ned_to_frd(roll, pitch, yaw, an, ae, ad - GRAVITY_M_S2))


def home_position(home: GeoPoint, home_ekf_ned: Vec3, time_usec: int) -> Outgoing:
    """HOME_POSITION: geodetic (1e7 deg, mm AMSL) and local NED from the EKF origin (m)."""
    x, y, z = _fs(home_ekf_ned)
    return Outgoing(mavlink2.MAVLink_home_position_message, (
        clamp_int(home.lat_deg * 1e7, INT32), clamp_int(home.lon_deg * 1e7, INT32), clamp_int(home.alt_m * 1000.0, INT32),
        x, y, z, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec,
    ))  # fmt: skip


def gps_global_origin(origin: GeoPoint, time_usec: int) -> Outgoing:
    """GPS_GLOBAL_ORIGIN: the EKF origin (1e7 deg, mm AMSL)."""
    return Outgoing(mavlink2.MAVLink_gps_global_origin_message, (
        clamp_int(origin.lat_deg * 1e7, INT32), clamp_int(origin.lon_deg * 1e7, INT32), clamp_int(origin.alt_m * 1000.0, INT32), time_usec,
    ))


def autopilot_version(capabilities: int, version: tuple[int, int, int], git_hash: bytes) -> Outgoing:
    """AUTOPILOT_VERSION with an official-release firmware version word."""
    major, minor, patch = version
    sw = (major << 24) | (minor << 16) | (patch << 8) | 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
    custom = list(git_hash[:8].ljust(8, b"0"))
    return Outgoing(mavlink2.MAVLink_autopilot_version_message, (capabilities, sw, 0, 0, 0, custom, [0] * 8, [0] * 8, 0, 0, 0))


def position_target_local_ned(time_boot_ms: int, type_mask: int, position: Vec3, velocity: Vec3, yaw_rad: float, yaw_rate_rad_s: float) -> Outgoing:
    """POSITION_TARGET_LOCAL_NED (frame LOCAL_NED, EKF-frame metres)."""
    p = _fs(position)
    v = _fs(velocity)
    return Outgoing(mavlink2.MAVLink_position_target_local_ned_message, (time_boot_ms, 1, type_mask, *p, *v, 0.0, 0.0, 0.0, _f(yaw_rad), _f(yaw_rate_rad_s)))


def position_target_global_int(time_boot_ms: int, target: GeoPoint) -> Outgoing:
    """POSITION_TARGET_GLOBAL_INT as ArduPilot reports its destination (frame GLOBAL, position only)."""
    type_mask = 0b111 << 3 | 0b111 << 6 | 1 << 10 | 1 << 11 | 0xF000
    return Outgoing(mavlink2.MAVLink_position_target_global_int_message, (
        time_boot_ms, 0, type_mask & 0xFFFF, clamp_int(target.lat_deg * 1e7, INT32), clamp_int(target.lon_deg * 1e7, INT32),
        _f(target.alt_m), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ))  # fmt: skip


def mission_current(seq: int, total: int, mission_state: int) -> Outgoing:
    """MISSION_CURRENT (seq, item count, MISSION_STATE)."""
    return Outgoing(mavlink2.MAVLink_mission_current_message, (clamp_int(seq, (0, UINT16_MAX)), clamp_int(total, (0, UINT16_MAX)), mission_state, 0))
