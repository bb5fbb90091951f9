"""The project's geodetic point and the one place where plan-frame NED meets latitude/longitude.

``GeoPoint`` is the geodetic point of the scenario's and the plan's origin, of the simulator's
fixes, homes and EKF origins and of the analysis's tracks. The plan frame is NED metres from
the plan's origin (docs/architecture.md, "Frames"). pymap3d (WGS84) is called here only, in two
conventions that the callers need:

- **a vehicle's** (``geodetic_to_plan``, ``plan_to_geodetic``): north/east on the WGS84
  tangent plane at the origin's height, down the altitude difference, as ArduPilot's
  flat-earth ``Location`` arithmetic does;
- **the exact tangent plane** (``geodetic_to_plan_exact``, ``plan_to_geodetic_exact``,
  arrays): pymap3d's NED, whose down includes the earth's curvature (0.8 mm at 100 m from the
  origin), for the run logs' tracks and the exports.

Why ``hardware/frames.py`` keeps a geodetic point and conversion of its own: every room may
import the planning core except ``hardware/``, which imports nothing of ours (the MAVLink layer
stands alone), and the planning core imports no other room. No module can be seen from both
sides of that wall, so there are exactly two: this one for ``coralguide/``, ``sitl/``, ``logs/``
and ``mission/``, and ``hardware/frames.py`` for ``hardware/``, which accepts this ``GeoPoint``
as it is (it reads ``lat_deg``, ``lon_deg``, ``alt_m``). ``tests/hardware/test_frames.py``
holds the two to the same numbers.

pymap3d is imported at the first conversion, not with this module: the plan and scenario
files' readers hold a ``GeoPoint`` and most of their users never convert (75 ms saved).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class GeoPoint:
    """A geodetic point: latitude and longitude in degrees (WGS84), altitude in metres above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    @classmethod
    def from_e7(cls, lat_e7: int, lon_e7: int, alt_mm: int) -> "GeoPoint":
        """From MAVLink's integer fields (1e7 degrees, millimetres)."""
        return cls(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3)

    def as_dict(self) -> dict[str, float]:
        """``{"lat_deg", "lon_deg", "alt_m"}``: the plan and scenario files' ``origin``."""
        return {"lat_deg": self.lat_deg, "lon_deg": self.lon_deg, "alt_m": self.alt_m}


def geodetic_to_plan(point: GeoPoint, origin: GeoPoint) -> np.ndarray:
    """(3,) plan-frame NED [m] of ``point`` (a vehicle's convention: down = origin altitude - altitude)."""
    import pymap3d

    north, east, _ = pymap3d.geodetic2ned(point.lat_deg, point.lon_deg, origin.alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.array([float(north), float(east), origin.alt_m - point.alt_m])


def plan_to_geodetic(plan_ned: Sequence[float], origin: GeoPoint) -> GeoPoint:
    """The geodetic point of plan-frame NED ``plan_ned`` [m] (a vehicle's convention)."""
    import pymap3d

    lat, lon, _ = pymap3d.ned2geodetic(float(plan_ned[0]), float(plan_ned[1]), 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return GeoPoint(float(lat), float(lon), origin.alt_m - float(plan_ned[2]))


def geodetic_to_plan_exact(lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray, origin: GeoPoint) -> np.ndarray:
    """(N, 3) plan-frame NED [m] of N geodetic points on the exact tangent plane (pymap3d's NED)."""
    import pymap3d

    lat = np.atleast_1d(np.asarray(lat_deg, float))
    if lat.size == 0:
        return np.zeros((0, 3))
    n, e, d = pymap3d.geodetic2ned(lat, np.atleast_1d(np.asarray(lon_deg, float)), np.atleast_1d(np.asarray(alt_m, float)),
                                   origin.lat_deg, origin.lon_deg, origin.alt_m)  # fmt: skip
    return np.column_stack([n, e, d])


def plan_to_geodetic_exact(plan_ned: np.ndarray, origin: GeoPoint) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lat_deg, lon_deg, alt_m), each (N,), of (N, 3) plan-frame NED [m] on the exact tangent plane."""
    import pymap3d

    ned = np.asarray(plan_ned, dtype=float).reshape(-1, 3)
    lat, lon, alt = pymap3d.ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)
