"""The plan frame and each vehicle's EKF frame, and the map between them (done once, here).

The plan frame is NED metres from the plan's geodetic origin. No vehicle's EKF frame is
that frame: the boat's EKF origin is where it got its first GPS fix; the ROV's local
position starts where its EKF started dead-reckoning, and its origin only names that
point. ``FrameMap`` is the value object that turns a vehicle's LOCAL_NED into plan NED
and back: both are NED with the same axes, so it is a translation,
``plan = local + offset_ned``. It is built from the two geodetic origins (pymap3d for
north/east; down is the altitude difference, as ArduPilot's flat-earth Location
arithmetic does) and then, for a vehicle without an absolute position (the ROV), corrected
by **registration**: "the vehicle is at this plan position now".

Velocities need no mapping (same axes); yaw needs none either.

Geodesy: this module is hardware's one place for it (pymap3d), with a point of the same fields and the
same vehicle convention as ``coralguide/geodesy.py``, the rest of the project's. Hardware
imports nothing of ours and the planning core no other room, so no module serves both
(docs/architecture.md, "Frames"); the functions here take any point with ``lat_deg``,
``lon_deg`` and ``alt_m`` (``GeodeticLike``), so the plan's origin as the rest of the project holds it
(``coralguide.geodesy.GeoPoint``) is handed in as it is. ``tests/hardware/test_frames.py``
holds the two modules to the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
import pymap3d


class GeodeticLike(Protocol):
    """A geodetic point as hardware reads it: latitude, longitude [deg], altitude [m above mean sea level]."""

    @property
    def lat_deg(self) -> float: ...
    @property
    def lon_deg(self) -> float: ...
    @property
    def alt_m(self) -> float: ...


@dataclass(frozen=True)
class GeoPoint:
    """A geodetic point hardware decodes from MAVLink: latitude and longitude in degrees, altitude
    in metres above mean sea level (``coralguide.geodesy.GeoPoint``'s fields)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    @classmethod
    def from_e7(cls, lat_e7: int, lon_e7: int, alt_mm: int) -> "GeoPoint":
        """From MAVLink's integer fields (1e7 degrees, millimetres)."""
        return cls(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3)


def geodetic_to_plan(point: GeodeticLike, plan_origin: GeodeticLike) -> np.ndarray:
    """Plan-frame NED [m] of a geodetic point (down = plan origin altitude - altitude)."""
    north, east, _ = pymap3d.geodetic2ned(point.lat_deg, point.lon_deg, plan_origin.alt_m, plan_origin.lat_deg, plan_origin.lon_deg, plan_origin.alt_m)
    return np.array([float(north), float(east), plan_origin.alt_m - point.alt_m])


def plan_to_geodetic(plan_ned: Sequence[float], plan_origin: GeodeticLike) -> GeoPoint:
    """The geodetic point of plan-frame NED ``plan_ned`` [m]."""
    lat, lon, _ = pymap3d.ned2geodetic(float(plan_ned[0]), float(plan_ned[1]), 0.0, plan_origin.lat_deg, plan_origin.lon_deg, plan_origin.alt_m)
    return GeoPoint(float(lat), float(lon), plan_origin.alt_m - float(plan_ned[2]))


@dataclass(frozen=True)
class FrameMap:
    """``plan_ned = vehicle_local_ned + offset_ned``; ``how`` says where the offset came from."""

    offset_ned: tuple[float, float, float]
    how: str = "identity"

    @classmethod
    def identity(cls) -> "FrameMap":
        return cls((0.0, 0.0, 0.0), "identity")

    @classmethod
    def from_origins(cls, vehicle_origin: GeodeticLike, plan_origin: GeodeticLike) -> "FrameMap":
        """The map given the vehicle's EKF origin (GPS_GLOBAL_ORIGIN) and the plan's origin."""
        offset = geodetic_to_plan(vehicle_origin, plan_origin)
        return cls((float(offset[0]), float(offset[1]), float(offset[2])), "origin")

    def to_plan(self, local_ned: Sequence[float]) -> np.ndarray:
        """Plan NED of a vehicle LOCAL_NED position."""
        return np.asarray(local_ned, dtype=float) + np.asarray(self.offset_ned)

    def to_vehicle(self, plan_ned: Sequence[float]) -> np.ndarray:
        """Vehicle LOCAL_NED of a plan NED position."""
        return np.asarray(plan_ned, dtype=float) - np.asarray(self.offset_ned)

    def registered(self, local_now_ned: Sequence[float], plan_now_ned: Sequence[float], *, axes: str = "ne") -> "FrameMap":
        """This map corrected so that ``local_now_ned`` maps to ``plan_now_ned`` on ``axes``
        (any of "n", "e", "d"; the others keep their offset). The ROV's registration uses
        "ne": its depth is absolute (pressure), its horizontal position is not."""
        local = np.asarray(local_now_ned, dtype=float)
        plan = np.asarray(plan_now_ned, dtype=float)
        offset = list(self.offset_ned)
        for i, axis in enumerate("ned"):
            if axis in axes:
                offset[i] = float(plan[i] - local[i])
        return FrameMap((offset[0], offset[1], offset[2]), "registration")

    def shift_m(self, other: "FrameMap") -> float:
        """How far apart the two maps put the same point [m] (a registration's correction)."""
        return float(np.linalg.norm(np.asarray(self.offset_ned) - np.asarray(other.offset_ned)))
