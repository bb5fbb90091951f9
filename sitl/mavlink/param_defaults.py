"""Default parameter sets of a BlueROV2 on ArduSub and a BlueBoat on ArduRover (<= 4.6 names).

Values are the firmware defaults (``ArduSub/Parameters.cpp``, ``Rover/Parameters.cpp``,
library defaults) plus the BlueBoat / BlueOS DVL configuration described in the
project's ArduPilot reference. Only parameters a ground tool reads or sets are listed.

Exception, marked "BlueROV2 set": the ArduSub WPNAV_* / PILOT_SPEED_* speeds are those
of the simulated BlueROV2's controller profile (1 m/s horizontal, 0.5 m/s vertical)
rather than ArduSub's 5 m/s defaults, so that what a tool reads is what the vehicle does.
"""

from __future__ import annotations

from sitl.mavlink.params import ParamSpec, ParamType
from sitl.mavlink.streams import StreamGroup, stream_param_name

MAX_CHANNELS = 4

I8, I16, I32, F = ParamType.INT8, ParamType.INT16, ParamType.INT32, ParamType.REAL32

_SUB_STREAM_RATES_HZ: dict[StreamGroup, int] = {
    StreamGroup.RAW_SENS: 2,
    StreamGroup.EXT_STAT: 2,
    StreamGroup.RC_CHAN: 2,
    StreamGroup.RAW_CTRL: 0,
    StreamGroup.POSITION: 3,
    StreamGroup.EXTRA1: 10,
    StreamGroup.EXTRA2: 10,
    StreamGroup.EXTRA3: 3,
    StreamGroup.PARAMS: 0,
    StreamGroup.ADSB: 0,
}

_ROVER_STREAM_RATES_HZ: dict[StreamGroup, int] = {g: 1 for g in StreamGroup} | {
    StreamGroup.PARAMS: 10,
    StreamGroup.ADSB: 0,
}


def _stream_specs(rates_hz: dict[StreamGroup, int]) -> list[ParamSpec]:
    return [
        ParamSpec(stream_param_name(n, group), I16, rates_hz[group])
        for n in range(MAX_CHANNELS)
        for group in StreamGroup
    ]


def ardusub_params(system_id: int = 1) -> list[ParamSpec]:
    """BlueROV2 (vectored frame, Bar30, DVL via BlueOS) on ArduSub."""
    return [
        ParamSpec("SYSID_THISMAV", I16, system_id),
        ParamSpec("SYSID_MYGCS", I16, 255),
        ParamSpec("FRAME_CONFIG", I8, 1),
        ParamSpec("ARMING_CHECK", I32, 1),
        ParamSpec("FS_GCS_ENABLE", I8, 2),
        ParamSpec("FS_GCS_TIMEOUT", F, 5.0),
        ParamSpec("FS_PILOT_INPUT", I8, 2),
        ParamSpec("FS_PILOT_TIMEOUT", F, 3.0),
        ParamSpec("FS_LEAK_ENABLE", I8, 1),
        ParamSpec("FS_EKF_ACTION", I8, 0),
        ParamSpec("FS_EKF_THRESH", F, 0.8),
        ParamSpec("FS_TERRAIN_ENAB", I8, 0),
        ParamSpec("FS_CRASH_CHECK", I8, 0),
        ParamSpec("FS_PRESS_ENABLE", I8, 0),
        ParamSpec("FS_PRESS_MAX", I32, 105000),
        ParamSpec("FS_TEMP_ENABLE", I8, 0),
        ParamSpec("FS_TEMP_MAX", I8, 62),
        ParamSpec("WPNAV_SPEED", F, 100.0),  # BlueROV2 set (ArduSub default 500 cm/s)
        ParamSpec("WPNAV_SPEED_UP", F, 50.0),  # BlueROV2 set (250)
        ParamSpec("WPNAV_SPEED_DN", F, 50.0),  # BlueROV2 set (150)
        ParamSpec("WPNAV_ACCEL", F, 100.0),  # BlueROV2 set (250)
        ParamSpec("WPNAV_RADIUS", F, 200.0),
        ParamSpec("WP_YAW_BEHAVIOR", I8, 4),
        ParamSpec("PILOT_SPEED_UP", I16, 50),  # BlueROV2 set (500)
        ParamSpec("PILOT_SPEED_DN", I16, 0),
        ParamSpec("PILOT_ACCEL_Z", I16, 100),
        ParamSpec("ANGLE_MAX", I16, 4500),
        ParamSpec("JS_GAIN_DEFAULT", F, 0.5),
        ParamSpec("JS_GAIN_MAX", F, 1.0),
        ParamSpec("JS_GAIN_MIN", F, 0.25),
        ParamSpec("JS_GAIN_STEPS", I8, 4),
        ParamSpec("SURFACE_DEPTH", I16, -10),
        ParamSpec("BARO_SPEC_GRAV", F, 1.0),
        ParamSpec("AHRS_EKF_TYPE", I8, 3),
        ParamSpec("EK3_SRC1_POSXY", I8, 6),
        ParamSpec("EK3_SRC1_VELXY", I8, 6),
        ParamSpec("EK3_SRC1_POSZ", I8, 1),
        ParamSpec("EK3_SRC1_VELZ", I8, 0),
        ParamSpec("EK3_SRC1_YAW", I8, 1),
        ParamSpec("VISO_TYPE", I8, 1),
        ParamSpec("GPS_TYPE", I8, 0),
        ParamSpec("ORIGIN_LAT", F, 0.0),
        ParamSpec("ORIGIN_LON", F, 0.0),
        ParamSpec("ORIGIN_ALT", F, 0.0),
        ParamSpec("RC_OVERRIDE_TIME", F, 3.0),
        ParamSpec("BATT_MONITOR", I8, 4),
        ParamSpec("BATT_CAPACITY", I32, 18000),
        ParamSpec("BATT_LOW_VOLT", F, 0.0),
        ParamSpec("BATT_CRT_VOLT", F, 0.0),
        ParamSpec("BATT_LOW_MAH", I32, 0),
        ParamSpec("BATT_CRT_MAH", I32, 0),
        ParamSpec("BATT_LOW_TIMER", I32, 10),
        ParamSpec("BATT_FS_VOLTSRC", I8, 0),
        ParamSpec("BATT_FS_LOW_ACT", I8, 0),
        ParamSpec("BATT_FS_CRT_ACT", I8, 0),
        ParamSpec("SERIAL0_PROTOCOL", I8, 2),
        *_stream_specs(_SUB_STREAM_RATES_HZ),
    ]


def ardurover_params(system_id: int = 1) -> list[ParamSpec]:
    """BlueBoat (skid-steer boat, FRAME_CLASS 2) on ArduRover."""
    return [
        ParamSpec("SYSID_THISMAV", I16, system_id),
        ParamSpec("SYSID_MYGCS", I16, 255),
        ParamSpec("FRAME_CLASS", I8, 2),
        ParamSpec("FRAME_TYPE", I8, 0),
        ParamSpec("ARMING_CHECK", I32, 1),
        ParamSpec("FS_ACTION", I8, 2),
        ParamSpec("FS_TIMEOUT", F, 1.5),
        ParamSpec("FS_GCS_ENABLE", I8, 0),
        ParamSpec("FS_GCS_TIMEOUT", F, 5.0),
        ParamSpec("FS_THR_ENABLE", I8, 1),
        ParamSpec("FS_THR_VALUE", I16, 910),
        ParamSpec("FS_EKF_ACTION", I8, 1),
        ParamSpec("FS_EKF_THRESH", F, 0.8),
        ParamSpec("FS_CRASH_CHECK", I8, 0),
        ParamSpec("FS_OPTIONS", I32, 0),
        ParamSpec("WP_SPEED", F, 2.0),
        ParamSpec("WP_RADIUS", F, 2.0),
        ParamSpec("WP_ACCEL", F, 0.0),
        ParamSpec("WP_JERK", F, 0.0),
        ParamSpec("WP_PIVOT_ANGLE", I16, 60),
        # As the physics' feed-forward (BoatControlParams): this hull needs 19 % at 1 m/s.
        ParamSpec("CRUISE_SPEED", F, 1.0),
        ParamSpec("CRUISE_THROTTLE", I8, 19),
        ParamSpec("SPEED_MAX", F, 0.0),
        ParamSpec("TURN_RADIUS", F, 0.9),
        ParamSpec("RTL_SPEED", F, 0.0),
        ParamSpec("ATC_ACCEL_MAX", F, 1.0),
        ParamSpec("ATC_DECEL_MAX", F, 0.0),
        ParamSpec("LOIT_RADIUS", F, 2.0),
        ParamSpec("LOIT_TYPE", I8, 0),
        ParamSpec("LOIT_SPEED_GAIN", F, 0.5),
        ParamSpec("MIS_DONE_BEHAVE", I8, 0),
        ParamSpec("STICK_MIXING", I8, 0),
        ParamSpec("RC_OVERRIDE_TIME", F, 3.0),
        ParamSpec("SERVO1_FUNCTION", I16, 73),
        ParamSpec("SERVO3_FUNCTION", I16, 74),
        ParamSpec("AHRS_EKF_TYPE", I8, 3),
        ParamSpec("EK3_SRC1_POSXY", I8, 3),
        ParamSpec("EK3_SRC1_VELXY", I8, 3),
        ParamSpec("EK3_SRC1_POSZ", I8, 1),
        ParamSpec("INITIAL_MODE", I8, 0),
        ParamSpec("GPS_TYPE", I8, 1),
        ParamSpec("BATT_MONITOR", I8, 4),
        ParamSpec("BATT_CAPACITY", I32, 15600),
        ParamSpec("BATT_LOW_VOLT", F, 0.0),
        ParamSpec("BATT_CRT_VOLT", F, 0.0),
        ParamSpec("BATT_LOW_MAH", I32, 0),
        ParamSpec("BATT_CRT_MAH", I32, 0),
        ParamSpec("BATT_LOW_TIMER", I32, 10),
        ParamSpec("BATT_FS_VOLTSRC", I8, 0),
        ParamSpec("BATT_FS_LOW_ACT", I8, 0),
        ParamSpec("BATT_FS_CRT_ACT", I8, 0),
        ParamSpec("SERIAL0_PROTOCOL", I8, 2),
        *_stream_specs(_ROVER_STREAM_RATES_HZ),
    ]
