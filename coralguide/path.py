"""A vehicle's geometric path as one C2 curve, parametrized by arc length.

``SmoothPath`` is the output of the smoothing stage (``smoothing``) and the input of
timing (``timing``, ``progress``, ``warp``, ``trajectory``). It is a piecewise quintic
Hermite curve in NED through nodes that carry the exact position, unit tangent and
curvature vector of the curve it represents, so position, tangent and curvature are
continuous everywhere (corners rounded with continuous curvature, joins between
search segments included), and derivatives are analytic rather than differences.

The parameter ``s`` is arc length in metres to within the node construction's
accuracy (|dp/ds| = 1 at every node); everything downstream uses the actual
derivatives, so a small departure from unit speed is accounted for, not assumed away.
"""

from __future__ import annotations

import numpy as np

from coralguide.hermite import QuinticHermite
from coralguide.obstacles import FloatArray


class SmoothPath:
    """A C2 curve p(s), s in [0, ``length_m``], through (s, p, dp/ds, d2p/ds2) nodes.

    ``nodes_s`` (n,) increasing arc lengths from 0; ``points``, ``tangents`` and
    ``curvature_vectors`` (n, 3) NED: position, unit tangent and curvature vector
    (curvature times the unit normal, pointing to the centre of the turn).
    ``source_map``: (source, here) increasing arc lengths relating the smoothed path's
    arc length to this one's (``from_source``); identity when None.
    """

    def __init__(
        self,
        nodes_s: FloatArray,
        points: FloatArray,
        tangents: FloatArray,
        curvature_vectors: FloatArray,
        source_map: tuple[FloatArray, FloatArray] | None = None,
    ) -> None:
        s = np.asarray(nodes_s, float)
        if abs(s[0]) > 1e-12:
            raise ValueError("arc length must start at 0")
        self.nodes_s = s
        self.length_m = float(s[-1])
        self._f = QuinticHermite(s, points, tangents, curvature_vectors)
        self.start = np.asarray(points[0], float)
        self.end = np.asarray(points[-1], float)
        # Where arc lengths of the path this one smooths went: increasing (source, here) pairs.
        self._source = source_map if source_map is not None else (np.array([0.0, self.length_m]), np.array([0.0, self.length_m]))

    def from_source(self, source_s: FloatArray) -> FloatArray:
        """Arc lengths here of the points at ``source_s`` along the path that was smoothed
        (a corner's blend maps onto the stretch of polyline it replaces, proportionally)."""
        src, here = self._source
        return np.interp(source_s, src, here)

    @classmethod
    def line(cls, a: FloatArray, b: FloatArray) -> "SmoothPath":
        """The straight segment from ``a`` to ``b`` (a point if they coincide)."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        length = float(np.linalg.norm(b - a))
        if length < 1e-9:
            return cls(np.array([0.0, 1e-9]), np.stack([a, a]), np.tile([1.0, 0.0, 0.0], (2, 1)), np.zeros((2, 3)))
        t = (b - a) / length
        return cls(np.array([0.0, length]), np.stack([a, b]), np.stack([t, t]), np.zeros((2, 3)))

    def position(self, s: FloatArray) -> FloatArray:
        """(k, 3) points at arc lengths ``s`` (clamped to the path)."""
        return self._f(s, 0)

    def derivative(self, s: FloatArray, nu: int = 1) -> FloatArray:
        """(k, 3) ``nu``-th derivative with respect to arc length (1: tangent, 2: curvature vector)."""
        return self._f(s, nu)

    def derivatives(self, s: FloatArray, orders: tuple[int, ...] = (0, 1, 2)) -> list[FloatArray]:
        """Position (order 0) and derivatives at ``s``, each (k, 3), in one lookup."""
        return self._f.derivatives(s, orders)

    def curvature(self, s: FloatArray) -> FloatArray:
        """(k,) curvature [1/m]: |p' x p''| / |p'|^3."""
        d1, d2 = self._f.derivatives(s, (1, 2))
        n1 = np.linalg.norm(d1, axis=1)
        return np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(n1, 1e-12) ** 3

    def heading(self, s: FloatArray) -> FloatArray:
        """(k,) direction of the horizontal tangent [rad], 0 north, clockwise positive."""
        d1 = self._f(s, 1)
        return np.arctan2(d1[:, 1], d1[:, 0])

    def sample_s(self, step_m: float) -> FloatArray:
        """Arc lengths from 0 to the end, equally spaced at most ``step_m`` apart."""
        n = max(1, int(np.ceil(self.length_m / step_m)))
        return np.linspace(0.0, self.length_m, n + 1)

    def samples(self, step_m: float) -> tuple[FloatArray, FloatArray]:
        """Arc lengths and points at most ``step_m`` apart along the path."""
        s = self.sample_s(step_m)
        return s, self.position(s)
