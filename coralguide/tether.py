"""Length-constrained catenary tether between two attachment points, as lumped points.

The cable of length ``L`` hangs in the vertical plane through its two ends. With
horizontal distance ``d`` and height difference ``h`` (up positive) the catenary
parameter ``a`` solves ``sqrt(L**2 - h**2) = 2 a sinh(d / 2a)``; with ``x = d / 2a`` that
is ``sinh(x) / x = r`` where ``r = sqrt(L**2 - h**2) / d``, solved here by Newton's
method from an upper bound (the function is convex, so Newton then decreases
monotonically onto the root). The vertex sits at ``d/2 - a atanh(h / L)`` from the
first end. The ``N`` lumped points are equidistant in arc length, which has a closed
form inverse, so every point lies exactly on the curve.

Degenerate cases: a cable pulled straight (chord >= L) is a straight segment and is
flagged ``taut`` (and ``overstretched`` beyond L); a cable with both ends on one
vertical hangs as a doubled vertical loop below the lower end.

All coordinates are NED metres (down positive), so the sag goes to larger ``down``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coralguide.obstacles import FloatArray

# Chords within this relative distance of the length are treated as straight: the
# catenary parameter grows without bound there and a straight segment is exact to
# well under a millimetre for any tether a vehicle carries.
_TAUT_RELATIVE = 1e-7
_VERTICAL_EPS_M = 1e-9


@dataclass(frozen=True)
class CatenaryBatch:
    """Tether shapes for ``M`` pairs of attachment points.

    Attributes:
        points: (M, N, 3) lumped-point positions, NED metres; ``points[:, 0]`` is the
            first end, ``points[:, -1]`` the second, both exact.
        chord_m: (M,) straight-line distance between the ends.
        taut: (M,) chord within a hair of, or beyond, the tether length.
        overstretched: (M,) chord strictly longer than the tether.
        sag_parameter_m: (M,) catenary parameter ``a`` (horizontal tension divided by
            weight per metre); ``inf`` for straight or vertical cables.
    """

    points: FloatArray
    chord_m: FloatArray
    taut: NDArray[np.bool_]
    overstretched: NDArray[np.bool_]
    sag_parameter_m: FloatArray

    @property
    def lowest_down_m(self) -> FloatArray:
        """(M,) deepest point of each cable (down positive)."""
        return self.points[..., 2].max(axis=-1)


def _solve_shape_parameter(r: FloatArray) -> FloatArray:
    """x > 0 with sinh(x)/x = r for every r > 1 (vectorised Newton from an upper bound)."""
    # Both starting values are upper bounds of the root: sinh(x)/x >= 1 + x**2/6 gives
    # the first, sinh(x)/x >= e**x / (2x) (1 - e**-2x) the second. Newton's method on
    # the convex f(x) = sinh(x) - r x then decreases monotonically onto the root.
    # (Hand-written rather than scipy.optimize.newton: this is the planner's hot path
    # and scipy's array path costs several times more per call on small batches.)
    lg = np.log(2.0 * r)
    x = np.minimum(np.sqrt(6.0 * (r - 1.0)), lg + 2.0 * np.log(lg + 1.0) + 1.0)
    for _ in range(60):
        step = (np.sinh(x) - r * x) / (np.cosh(x) - r)
        x = x - step
        if np.all(np.abs(step) <= 1e-12 * x):
            break
    return x


def catenary_batch(
    first_ned: FloatArray, second_ned: FloatArray, length_m: float, n_points: int = 32
) -> CatenaryBatch:
    """Lumped-point catenaries from each ``first_ned[i]`` to ``second_ned[i]``.

    Args:
        first_ned, second_ned: (M, 3) attachment points, NED metres.
        length_m: cable length, metres.
        n_points: lumped points per cable (>= 2), equidistant along the cable.
    """
    if n_points < 2:
        raise ValueError("a tether needs at least 2 lumped points")
    if length_m <= 0:
        raise ValueError("tether length must be positive")
    p1 = np.atleast_2d(np.asarray(first_ned, float))
    p2 = np.atleast_2d(np.asarray(second_ned, float))
    m = p1.shape[0]
    s = np.linspace(0.0, 1.0, n_points)
    delta = p2 - p1
    d = np.hypot(delta[:, 0], delta[:, 1])
    h = -(delta[:, 2])  # height difference, up positive
    chord = np.sqrt(d**2 + h**2)
    L = float(length_m)

    taut = chord >= L * (1.0 - _TAUT_RELATIVE)
    vertical = ~taut & (d < _VERTICAL_EPS_M)
    curved = ~taut & ~vertical

    points = np.empty((m, n_points, 3))
    # Straight cables: chord split evenly (taut or over-stretched).
    if taut.any():
        points[taut] = p1[taut, None, :] + s[None, :, None] * delta[taut, None, :]

    # Vertical loop: down from the first end to the low point, up to the second.
    if vertical.any():
        u1 = -p1[vertical, 2]
        u2 = -p2[vertical, 2]
        u_low = 0.5 * (u1 + u2 - L)
        arc = s[None, :] * L
        first_leg = (u1 - u_low)[:, None]
        up = np.where(arc <= first_leg, u1[:, None] - arc, u_low[:, None] + (arc - first_leg))
        points[vertical, :, 0] = p1[vertical, None, 0]
        points[vertical, :, 1] = p1[vertical, None, 1]
        points[vertical, :, 2] = -up

    a_out = np.full(m, np.inf)
    if curved.any():
        dc, hc = d[curved], h[curved]
        r = np.sqrt(L**2 - hc**2) / dc
        x = _solve_shape_parameter(r)
        a = dc / (2.0 * x)
        x_vertex = 0.5 * dc - a * np.arctanh(np.clip(hc / L, -1 + 1e-15, 1 - 1e-15))
        # Arc length from the first end to the point at horizontal offset X is
        # a (sinh((X - xv)/a) + sinh(xv/a)); invert it for equidistant points.
        target = s[None, :] * L
        sv = np.sinh(x_vertex / a)[:, None]
        xs = x_vertex[:, None] + a[:, None] * np.arcsinh(target / a[:, None] - sv)
        u1 = -p1[curved, 2]
        up = u1[:, None] + a[:, None] * (
            np.cosh((xs - x_vertex[:, None]) / a[:, None]) - np.cosh(x_vertex / a)[:, None]
        )
        direction = delta[curved, :2] / dc[:, None]
        points[curved, :, 0] = p1[curved, None, 0] + xs * direction[:, None, 0]
        points[curved, :, 1] = p1[curved, None, 1] + xs * direction[:, None, 1]
        points[curved, :, 2] = -up
        a_out[curved] = a

    points[:, 0] = p1
    points[:, -1] = p2
    return CatenaryBatch(
        points=points,
        chord_m=chord,
        taut=taut,
        overstretched=chord > L,
        sag_parameter_m=a_out,
    )


def catenary_points(
    first_ned: FloatArray, second_ned: FloatArray, length_m: float, n_points: int = 32
) -> FloatArray:
    """(N, 3) lumped points of one tether from ``first_ned`` to ``second_ned``."""
    batch = catenary_batch(
        np.asarray(first_ned, float)[None, :], np.asarray(second_ned, float)[None, :], length_m, n_points
    )
    return batch.points[0]


def polyline_length(points: FloatArray) -> FloatArray:
    """Length [m] of each polyline in ``points`` (..., N, 3)."""
    return np.linalg.norm(np.diff(points, axis=-2), axis=-1).sum(axis=-1)
