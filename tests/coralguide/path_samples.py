"""Exact smooth paths for tests: straight lines and circular arcs as ``SmoothPath``."""

from __future__ import annotations

import numpy as np

from coralguide.path import SmoothPath


def line_path(length_m: float, down_m: float = 3.0) -> SmoothPath:
    """A straight path north from (0, 0, ``down_m``)."""
    return SmoothPath.line(np.array([0.0, 0.0, down_m]), np.array([length_m, 0.0, down_m]))


def circle_path(radius_m: float, turn_rad: float, down_m: float = 0.0, nodes: int = 64) -> SmoothPath:
    """An arc starting north at the origin, turning right (clockwise seen from above)."""
    ang = np.linspace(0.0, turn_rad, nodes + 1)
    s = radius_m * ang
    p = np.column_stack([radius_m * np.sin(ang), radius_m * (1 - np.cos(ang)), np.full(len(ang), down_m)])
    t = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(len(ang))])
    k = np.column_stack([-np.sin(ang), np.cos(ang), np.zeros(len(ang))]) / radius_m
    return SmoothPath(s, p, t, k)
