"""What the simulated vehicle's EKF knows: its origin, home, and whether it has a position.

The simulator does not run an EKF: positions it reports are the physics' truth seen
through the EKF frame (``frames.EkfFrame``). This module keeps the bookkeeping that
decides *whether* the vehicle may report or use a position, as ArduPilot's AHRS does:
the origin (set once per boot, by GPS or SET_GPS_GLOBAL_ORIGIN), home, and the
EKF_STATUS_REPORT flags.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.interface import Vec3
from sitl.mavlink.frames import EkfFrame, Geodetic, SimFrame

# EKF_STATUS_FLAGS (ardupilotmega.xml)
EKF_ATTITUDE = 1
EKF_VELOCITY_HORIZ = 2
EKF_VELOCITY_VERT = 4
EKF_POS_HORIZ_REL = 8
EKF_POS_HORIZ_ABS = 16
EKF_POS_VERT_ABS = 32
EKF_POS_VERT_AGL = 64
EKF_CONST_POS_MODE = 128
EKF_PRED_POS_HORIZ_REL = 256
EKF_PRED_POS_HORIZ_ABS = 512
EKF_UNINITIALIZED = 1024

# Farthest a home or waypoint may be from the origin (EKF_ORIGIN_MAX_DIST_M in ArduSub/config.h).
ORIGIN_MAX_DISTANCE_M = 50_000.0


@dataclass
class Navigation:
    """Origin, home and the position-estimate state of one vehicle."""

    sim: SimFrame
    ekf: EkfFrame | None = None
    home: Geodetic | None = None
    horizontal_ok: bool = False  # the EKF fuses a horizontal position/velocity source now
    started: bool = False  # EKF3 running (after the boot delay)

    @property
    def origin(self) -> Geodetic | None:
        """The EKF origin, None until set."""
        return self.ekf.origin if self.ekf is not None else None

    def set_origin(self, origin: Geodetic) -> bool:
        """Set the EKF origin once per boot; False if already set."""
        if self.ekf is not None:
            return False
        self.ekf = EkfFrame(self.sim, origin)
        return True

    def position_ok(self) -> bool:
        """ArduPilot's position_ok(): an absolute horizontal position is available."""
        return self.started and self.ekf is not None and self.horizontal_ok

    def location(self, position_ned: Vec3) -> Geodetic | None:
        """Where the EKF says a simulator-frame position is; None without an origin."""
        if self.ekf is None:
            return None
        return self.ekf.sim_to_geodetic(position_ned)

    def local_ned(self, position_ned: Vec3) -> Vec3 | None:
        """EKF-frame NED (LOCAL_POSITION_NED) of a simulator-frame position; None without an origin."""
        if self.ekf is None:
            return None
        return self.ekf.from_sim(position_ned)

    def status_flags(self, *, vertical_ok: bool) -> int:
        """EKF_STATUS_REPORT flags for the current state."""
        if not self.started:
            return EKF_UNINITIALIZED
        flags = EKF_ATTITUDE | EKF_VELOCITY_VERT
        if vertical_ok:
            flags |= EKF_POS_VERT_ABS
        if self.horizontal_ok:
            flags |= EKF_VELOCITY_HORIZ | EKF_POS_HORIZ_REL | EKF_PRED_POS_HORIZ_REL
            if self.ekf is not None:
                flags |= EKF_POS_HORIZ_ABS | EKF_PRED_POS_HORIZ_ABS
        else:
            flags |= EKF_CONST_POS_MODE
        return flags
