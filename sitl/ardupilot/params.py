"""The BlueROV2 and BlueBoat parameter sets this project gives ArduSub and ArduRover SITL.

``BlueRov2Params`` and ``BlueBoatParams`` are the values written to each binary's
defaults file (``write_param_file``, ArduPilot's ``NAME VALUE`` format, loaded with
``--defaults``); ``Physics`` says which physics drives the binaries, which changes a few of
them (the boat's outputs, the physics frame rate). Unknown names in a defaults file are
ignored by ArduPilot, so both the pre-4.7 and 4.7 parameter names are written
(SYSID_THISMAV and MAV_SYSID, SYSID_MYGCS and MAV_GCS_SYSID).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Mapping

from sitl.physics.boat_control import BoatControlParams
from sitl.physics.sensors import GRAVITY_M_S2, PressureConfig

# Sensor calibration values sim_vehicle.py loads from Tools/autotest/default_params (sub.parm,
# rover.parm): without them the simulated IMU counts as uncalibrated and arming is refused.
_SITL_INS_CALIBRATION: dict[str, float] = {
    **{f"INS_ACC{n}OFFS_{axis}": 0.001 for n in ("", "2") for axis in "XYZ"},
    **{f"INS_ACC{n}SCAL_{axis}": 1.001 for n in ("", "2") for axis in "XYZ"},
}
# sub.parm's compass offsets: they cancel SITL's default simulated offsets (SIM_MAG1_OFS 5, 13, -18)
_SITL_COMPASS = {f"COMPASS_OFS{n}_{axis}": v for n in ("", "2", "3") for axis, v in zip("XYZ", (5, 13, -18))}

# SITL's simulated water is sea water of 1024 kg/m^3 (AP_Baro::SimpleUnderWaterAtmosphere, used
# by AP_Baro_SITL in ArduSub); ArduSub turns pressure into depth as dp / 9800 / BARO_SPEC_GRAV
# (AP_Baro::update), so with the default 1.0 every depth reads 2.4 % deep. 1.024 is also what an
# operator sets at sea (9800 Pa/m against 1024 * 9.80665 leaves 0.07 %).
SEA_WATER_SPECIFIC_GRAVITY = 1.024
# SITL's baro noise is uniform, +-SIM_BARO_RND metres per 10 ms sample (default 0.2 m, sub.parm
# 0.02 m); the built-in simulator's Bar30 has a 20 Pa (2 mm) standard deviation, which a uniform
# amplitude of sqrt(3) sigma gives. It matters at the surface too: ArduSub takes any reading
# above its zero as the new zero (Sub::read_barometer -> AP_Baro::update_calibration), so the
# noise amplitude becomes a depth bias.
_BAR30 = PressureConfig()
SUB_BARO_NOISE_M = round(math.sqrt(3.0) * _BAR30.sigma_pa / (_BAR30.water_density_kg_m3 * GRAVITY_M_S2), 4)
# Physics frames per second a JSON binary asks for (SIM_RATE_HZ; SITL's default is 1200): one per
# ArduSub main loop (400 Hz), and the bridge's world steps at the same rate.
JSON_FRAME_RATE_HZ = 400


class Physics(Enum):
    """Which physics drives the binaries: their own built-in models, or this project's
    ``SimWorld`` (tether, current, obstacles) through the JSON interface."""

    BUILTIN = "builtin"
    JSON = "coralguide"


@dataclass(frozen=True)
class BlueRov2Params:
    """The BlueROV2 parameter set for ArduSub. ``frame_config`` 1 = vectored (BlueROV2),
    2 = vectored 6DOF (Heavy). ``fs_pilot_input``: 0 off, 1 warn, 2 disarm (the firmware
    default; SITL's own RC input at 50 Hz keeps it quiet). ``fs_gcs_enable`` None keeps the
    firmware default (2, disarm 5 s after the last GCS heartbeat). ``baro_specific_gravity``
    (BARO_SPEC_GRAV) is that of SITL's simulated sea water; ``baro_noise_m`` (SIM_BARO_RND,
    SIM_BAR2_RND) the depth sensor's simulated noise amplitude; with JSON physics the binary
    asks for ``json_frame_rate_hz`` frames a second (SIM_RATE_HZ). ``extra`` wins."""

    sysid: int = 1
    gcs_sysid: int = 255
    frame_config: int = 1
    fs_pilot_input: int = 2
    fs_gcs_enable: int | None = None
    baro_specific_gravity: float = SEA_WATER_SPECIFIC_GRAVITY
    baro_noise_m: float = SUB_BARO_NOISE_M
    json_frame_rate_hz: int = JSON_FRAME_RATE_HZ
    extra: Mapping[str, float] = field(default_factory=dict)

    def values(self, physics: Physics = Physics.JSON) -> dict[str, float]:
        """``NAME: value`` for the defaults file of an ArduSub run with ``physics``."""
        values: dict[str, float] = {
            **_SITL_INS_CALIBRATION,
            **_SITL_COMPASS,
            "BATT_MONITOR": 4,
            "FRAME_CONFIG": self.frame_config,
            **_sysid_params(self.sysid, self.gcs_sysid),
            "FS_PILOT_INPUT": self.fs_pilot_input,
            "BARO_SPEC_GRAV": self.baro_specific_gravity,
            "SIM_BARO_RND": self.baro_noise_m,
            "SIM_BAR2_RND": self.baro_noise_m,
        }
        if self.fs_gcs_enable is not None:
            values["FS_GCS_ENABLE"] = self.fs_gcs_enable
        if physics is Physics.JSON:
            values["SIM_RATE_HZ"] = self.json_frame_rate_hz
        values.update(self.extra)
        return values


@dataclass(frozen=True)
class BlueBoatParams:
    """The BlueBoat parameter set for ArduRover (FRAME_CLASS 2 = boat: heartbeat SURFACE_BOAT).

    ``skid_steering`` None means: port/starboard thrusters on SERVO1/SERVO3 (ThrottleLeft 73,
    ThrottleRight 74, 1000..1500..2000 us) with JSON physics, as the real BlueBoat; but
    ArduRover's default rudder-and-throttle outputs with the built-in ``motorboat`` model,
    whose physics reads servo 1 as a rudder and servo 3 as throttle. WP_SPEED as ArduPilot's
    BlueBoat model uses it (SITL_Models Gazebo/docs/BlueBoat.md). The speed feed-forward
    (CRUISE_SPEED / CRUISE_THROTTLE, None: as the hull needs) and the steering-rate tuning
    fit the hull being driven (``boat_tuning``). With JSON physics the binary asks for
    ``json_frame_rate_hz`` frames a second (SIM_RATE_HZ). ``extra`` wins.
    """

    sysid: int = 2
    gcs_sysid: int = 255
    cruise_speed_m_s: float | None = None
    cruise_throttle_pct: float | None = None
    wp_speed_m_s: float = 2.0
    skid_steering: bool | None = None
    json_frame_rate_hz: int = JSON_FRAME_RATE_HZ
    extra: Mapping[str, float] = field(default_factory=dict)

    def values(self, physics: Physics = Physics.JSON) -> dict[str, float]:
        """``NAME: value`` for the defaults file of an ArduRover run with ``physics``."""
        skid = self.skid_steering if self.skid_steering is not None else physics is Physics.JSON
        values: dict[str, float] = {
            **_SITL_INS_CALIBRATION,
            **_SITL_COMPASS,
            "BATT_MONITOR": 4,
            "FRAME_CLASS": 2,
            **_sysid_params(self.sysid, self.gcs_sysid),
            **boat_tuning(physics),
            "WP_SPEED": self.wp_speed_m_s,
            "SERVO1_MIN": 1000, "SERVO1_TRIM": 1500, "SERVO1_MAX": 2000,
            "SERVO3_MIN": 1000, "SERVO3_TRIM": 1500, "SERVO3_MAX": 2000,
            "RC1_MIN": 1000, "RC1_MAX": 2000, "RC1_TRIM": 1500,
            "RC3_MIN": 1000, "RC3_MAX": 2000, "RC3_TRIM": 1500,
        }
        if self.cruise_speed_m_s is not None:
            values["CRUISE_SPEED"] = self.cruise_speed_m_s
        if self.cruise_throttle_pct is not None:
            values["CRUISE_THROTTLE"] = self.cruise_throttle_pct
        if skid:
            values["SERVO1_FUNCTION"] = 73  # throttle left (port thruster)
            values["SERVO3_FUNCTION"] = 74  # throttle right (starboard thruster)
        if physics is Physics.JSON:
            values["SIM_RATE_HZ"] = self.json_frame_rate_hz
        values.update(self.extra)
        return values


def boat_tuning(physics: Physics) -> dict[str, float]:
    """ArduRover's speed feed-forward and steering-rate tuning for the hull ``physics`` drives.

    JSON: this project's BlueBoat hull, with the values the built-in simulator's ArduRover
    uses on it (``BoatControlParams``: 1 m/s at 19 % throttle, 90 deg/s turn rate limit,
    rate feed-forward 0.3). Built-in: ArduPilot's ``motorboat`` model (``SIM_Sailboat.cpp``:
    thrust (pwm - 1500) * 0.1 N against 0.5 v^2 N, so about 5.5 m/s at 30 %), with
    sim_vehicle.py's rover.parm values for it.
    """
    if physics is Physics.JSON:
        hull = BoatControlParams()
        return {
            "CRUISE_SPEED": hull.cruise_speed_m_s,
            "CRUISE_THROTTLE": round(100.0 * hull.cruise_throttle),
            "ATC_STR_RAT_FF": hull.steer_rate_ff,
            "ATC_STR_RAT_MAX": round(math.degrees(hull.steer_rate_max_rad_s), 3),
            "ATC_STR_ACC_MAX": round(math.degrees(hull.steer_accel_max_rad_s2), 3),
        }
    return {"CRUISE_SPEED": 5.0, "CRUISE_THROTTLE": 30, "ATC_SPEED_P": 0.1, "ATC_STR_RAT_FF": 0.75}


def _sysid_params(sysid: int, gcs_sysid: int) -> dict[str, float]:
    for name, value in (("sysid", sysid), ("gcs_sysid", gcs_sysid)):
        if not 1 <= value <= 255:
            raise ValueError(f"{name} must be 1..255, got {value}")
    # pre-4.7 and 4.7 names; the binary ignores the ones it does not know
    return {"SYSID_THISMAV": sysid, "MAV_SYSID": sysid, "SYSID_MYGCS": gcs_sysid, "MAV_GCS_SYSID": gcs_sysid}


def write_param_file(path: str | os.PathLike[str], values: Mapping[str, float]) -> Path:
    """Write ``NAME VALUE`` lines (ArduPilot's defaults-file format) and return the path."""
    out = Path(path)
    lines = []
    for name, value in values.items():
        if not name or " " in name or len(name) > 16:
            raise ValueError(f"not an ArduPilot parameter name: {name!r}")
        if not math.isfinite(float(value)):
            raise ValueError(f"{name} must be finite, got {value}")
        text = str(int(value)) if float(value).is_integer() else repr(float(value))
        lines.append(f"{name} {text}\n")
    out.write_text("".join(lines), encoding="ascii")
    return out

