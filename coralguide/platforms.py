"""Which platform flies each role, and the planning limits each one brings by default.

The surface (ASV) role is flown by a BlueBoat (ArduRover, GPS) at sea, or, as in the seed
paper's tank trials (its Table II), by a BlueROV2 held at the surface (ArduSub on its DVL, no
GPS), "modified to move as an ASV, with nonholonomic motion constraints and limited to moving
on the surface of the water only". Either way the planner plans the surface vehicle as a
nonholonomic vehicle on the surface; only its limits differ. The underwater (AUV) role is
always a BlueROV2.

The limits here are the defaults a scenario's ``[asv]`` table starts from (speeds in m/s,
accelerations in m/s^2, distances in m); a scenario can set any of them, for the platform its
``vehicle`` names or in an ``[asv.<platform>]`` table of its own.
"""

from __future__ import annotations

BLUEBOAT = "blueboat"
BLUEROV2 = "bluerov2"
ASV_PLATFORMS = (BLUEBOAT, BLUEROV2)
DEFAULT_ASV_PLATFORM = BLUEBOAT

# What each platform's firmware is, for the run log and reports.
FIRMWARE = {BLUEBOAT: "ArduRover", BLUEROV2: "ArduSub"}

SURFACE_LIMITS: dict[str, dict[str, float]] = {
    # BlueBoat: a 1.2 m catamaran; planning speeds are kept well below its 2.5 m/s top speed.
    BLUEBOAT: {"max_speed_m_s": 0.8, "max_accel_m_s2": 0.4, "clearance_m": 0.3, "radius_m": 0.6, "min_turn_radius_m": 1.0},
    # BlueROV2 at the surface: its 0.46 x 0.58 m frame; it could turn on the spot, but flies
    # the surface role as the paper's did, nonholonomic, so it keeps a turning radius; slower
    # than below, as its vertical thrusters hold it down against its buoyancy meanwhile.
    BLUEROV2: {"max_speed_m_s": 0.4, "max_accel_m_s2": 0.25, "clearance_m": 0.25, "radius_m": 0.35, "min_turn_radius_m": 0.5},
}
UNDERWATER_LIMITS: dict[str, float] = {
    # BlueROV2: vectored, holonomic in the horizontal plane.
    "max_speed_m_s": 0.5, "max_accel_m_s2": 0.3, "clearance_m": 0.3, "radius_m": 0.35, "min_turn_radius_m": 0.0,
}


def check_asv_platform(name: object) -> str | None:
    """None if ``name`` is a surface platform, else why not (for an error message)."""
    if name in ASV_PLATFORMS:
        return None
    return f"must be one of {', '.join(repr(p) for p in ASV_PLATFORMS)}, got {name!r}"
