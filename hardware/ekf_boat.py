"""The boat's EKF (filterpy): GPS in the plan frame, heading, course and speed over ground.

State, plan frame (NED metres from the plan's origin; the boat stays at down 0), ``x`` shape
(6, 1)::

    [north_m, east_m, v_north_m_s, v_east_m_s, yaw_rad, yaw_rate_rad_s]

Process: constant velocity driven by white acceleration, constant yaw rate driven by white
yaw acceleration (the boat crabs in wind and current, so heading and course are separate).

Measurements (gated, see ``hardware.ekf_core``):

- ``update_gps``: latitude/longitude mapped to the plan frame (``hardware.frames``, WGS84)
  about the plan's origin (not the boat's EKF origin, which is wherever its first fix was),
  with ``eph_m`` as the horizontal 1-sigma; GPS velocity (NED) as a separate update.
- ``update_heading``: the compass/AHRS yaw.
- ``update_course_speed``: course and speed over ground (GPS_RAW_INT cog/vel, VFR_HUD),
  turned into a velocity measurement whose cross-track std is ``speed * course_std`` (never
  below ``speed_std_m_s``), so a course at walking pace is not trusted like one at cruise.

Before the first accepted GPS fix the position is the origin with std
``unknown_position_std_m`` and ``has_fix`` is False. Not thread-safe: call from one thread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from hardware.ekf_core import GatedEkf, constant_velocity_model
from hardware.frames import GeodeticLike, GeoPoint, geodetic_to_plan

N, E, VN, VE, YAW, YAW_RATE = range(6)
DIM_X = 6


@dataclass(frozen=True)
class BoatEkfConfig:
    """Noise and gating of the boat's EKF (standard deviations unless a name says psd).

    ``accel_psd_m2_s3``: white-acceleration spectral density ((m/s^2)^2/Hz) of the hull in
    waves; ``gps_min_std_m``: floor under the reported eph (receivers are optimistic).
    """

    accel_psd_m2_s3: float = 0.02
    yaw_accel_psd_rad2_s3: float = 0.02
    gps_min_std_m: float = 0.3
    gps_velocity_std_m_s: float = 0.1
    heading_std_rad: float = 0.05
    speed_std_m_s: float = 0.1
    course_std_rad: float = 0.1
    unknown_position_std_m: float = 1.0e3
    initial_velocity_std_m_s: float = 1.0
    initial_yaw_std_rad: float = math.pi
    initial_yaw_rate_std_rad_s: float = 0.3
    gate_probability: float = 0.999
    max_lag_s: float = 0.25
    reset_after_rejections: int = 5


class BoatEkf(GatedEkf):
    """Plan-frame position, velocity and heading of the boat.

    Args:
        config: noise and gating.
        origin: the plan's origin (any point with ``lat_deg``, ``lon_deg``, ``alt_m``).
        time_s: the vehicle's clock at start, or None to start at the first measurement.

    Attributes (beside those of ``GatedEkf``):
        position_ned: (3,) m, down 0; velocity_ned: (3,) m/s, down 0; yaw_rad, yaw_rate_rad_s;
        covariance: (6, 6); position_std_m: (3,) (down 0); velocity_std_m_s: (3,);
        has_fix: an accepted GPS fix has placed the boat.
    """

    def __init__(self, config: BoatEkfConfig, origin: GeodeticLike, time_s: float | None = None) -> None:
        c = config
        lat, lon, alt = float(origin.lat_deg), float(origin.lon_deg), float(origin.alt_m)
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and math.isfinite(alt)):
            raise ValueError(f"origin must be a point with |lat_deg| <= 90, |lon_deg| <= 180 and a finite alt_m, got {(lat, lon, alt)}")
        self.origin = GeoPoint(lat, lon, alt)
        P0 = np.diag([c.unknown_position_std_m**2] * 2 + [c.initial_velocity_std_m_s**2] * 2
                     + [c.initial_yaw_std_rad**2, c.initial_yaw_rate_std_rad_s**2])
        super().__init__(np.zeros(DIM_X), P0, time_s, gate_probability=c.gate_probability, max_lag_s=c.max_lag_s,
                         reset_after_rejections=c.reset_after_rejections, angle_states=(YAW,))
        self.config = c

    # ------------------------------------------------------------------ estimates

    @property
    def has_fix(self) -> bool:
        return self.accepted.get("gps", 0) > 0

    @property
    def position_ned(self) -> np.ndarray:
        return np.array([self.kf.x[N, 0], self.kf.x[E, 0], 0.0])

    @property
    def velocity_ned(self) -> np.ndarray:
        return np.array([self.kf.x[VN, 0], self.kf.x[VE, 0], 0.0])

    @property
    def yaw_rad(self) -> float:
        return float(self.kf.x[YAW, 0])

    @property
    def yaw_rate_rad_s(self) -> float:
        return float(self.kf.x[YAW_RATE, 0])

    @property
    def position_std_m(self) -> np.ndarray:
        d = np.diag(self.kf.P)
        return np.array([math.sqrt(d[N]), math.sqrt(d[E]), 0.0])

    @property
    def velocity_std_m_s(self) -> np.ndarray:
        d = np.diag(self.kf.P)
        return np.array([math.sqrt(d[VN]), math.sqrt(d[VE]), 0.0])

    def to_plan_ned(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north_m, east_m) of a geodetic point in the plan frame (``hardware.frames``, WGS84)."""
        north_m, east_m, _ = geodetic_to_plan(GeoPoint(float(lat_deg), float(lon_deg), self.origin.alt_m), self.origin)
        return float(north_m), float(east_m)

    # ------------------------------------------------------------------ model

    def _process(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        F = np.eye(DIM_X)
        Q = np.zeros((DIM_X, DIM_X))
        f, q = constant_velocity_model(dt_s, (c.accel_psd_m2_s3, c.accel_psd_m2_s3))
        F[:4, :4], Q[:4, :4] = f, q
        f, q = constant_velocity_model(dt_s, (c.yaw_accel_psd_rad2_s3,))
        F[YAW:, YAW:], Q[YAW:, YAW:] = f, q
        return F, Q

    # ------------------------------------------------------------------ measurements

    def update_gps(self, t_s: float, lat_deg: float, lon_deg: float, eph_m: float,
                   velocity_ned: Sequence[float] | None = None) -> bool:
        """A GPS fix (degrees) with its horizontal 1-sigma ``eph_m`` (m), and optionally the
        receiver's velocity (3,) NED m/s (down ignored). Returns whether the position was used;
        the velocity is gated on its own (kind "gps_velocity")."""
        if not (math.isfinite(float(lat_deg)) and math.isfinite(float(lon_deg)) and abs(float(lat_deg)) <= 90.0):
            self._count(self.ignored, "gps_invalid")
            return False
        north_m, east_m = self.to_plan_ned(lat_deg, lon_deg)
        eph = float(eph_m) if math.isfinite(float(eph_m)) and float(eph_m) > 0 else self.config.gps_min_std_m
        std = max(eph, self.config.gps_min_std_m)
        H = np.zeros((2, DIM_X))
        H[0, N] = H[1, E] = 1.0
        used = self._measure("gps", t_s, np.array([north_m, east_m]), H, np.eye(2) * std**2)
        if velocity_ned is not None:
            v = np.asarray(velocity_ned, dtype=float).reshape(-1)[:2]
            Hv = np.zeros((2, DIM_X))
            Hv[0, VN] = Hv[1, VE] = 1.0
            self._measure("gps_velocity", t_s, v, Hv, np.eye(2) * self.config.gps_velocity_std_m_s**2)
        return used

    def update_heading(self, t_s: float, yaw_rad: float) -> bool:
        """Heading (rad, 0 north, clockwise positive) from the compass/AHRS."""
        H = np.zeros((1, DIM_X))
        H[0, YAW] = 1.0
        return self._measure("heading", t_s, np.array([yaw_rad]), H,
                             np.array([[self.config.heading_std_rad**2]]), angle_rows=(0,))

    def update_course_speed(self, t_s: float, course_rad: float, speed_m_s: float) -> bool:
        """Course over ground (rad, 0 north, clockwise) and speed over ground (m/s >= 0)."""
        c = self.config
        course, speed = float(course_rad), float(speed_m_s)
        if not (math.isfinite(course) and math.isfinite(speed)) or speed < 0.0:
            self._count(self.ignored, "course_speed_invalid")
            return False
        along = np.array([math.cos(course), math.sin(course)])
        across = np.array([-along[1], along[0]])
        cross_std = max(speed * c.course_std_rad, c.speed_std_m_s)
        R = np.outer(along, along) * c.speed_std_m_s**2 + np.outer(across, across) * cross_std**2
        H = np.zeros((2, DIM_X))
        H[0, VN] = H[1, VE] = 1.0
        return self._measure("course_speed", t_s, speed * along, H, R)
