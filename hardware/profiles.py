"""Vehicle profiles: what CoralGuide assumes about a BlueROV2, a BlueROV2 Heavy and a BlueBoat.

A profile names the firmware and MAVLink identity the vehicle should report, the limits a
plan may use, where the tether is attached, the endpoints to connect to (BlueOS on the
vehicle, ArduPilot SITL or the built-in simulator) and the parameters the vehicle ships
with, so preflight can compare what it reads against what it expects.

Planning limits are deliberately a fraction of what the hardware can do: they match the
planner's defaults (``coralguide.scenario._DEFAULTS``; ``tests/hardware/test_profiles.py``
keeps them equal). ``top_speed_m_s`` is the hardware's figure, for checks and warnings only.
No product code reads the profiles yet (docs/hardware.md).

Sources (see ``../shared/reference/ardupilot-mavlink.md``): MAV_TYPE and modes from
ArduSub / Rover sources (section 0); failsafe and frame defaults from ``ArduSub/Parameters.cpp``
and ``Rover/Parameters.cpp`` (sections 1.9, 1.14, 2.1, 2.4); BlueOS endpoints (section 5.1);
DVL address (section 5.2). Parameter names are ArduPilot <= 4.6's; ``PARAM_RENAMES`` maps
them to 4.7's.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType
from typing import Mapping

from pymavlink.dialects.v20 import common as _mav

# ArduPilot 4.7 renamed these (reference section 3.10); values are unchanged.
PARAM_RENAMES: Mapping[str, str] = MappingProxyType({
    "SYSID_THISMAV": "MAV_SYSID",
    "SYSID_MYGCS": "MAV_GCS_SYSID",
})

GCS_SYSTEM_ID = 255  # SYSID_MYGCS / MAV_GCS_SYSID default: the id the failsafes count
BLUEOS_VEHICLE_HOST = "192.168.2.2"
BLUEOS_TOPSIDE_HOST = "192.168.2.1"
BLUEOS_GCS_URL = "udpin:0.0.0.0:14550"  # BlueOS's "GCS Client Link" sends to topside :14550
DVL_A50_PORT = 16171
DVL_A50_FALLBACK_HOST = "192.168.194.95"  # always-on fallback address of the A50


class Firmware(Enum):
    """The ArduPilot firmware a vehicle runs."""

    ARDUSUB = "ArduSub"
    ARDUROVER = "ArduRover"


@dataclass(frozen=True)
class Endpoints:
    """Connection strings (pymavlink's syntax) for each way of reaching the vehicle.

    ``blueos``: what the topside opens for a vehicle behind BlueOS (it listens; the vehicle at
    ``vehicle_host`` sends to it). ``sitl``: ArduPilot SITL's SERIAL0 for this instance (and the
    built-in simulator's default, which serves the same ports). ``dvl_host``: the DVL's address
    on the vehicle network, or None without a DVL.
    """

    blueos: str
    vehicle_host: str
    sitl: str
    dvl_host: str | None = None
    dvl_port: int = DVL_A50_PORT


@dataclass(frozen=True)
class TetherAttachment:
    """Where the tether leaves the vehicle: metres from its reference point, body frame FRD
    (x forward, y right, z down). On a level vehicle this is the scenario's
    ``tether.<vehicle>_attach_ned`` offset."""

    forward_m: float
    right_m: float
    down_m: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.forward_m, self.right_m, self.down_m)


@dataclass(frozen=True)
class VehicleProfile:
    """One vehicle model. Speeds m/s, accelerations m/s^2, lengths m.

    ``role``: "auv" or "asv", the vehicle's slot in a scenario and a plan.
    ``mav_type``: the HEARTBEAT type the autopilot must report (MAV_TYPE_SUBMARINE 12,
    MAV_TYPE_SURFACE_BOAT 11; an ArduRover reporting 10 has FRAME_CLASS not set to Boat).
    ``max_speed_m_s``, ``max_accel_m_s2``, ``min_turn_radius_m``: planning limits (horizontal).
    ``max_vertical_speed_m_s``: planning limit for depth changes (0 for a surface vessel).
    ``top_speed_m_s``: what the hardware can do flat out (vendor / third-party figure).
    ``radius_m``, ``clearance_m``: the planner's collision radius and margin.
    ``shipped_parameters``: parameter name (<= 4.6 names) -> value the vehicle ships with.
    """

    name: str
    description: str
    role: str
    firmware: Firmware
    mav_type: int
    frame: str  # ArduPilot SITL model / frame name
    system_id: int
    max_speed_m_s: float
    max_accel_m_s2: float
    min_turn_radius_m: float
    max_vertical_speed_m_s: float
    top_speed_m_s: float
    radius_m: float
    clearance_m: float
    tether_attachment: TetherAttachment
    endpoints: Endpoints
    shipped_parameters: Mapping[str, float] = field(default_factory=dict)
    mav_autopilot: int = _mav.MAV_AUTOPILOT_ARDUPILOTMEGA

    def planner_limits(self) -> dict[str, float]:
        """The vehicle limits in the scenario file's keys ([asv] / [auv] tables)."""
        return {
            "max_speed_m_s": self.max_speed_m_s,
            "max_accel_m_s2": self.max_accel_m_s2,
            "clearance_m": self.clearance_m,
            "radius_m": self.radius_m,
            "min_turn_radius_m": self.min_turn_radius_m,
        }

    def expected_parameter(self, name: str) -> float | None:
        """The shipped value of ``name`` under either its <= 4.6 or its 4.7 name; None if the
        profile does not fix it."""
        if name in self.shipped_parameters:
            return self.shipped_parameters[name]
        for old, new in PARAM_RENAMES.items():
            if name == new and old in self.shipped_parameters:
                return self.shipped_parameters[old]
        return None


# ArduSub defaults (Parameters.cpp) that the mission depends on, section 1.9 of the reference.
_ARDUSUB_FAILSAFES: dict[str, float] = {
    "FS_GCS_ENABLE": 2,  # disarm
    "FS_GCS_TIMEOUT": 5.0,
    "FS_PILOT_INPUT": 2,  # disarm
    "FS_PILOT_TIMEOUT": 3.0,
    "FS_LEAK_ENABLE": 1,  # warn
    "FS_EKF_ACTION": 0,
    "FS_EKF_THRESH": 0.8,
    "FS_TERRAIN_ENAB": 0,
    "FS_CRASH_CHECK": 0,
}
# The BlueOS Water Linked DVL extension's configuration (reference section 1.12).
_ARDUSUB_DVL: dict[str, float] = {
    "AHRS_EKF_TYPE": 3,
    "EK3_SRC1_POSXY": 6,
    "EK3_SRC1_VELXY": 6,
    "EK3_SRC1_POSZ": 1,
    "VISO_TYPE": 1,
    "RNGFND1_TYPE": 10,
}
# Rover defaults (Parameters.cpp) plus the boat frame and skid-steer outputs (sections 2.1, 2.4).
_ARDUROVER_BOAT: dict[str, float] = {
    "FRAME_CLASS": 2,  # Boat: HEARTBEAT type SURFACE_BOAT
    "FRAME_TYPE": 0,
    "SERVO1_FUNCTION": 73,  # ThrottleLeft (port thruster)
    "SERVO3_FUNCTION": 74,  # ThrottleRight (starboard thruster)
    "FS_ACTION": 2,  # Hold
    "FS_TIMEOUT": 1.5,
    "FS_GCS_ENABLE": 0,
    "FS_GCS_TIMEOUT": 5.0,
    "FS_THR_ENABLE": 1,
    "FS_THR_VALUE": 910,
    "FS_EKF_ACTION": 1,  # Hold
    "FS_EKF_THRESH": 0.8,
    "FS_CRASH_CHECK": 0,
    "WP_SPEED": 2.0,
    "WP_RADIUS": 2.0,
    "TURN_RADIUS": 0.9,
}

_ROV_ATTACH = TetherAttachment(0.0, 0.0, -0.1)  # top of the frame (scenario default auv_attach_ned)
_BOAT_ATTACH = TetherAttachment(0.0, 0.0, 0.15)  # under the hull (scenario default asv_attach_ned)

_ROV_ENDPOINTS = Endpoints(
    blueos=BLUEOS_GCS_URL,
    vehicle_host=BLUEOS_VEHICLE_HOST,
    sitl="tcp:127.0.0.1:5760",  # SITL instance 0
    dvl_host="192.168.2.95",  # Blue Robotics' static address for the A50 on a BlueROV2
)

PROFILES: Mapping[str, VehicleProfile] = MappingProxyType({
    "bluerov2": VehicleProfile(
        name="bluerov2",
        description="BlueROV2 (standard, vectored 6-thruster frame) on ArduSub, with a Water Linked DVL A50",
        role="auv",
        firmware=Firmware.ARDUSUB,
        mav_type=_mav.MAV_TYPE_SUBMARINE,
        frame="vectored",
        system_id=1,
        max_speed_m_s=0.5,
        max_accel_m_s2=0.3,
        min_turn_radius_m=0.0,  # holonomic in the horizontal plane
        max_vertical_speed_m_s=0.25,
        top_speed_m_s=1.5,  # vendor figure, about 3 knots (unverified in the stored corpus)
        radius_m=0.35,
        clearance_m=0.3,
        tether_attachment=_ROV_ATTACH,
        endpoints=_ROV_ENDPOINTS,
        shipped_parameters=MappingProxyType(
            {"SYSID_THISMAV": 1, "SYSID_MYGCS": GCS_SYSTEM_ID, "FRAME_CONFIG": 1, **_ARDUSUB_FAILSAFES, **_ARDUSUB_DVL}
        ),
    ),
    "bluerov2_heavy": VehicleProfile(
        name="bluerov2_heavy",
        description="BlueROV2 Heavy (8-thruster Vectored_6DOF frame) on ArduSub, with a Water Linked DVL A50",
        role="auv",
        firmware=Firmware.ARDUSUB,
        mav_type=_mav.MAV_TYPE_SUBMARINE,
        frame="vectored_6dof",
        system_id=1,
        # Same planning envelope as the standard frame: the extra thrusters buy attitude
        # control and station keeping, not a faster plan (the limits are a fraction of
        # either frame's top speed).
        max_speed_m_s=0.5,
        max_accel_m_s2=0.3,
        min_turn_radius_m=0.0,
        max_vertical_speed_m_s=0.25,
        top_speed_m_s=1.5,
        radius_m=0.35,
        clearance_m=0.3,
        tether_attachment=_ROV_ATTACH,
        endpoints=_ROV_ENDPOINTS,
        shipped_parameters=MappingProxyType(
            {"SYSID_THISMAV": 1, "SYSID_MYGCS": GCS_SYSTEM_ID, "FRAME_CONFIG": 2, **_ARDUSUB_FAILSAFES, **_ARDUSUB_DVL}
        ),
    ),
    "blueboat": VehicleProfile(
        name="blueboat",
        description="BlueBoat (1.2 m skid-steer catamaran) on ArduRover, boat frame",
        role="asv",
        firmware=Firmware.ARDUROVER,
        mav_type=_mav.MAV_TYPE_SURFACE_BOAT,
        frame="motorboat",
        system_id=2,  # must differ from the ROV's on a shared network
        max_speed_m_s=0.8,
        max_accel_m_s2=0.4,
        min_turn_radius_m=1.0,
        max_vertical_speed_m_s=0.0,
        top_speed_m_s=2.5,  # third-party figure (unverified)
        radius_m=0.6,
        clearance_m=0.3,
        tether_attachment=_BOAT_ATTACH,
        endpoints=Endpoints(
            blueos=BLUEOS_GCS_URL,
            vehicle_host=BLUEOS_VEHICLE_HOST,
            sitl="tcp:127.0.0.1:5770",  # SITL instance 1 (+10 on every port)
        ),
        shipped_parameters=MappingProxyType(
            {"SYSID_THISMAV": 2, "SYSID_MYGCS": GCS_SYSTEM_ID, **_ARDUROVER_BOAT}
        ),
    ),
})


class UnknownProfileError(KeyError):
    """A profile name that is not one of ``PROFILES``; the message lists the known names."""

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


def profile_names() -> list[str]:
    """The known profile names, sorted."""
    return sorted(PROFILES)


def get_profile(name: str) -> VehicleProfile:
    """The profile called ``name`` (case-insensitive; "-", " " and "_" are the same).

    Raises UnknownProfileError naming the known profiles.
    """
    key = re.sub(r"[\s\-]+", "_", str(name).strip().lower())
    try:
        return PROFILES[key]
    except KeyError:
        raise UnknownProfileError(
            f"unknown vehicle profile {name!r}; known profiles: {', '.join(profile_names())}"
        ) from None
