"""Shared helper for the physics tests: small scenarios built in code."""

from __future__ import annotations

import math
from typing import Any

from coralguide.scenario import Scenario, parse_scenario


def build_scenario(
    *,
    depth_m: float = 20.0,
    half_width_m: float = 60.0,
    tether_m: float = 30.0,
    asv_start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    auv_start: tuple[float, float, float] = (0.0, 0.0, 5.0),
    asv_yaw_deg: float = 0.0,
    auv_yaw_deg: float = 0.0,
    obstacles: list[dict[str, Any]] | None = None,
) -> Scenario:
    """An open-water scenario: flat seabed, square bounds, optional obstacles."""
    data: dict[str, Any] = {
        "name": "test",
        "bounds": {"north_m": [-half_width_m, half_width_m], "east_m": [-half_width_m, half_width_m]},
        "seabed": {"depth_m": depth_m},
        "tether": {"length_m": tether_m},
        "asv": {"start_ned": list(asv_start), "goal_ned": list(asv_start), "start_yaw_deg": asv_yaw_deg},
        "auv": {"start_ned": list(auv_start), "goal_ned": list(auv_start), "start_yaw_deg": auv_yaw_deg},
    }
    if obstacles:
        data["obstacles"] = obstacles
    return parse_scenario(data, "<test>")


def horizontal(v: Any) -> float:
    return math.hypot(float(v[0]), float(v[1]))
