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

# Sensor calibration values sim_vehicle.py loads from Tools/autotest/default_params (sub.parm,
# rover.parm): without them the simulated IMU counts as uncalibrated and arming is refused.
_SITL_INS_CALIBRATION: dict[str, float] = {
    **{f"INS_ACC{n}OFFS_{axis}": 0.001 for n in ("", "2") for axis in "XYZ"},
    **{f"INS_ACC{n}SCAL_{axis}": 1.001 for n in ("", "2") for axis in "XYZ"},
}
# sub.parm's compass offsets: they cancel SITL's default simulated offsets (SIM_MAG1_OFS 5, 13, -18)
_SITL_COMPASS = {f"COMPASS_OFS{n}_{axis}": v for n in ("", "2", "3") for axis, v in zip("XYZ", (5, 13, -18))}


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
    firmware default (2, disarm 5 s after the last GCS heartbeat). ``extra`` wins."""

    sysid: int = 1
    gcs_sysid: int = 255
    frame_config: int = 1
    fs_pilot_input: int = 2
    fs_gcs_enable: int | None = None
    extra: Mapping[str, float] = field(default_factory=dict)

    def values(self) -> dict[str, float]:
        values: dict[str, float] = {
            **_SITL_INS_CALIBRATION,
            **_SITL_COMPASS,
            "BATT_MONITOR": 4,
            "FRAME_CONFIG": self.frame_config,
            **_sysid_params(self.sysid, self.gcs_sysid),
            "FS_PILOT_INPUT": self.fs_pilot_input,
        }
        if self.fs_gcs_enable is not None:
            values["FS_GCS_ENABLE"] = self.fs_gcs_enable
        values.update(self.extra)
        return values


@dataclass(frozen=True)
class BlueBoatParams:
    """The BlueBoat parameter set for ArduRover (FRAME_CLASS 2 = boat: heartbeat SURFACE_BOAT).

    ``skid_steering`` None means: port/starboard thrusters on SERVO1/SERVO3 (ThrottleLeft 73,
    ThrottleRight 74, 1000..1500..2000 us) with JSON physics, as the real BlueBoat; but
    ArduRover's default rudder-and-throttle outputs with the built-in ``motorboat`` model,
    whose physics reads servo 1 as a rudder and servo 3 as throttle. Speeds as ArduPilot's
    BlueBoat model uses them (SITL_Models Gazebo/docs/BlueBoat.md). ``extra`` wins.
    """

    sysid: int = 2
    gcs_sysid: int = 255
    cruise_speed_m_s: float = 2.0
    cruise_throttle_pct: float = 50.0
    wp_speed_m_s: float = 2.0
    skid_steering: bool | None = None
    extra: Mapping[str, float] = field(default_factory=dict)

    def values(self, physics: Physics = Physics.JSON) -> dict[str, float]:
        skid = self.skid_steering if self.skid_steering is not None else physics is Physics.JSON
        values: dict[str, float] = {
            **_SITL_INS_CALIBRATION,
            **_SITL_COMPASS,
            "BATT_MONITOR": 4,
            "FRAME_CLASS": 2,
            **_sysid_params(self.sysid, self.gcs_sysid),
            "CRUISE_SPEED": self.cruise_speed_m_s,
            "CRUISE_THROTTLE": self.cruise_throttle_pct,
            "WP_SPEED": self.wp_speed_m_s,
            "SERVO1_MIN": 1000, "SERVO1_TRIM": 1500, "SERVO1_MAX": 2000,
            "SERVO3_MIN": 1000, "SERVO3_TRIM": 1500, "SERVO3_MAX": 2000,
            "RC1_MIN": 1000, "RC1_MAX": 2000, "RC1_TRIM": 1500,
            "RC3_MIN": 1000, "RC3_MAX": 2000, "RC3_TRIM": 1500,
        }
        if skid:
            values["SERVO1_FUNCTION"] = 73  # throttle left (port thruster)
            values["SERVO3_FUNCTION"] = 74  # throttle right (starboard thruster)
        values.update(self.extra)
        return values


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

