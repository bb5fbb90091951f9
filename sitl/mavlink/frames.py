"""Geodetic <-> local NED conversions between the simulator frame and the vehicle's EKF frame.

The simulator frame is NED metres from the scenario origin (``sitl.interface``). The
vehicle reports LOCAL_POSITION_NED and reads LOCAL_NED targets relative to its EKF
origin, which may be elsewhere. North/east use the WGS84 scale at the origin (``coralguide.geodesy``);
down is the altitude difference, as ArduPilot's Location arithmetic does (no
earth-curvature drop).
"""

from __future__ import annotations

import math

import numpy as np

from coralguide.geodesy import GeoPoint, plan_to_geodetic
from sitl.interface import Vec3


def valid_lat_lon(lat_deg: float, lon_deg: float) -> bool:
    """True for finite latitude within +-90 and longitude within +-180 degrees."""
    return math.isfinite(lat_deg) and math.isfinite(lon_deg) and abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0


class SimFrame:
    """Converts between geodetic points and NED metres from the simulator's origin.

    The scale (degrees per metre north and east) is taken once from the WGS84 conversion
    at the origin (``coralguide.geodesy.plan_to_geodetic``), then applied linearly, like the flat-earth arithmetic of
    ArduPilot's Location class. Against pymap3d's exact tangent-plane NED it differs by
    5 mm at 200 m, 3 cm at 500 m and 14 cm at 1 km from the origin; it costs a fraction
    of the exact conversion, which telemetry would call many times per simulated second.
    """

    _PROBE_M = 100.0

    def __init__(self, origin: GeoPoint) -> None:
        self.origin = origin
        north = plan_to_geodetic((self._PROBE_M, 0.0, 0.0), origin)
        east = plan_to_geodetic((0.0, self._PROBE_M, 0.0), origin)
        self._deg_per_m_north = (north.lat_deg - origin.lat_deg) / self._PROBE_M
        self._deg_per_m_east = (east.lon_deg - origin.lon_deg) / self._PROBE_M

    def to_geodetic(self, ned: Vec3) -> GeoPoint:
        """Geodetic point of simulator NED ``ned``."""
        lat = self.origin.lat_deg + float(ned[0]) * self._deg_per_m_north
        lon = self.origin.lon_deg + float(ned[1]) * self._deg_per_m_east
        return GeoPoint(lat, lon, self.origin.alt_m - float(ned[2]))

    def to_ned(self, point: GeoPoint) -> Vec3:
        """Simulator NED of ``point``."""
        north = (point.lat_deg - self.origin.lat_deg) / self._deg_per_m_north
        east = (point.lon_deg - self.origin.lon_deg) / self._deg_per_m_east
        return np.array([north, east, self.origin.alt_m - point.alt_m])


class EkfFrame:
    """The vehicle's EKF frame: NED metres from its EKF origin.

    Horizontally a constant shift of the simulator frame. Vertically the EKF keeps the
    datum it booted with (the pressure/GPS height at the simulator origin), so down is
    the simulator's down and altitudes are reported as ``origin.alt_m - down``.
    """

    def __init__(self, sim: SimFrame, ekf_origin: GeoPoint) -> None:
        self.origin = ekf_origin
        self._sim = sim
        north_m, east_m, _ = sim.to_ned(ekf_origin)
        self._sim_from_ekf = np.array([north_m, east_m, 0.0])

    def from_sim(self, sim_ned: Vec3) -> Vec3:
        """EKF-frame NED of a simulator-frame point."""
        return np.asarray(sim_ned, dtype=float) - self._sim_from_ekf

    def to_sim(self, ekf_ned: Vec3) -> Vec3:
        """Simulator-frame NED of an EKF-frame point."""
        return np.asarray(ekf_ned, dtype=float) + self._sim_from_ekf

    def geodetic_to_sim(self, point: GeoPoint) -> Vec3:
        """Simulator-frame NED of a geodetic point (down from the EKF's altitude datum)."""
        north_m, east_m, _ = self._sim.to_ned(point)
        return np.array([north_m, east_m, self.origin.alt_m - point.alt_m])

    def sim_to_geodetic(self, sim_ned: Vec3) -> GeoPoint:
        """Geodetic point the EKF reports for a simulator-frame position."""
        horizontal = self._sim.to_geodetic(sim_ned)
        return GeoPoint(horizontal.lat_deg, horizontal.lon_deg, self.origin.alt_m - float(sim_ned[2]))
