"""Synthetic plan dicts that obey the plan-file contract (format coralguide-plan, v1).

Built from closed-form paths so tests do not depend on the planner: the ASV runs on
the surface along a straight line or a quarter circle with a smooth time law, the AUV
follows at a fixed horizontal offset while descending, well inside the tether length.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

ORIGIN = {"lat_deg": 56.55, "lon_deg": 2.25, "alt_m": 0.0}
TETHER_LENGTH_M = 9.0
ASV_ATTACH = [0.0, 0.0, 0.15]
AUV_ATTACH = [0.0, 0.0, -0.10]
AUV_OFFSET_NE = np.array([0.8, -0.6])

SAMPLE_OBSTACLES: list[dict[str, Any]] = [
    {"type": "box", "min": [2.0, -7.0, 6.0], "max": [4.0, -5.0, 10.5]},
    {"type": "cylinder", "center": [-4.0, 5.0], "radius": 1.0, "down": [-2.0, 10.5]},
    {"type": "sphere", "center": [5.0, 6.0, 5.0], "radius": 1.0},
]


def _smoothstep(tau: np.ndarray) -> np.ndarray:
    return 3.0 * tau**2 - 2.0 * tau**3


def _asv_track(shape: str, s: np.ndarray) -> np.ndarray:
    """Surface positions for path parameter s in [0, 1]."""
    if shape == "straight":
        start, goal = np.array([-6.0, -3.0]), np.array([6.0, 2.0])
        ne = start + s[:, None] * (goal - start)
    elif shape == "curved":
        # Quarter circle of radius 7 m centred at (-6, 5): from (-6, -2) to (1, 5).
        phi = s * 0.5 * math.pi
        ne = np.stack([-6.0 + 7.0 * np.sin(phi), 5.0 - 7.0 * np.cos(phi)], axis=1)
    else:
        raise ValueError(f"unknown shape {shape!r}")
    return np.column_stack([ne, np.zeros(len(s))])


def _yaw_from_velocity(vel: np.ndarray, initial_rad: float) -> np.ndarray:
    """Heading of the horizontal velocity (0 north, clockwise); held while stationary."""
    yaw = np.empty(len(vel))
    last = initial_rad
    for i, (vn, ve, _) in enumerate(vel):
        if math.hypot(vn, ve) > 1e-6:
            last = math.atan2(ve, vn)
        yaw[i] = last
    return yaw


def _path_length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def make_plan(
    shape: str = "straight",
    *,
    duration_s: float = 30.0,
    hold_s: float = 0.0,
    dt_s: float = 0.1,
    waypoint_every_s: float = 2.0,
    obstacles: bool = True,
    seabed_grid: bool = False,
    first_vehicle: str = "asv",
    scenario: str = "sample",
) -> dict[str, Any]:
    """A plan dict for both vehicles.

    ``hold_s`` keeps the ASV at its start for that long while the AUV dives
    (a synchronization wait), which puts several waypoints on the same ASV spot.
    """
    n = int(round((duration_s + hold_s) / dt_s)) + 1
    t = np.round(np.arange(n) * dt_s, 9)
    tau = np.clip((t - hold_s) / duration_s, 0.0, 1.0)
    asv = _asv_track(shape, _smoothstep(tau))
    dive = _smoothstep(np.clip(t / (duration_s + hold_s), 0.0, 1.0))
    auv = asv.copy()
    auv[:, :2] += AUV_OFFSET_NE
    auv[:, 2] = 2.0 + 5.0 * dive
    vehicles = {}
    for name, pos in (("asv", asv), ("auv", auv)):
        vel = np.gradient(pos, t, axis=0)
        vehicles[name] = {
            "position": pos.tolist(),
            "velocity": vel.tolist(),
            "yaw": _yaw_from_velocity(vel, 0.4).tolist(),
        }
    step = max(1, int(round(waypoint_every_s / dt_s)))
    idx = list(range(0, n, step))
    if idx[-1] != n - 1:
        idx.append(n - 1)
    waypoints = [{"t": float(t[i]), "asv": asv[i].tolist(), "auv": auv[i].tolist()} for i in idx]
    if seabed_grid:
        north = [-10.0, 0.0, 10.0]
        east = [-10.0, 0.0, 10.0]
        seabed: dict[str, Any] = {"north_m": north, "east_m": east,
                                  "depths_m": [[10.0, 10.5, 11.0], [9.5, 10.0, 10.5], [9.0, 9.5, 10.0]]}
        seabed_depth = 11.0
    else:
        seabed = {"depth_m": 10.0}
        seabed_depth = 10.0
    chord = np.linalg.norm((auv + AUV_ATTACH) - (asv + ASV_ATTACH), axis=1)
    return {
        "format": "coralguide-plan",
        "version": 1,
        "scenario": scenario,
        "frame": "local_ned",
        "origin": dict(ORIGIN),
        "bounds": {"north": [-10.0, 10.0], "east": [-10.0, 10.0], "down": [0.0, seabed_depth]},
        "tether": {"length_m": TETHER_LENGTH_M, "asv_attach": list(ASV_ATTACH), "auv_attach": list(AUV_ATTACH)},
        "first_vehicle": first_vehicle,
        "limits": {
            "asv": {"max_speed": 0.8, "max_accel": 0.4, "clearance": 0.3, "radius": 0.6},
            "auv": {"max_speed": 0.5, "max_accel": 0.3, "clearance": 0.3, "radius": 0.35},
        },
        "t": t.tolist(),
        "vehicles": vehicles,
        "waypoints": waypoints,
        "obstacles": copy.deepcopy(SAMPLE_OBSTACLES) if obstacles else [],
        "seabed": seabed,
        "metrics": {
            "LASV": _path_length(asv),
            "LAUV": _path_length(auv),
            "NC": 0,
            "CASV": 0.1,
            "CAUV": 0.2,
            "AVGD": float(chord.mean()),
            "STDS": 0.01,
            "STDU": 0.01,
            "STDT": 0.02,
            "DOBS": 1.0,
        },
    }
