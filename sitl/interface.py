"""The contract between a simulated vehicle's MAVLink personality and its physics.

The personality (``sitl.mavlink``) plays the firmware's command layer: it decodes
MAVLink, keeps the mode, arming state, failsafes and parameters, and turns them into
a ``Demand`` each step. The physics side (``sitl.physics``) plays the firmware's
controllers plus the vehicle and the water: it turns the ``Demand`` into thrust,
integrates the dynamics (tether and current included) and produces ``Truth`` and
``SensorFrame`` readings, which the personality reports as telemetry.

Frames: positions NED metres from the scenario origin; velocities NED m/s; body axes
FRD (x forward, y right, z down); attitude roll, pitch, yaw in radians with yaw 0 =
north, positive clockwise seen from above.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

Vec3 = NDArray[np.float64]


class ControlKind(Enum):
    """What the onboard controller is asked to do (one per firmware behaviour)."""

    IDLE = "idle"  # disarmed or motors off: no thrust, the vehicle drifts
    MANUAL = "manual"  # pilot sticks straight to thrust (ArduSub MANUAL, Rover MANUAL)
    STABILIZE = "stabilize"  # sticks, attitude levelled (ArduSub STABILIZE / ACRO)
    DEPTH_HOLD = "depth_hold"  # sticks horizontally, hold depth_target_m (ArduSub ALT_HOLD)
    HOLD_POSITION = "hold_position"  # hold the position captured at entry (POSHOLD, Rover LOITER, GUIDED idle)
    STOP = "stop"  # Rover HOLD: motors stop, a boat drifts
    POSITION = "position"  # go to target_position_ned and stay (GUIDED position-only, WP)
    VELOCITY = "velocity"  # follow target_velocity_ned (GUIDED velocity-only)
    POSVEL = "posvel"  # track a moving target: position with velocity feed-forward
    SURFACE = "surface"  # ArduSub SURFACE: climb to the surface at pilot climb rate


@dataclass
class Demand:
    """What the personality asks of the controller this step.

    ``manual`` holds normalised pilot inputs (forward, lateral, vertical, yaw) in
    -1..1, vertical positive down as in NED (MANUAL_CONTROL z 0..1000 maps 500 -> 0).
    ``speed_limit_m_s`` caps the horizontal speed the controller may command (WPNAV /
    WP_SPEED); None means the vehicle profile's default. ``target_seq`` counts the
    position targets received: ArduSub starts a new waypoint leg from rest for each
    position-only target, even a repeated one (so re-sending it fast makes it crawl).
    """

    kind: ControlKind = ControlKind.IDLE
    armed: bool = False
    target_position_ned: Vec3 | None = None
    target_velocity_ned: Vec3 | None = None
    target_yaw_rad: float | None = None
    target_yaw_rate_rad_s: float | None = None
    depth_target_m: float | None = None
    manual: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    speed_limit_m_s: float | None = None
    target_seq: int = 0

    def __copy__(self) -> Demand:
        """A shallow copy: the same fields, without ``copy.copy``'s generic reduce path
        (a demand is copied twice per control step)."""
        out = type(self).__new__(type(self))
        out.__dict__.update(self.__dict__)
        return out


@dataclass
class Truth:
    """Ground truth of one vehicle (what SIM_STATE reports)."""

    time_s: float
    position_ned: Vec3
    velocity_ned: Vec3
    attitude_rpy_rad: Vec3
    angular_rate_frd_rad_s: Vec3
    accel_ned_m_s2: Vec3


@dataclass
class GpsFix:
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL
    velocity_ned: Vec3
    fix_type: int  # MAVLink GPS_FIX_TYPE: 0 none, 1 no fix, 3 3D
    satellites: int
    eph_m: float
    epv_m: float


@dataclass
class DvlReading:
    """Bottom-track velocity in the DVL frame (x forward, y right, z down)."""

    velocity_frd: Vec3
    altitude_m: float
    valid: bool  # bottom lock
    fom_m_s: float  # figure of merit (velocity standard deviation estimate)


@dataclass
class SensorFrame:
    """Noisy sensor readings of one vehicle at ``time_s``; None where it has no such sensor
    (or, for GPS, when the antenna is under water)."""

    time_s: float
    accel_frd_m_s2: Vec3  # specific force, as an accelerometer reads it
    gyro_frd_rad_s: Vec3
    mag_frd_gauss: Vec3
    pressure_pa: float  # absolute, water + atmosphere
    temperature_c: float
    battery_voltage_v: float
    battery_current_a: float
    battery_remaining_pct: int
    gps: GpsFix | None = None
    dvl: DvlReading | None = None


class SimVehicle(Protocol):
    """One simulated vehicle as the personality sees it."""

    name: str  # "asv" or "auv"

    def set_demand(self, demand: Demand) -> None:
        """Replace the controller's demand; takes effect from the next physics step."""
        ...

    def truth(self) -> Truth:
        ...

    def sensors(self) -> SensorFrame:
        ...


@dataclass
class SimEvent:
    """Something the world reports: a collision, a tether snag, a taut tether."""

    time_s: float
    vehicle: str  # "asv", "auv" or "tether"
    kind: str  # "collision", "seabed", "tether_taut", "tether_snag", ...
    text: str  # short, fits a STATUSTEXT (50 characters)


@dataclass
class TetherStatus:
    """Shape and state of the tether at one instant."""

    points_ned: NDArray[np.float64]  # (N, 3) lumped points, ASV end first
    chord_m: float
    length_m: float
    tension_n: float  # at the ASV end; 0 when slack enough to carry only its weight
    taut: bool
    snagged: bool  # some point inside or on an obstacle
    min_clearance_m: float


@dataclass
class SimCounters:
    collisions: int = 0
    seabed_contacts: int = 0
    tether_snags: int = 0
    events: list[SimEvent] = field(default_factory=list)
