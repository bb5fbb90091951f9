"""What the simulated vehicle's EKF knows: its origin, home, and whether it has a position.

The simulator does not run an EKF: positions it reports are the physics' truth seen
through the EKF frame (``frames.EkfFrame``), plus the error of the estimator model
(``estimator``) when one is configured. This module keeps the bookkeeping that decides
*whether* the vehicle may report or use a position, as ArduPilot's AHRS does: the
origin (set once per boot, by GPS or SET_GPS_GLOBAL_ORIGIN), home, the aiding state of
the horizontal source (``AidingMonitor``), and the EKF_STATUS_REPORT flags and
innovation test ratios.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from coralguide.geodesy import GeoPoint
from sitl.interface import Vec3
from sitl.mavlink.frames import EkfFrame, SimFrame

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


# Innovation test ratio (EKF_STATUS_REPORT variances) of a source being fused normally.
AIDED_TEST_RATIO = 0.05


class Aiding(Enum):
    """How the EKF is aided horizontally (EKF3's PV_AidingMode, as far as MAVLink shows it)."""

    NONE = "none"  # not yet, or stopped: constant-position mode
    AIDING = "aiding"  # fusing the source
    COASTING = "coasting"  # the source is lost; dead reckoning for up to dead_reckon_s


@dataclass
class AidingMonitor:
    """When the EKF starts, keeps and stops using its horizontal source.

    The source (DVL or GPS) must be fresh for ``start_delay_s`` (``reacquire_s`` after
    it has been used once) before the EKF uses it; once lost, the EKF dead-reckons for
    ``dead_reckon_s``, then stops aiding.
    """

    start_delay_s: float
    dead_reckon_s: float
    reacquire_s: float
    state: Aiding = Aiding.NONE
    ever_aided: bool = False
    fresh_since_s: float | None = None
    lost_since_s: float | None = None

    def update(self, now_s: float, fresh: bool, allowed: bool) -> Aiding | None:
        """Advance to ``now_s`` with the source ``fresh`` or not; the new state if it changed
        to AIDING (from NONE) or NONE, else None. ``allowed``: the EKF may fuse (aligned)."""
        if fresh and allowed:
            if self.fresh_since_s is None:
                self.fresh_since_s = now_s
        else:
            self.fresh_since_s = None
        if self.state is Aiding.NONE:
            delay = self.reacquire_s if self.ever_aided else self.start_delay_s
            if self.fresh_since_s is not None and now_s - self.fresh_since_s >= delay:
                self.state, self.ever_aided, self.lost_since_s = Aiding.AIDING, True, None
                return Aiding.AIDING
            return None
        if fresh:
            self.state, self.lost_since_s = Aiding.AIDING, None
            return None
        if self.lost_since_s is None:
            self.state, self.lost_since_s = Aiding.COASTING, now_s
        if now_s - self.lost_since_s > self.dead_reckon_s:
            self.state = Aiding.NONE
            return Aiding.NONE
        return None

    def lost_for_s(self, now_s: float) -> float:
        """Seconds since the source was lost while aiding (0 when aiding or not aiding)."""
        if self.state is not Aiding.COASTING or self.lost_since_s is None:
            return 0.0
        return max(0.0, now_s - self.lost_since_s)

    def test_ratio(self, now_s: float) -> float:
        """The velocity/position innovation test ratio the EKF would report now.

        Small while the source is fused; growing towards 1 while dead-reckoning (the
        source's first innovations would fail their gates); 0 once aiding stopped, as
        EKF3 resets its ratios when it enters constant-position mode.
        """
        if self.state is Aiding.AIDING:
            return AIDED_TEST_RATIO
        if self.state is Aiding.COASTING:
            return AIDED_TEST_RATIO + (1.0 - AIDED_TEST_RATIO) * self.lost_for_s(now_s) / max(self.dead_reckon_s, 1e-3)
        return 0.0


@dataclass
class Navigation:
    """Origin, home and the position-estimate state of one vehicle."""

    sim: SimFrame
    ekf: EkfFrame | None = None
    home: GeoPoint | None = None
    started: bool = False  # EKF3 running (after the boot delay)
    aligned: bool = True  # tilt and yaw aligned: attitude known
    aiding: AidingMonitor = field(default_factory=lambda: AidingMonitor(0.0, 10.0, 0.0))

    @property
    def horizontal_ok(self) -> bool:
        """The EKF has a horizontal position/velocity source (fused now or dead-reckoning)."""
        return self.aiding.state is not Aiding.NONE

    @property
    def origin(self) -> GeoPoint | None:
        """The EKF origin, None until set."""
        return self.ekf.origin if self.ekf is not None else None

    def set_origin(self, origin: GeoPoint) -> bool:
        """Set the EKF origin once per boot; False if already set."""
        if self.ekf is not None:
            return False
        self.ekf = EkfFrame(self.sim, origin)
        return True

    def position_ok(self) -> bool:
        """ArduPilot's position_ok(): an absolute horizontal position is available."""
        return self.started and self.ekf is not None and self.horizontal_ok

    def location(self, position_ned: Vec3) -> GeoPoint | None:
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
        if not self.aligned:
            return EKF_VELOCITY_VERT | (EKF_POS_VERT_ABS if vertical_ok else 0) | EKF_CONST_POS_MODE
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
