"""Piecewise quintic Hermite interpolation: C2 by construction.

Given values, first and second derivatives at increasing nodes, each interval is the
unique quintic matching all six, so the curve and its first two derivatives are
continuous everywhere (at the nodes they are the given ones). The plan's curves in
space (``path``) and in time (``warp``) are built on it: a C2 curve is what a vehicle
can follow with continuous acceleration, and its derivatives are exact, not
differences. (scipy's ``BPoly.from_derivatives`` builds the same polynomials, with a
Python loop over the intervals that costs about as much as a whole plan here.)
"""

from __future__ import annotations

import numpy as np

from coralguide.obstacles import FloatArray


class QuinticHermite:
    """C2 interpolant of ``(x, y, dy, ddy)``: nodes ``x`` (n,), data (n, D) each.

    ``__call__(xq, nu)`` gives the ``nu``-th derivative (0-3) at ``xq`` as (len(xq), D);
    queries outside ``[x[0], x[-1]]`` are clamped to the ends.
    """

    def __init__(self, x: FloatArray, y: FloatArray, dy: FloatArray, ddy: FloatArray) -> None:
        x = np.asarray(x, float)
        if x.ndim != 1 or len(x) < 2 or np.any(np.diff(x) <= 0):
            raise ValueError("nodes must be at least two strictly increasing numbers")
        y, dy, ddy = (np.asarray(a, float).reshape(len(x), -1) for a in (y, dy, ddy))
        self.x = x
        self.dim = y.shape[1]
        h = np.diff(x)[:, None]
        d = y[1:] - y[:-1]
        v0, v1 = h * dy[:-1], h * dy[1:]
        a0, a1 = h * h * ddy[:-1], h * h * ddy[1:]
        # Coefficients of u**k on each interval, u in [0, 1] (shape (n-1, 6, D)).
        self._c = np.stack(
            [
                y[:-1],
                v0,
                0.5 * a0,
                10 * d - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1,
                -15 * d + 8 * v0 + 7 * v1 + 1.5 * a0 - a1,
                6 * d - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1,
            ],
            axis=1,
        )
        self._h = h[:, 0]

    @property
    def span(self) -> tuple[float, float]:
        return float(self.x[0]), float(self.x[-1])

    def __call__(self, xq: FloatArray, nu: int = 0) -> FloatArray:
        return self.derivatives(xq, (nu,))[0]

    def derivatives(self, xq: FloatArray, orders: tuple[int, ...] = (0, 1, 2)) -> list[FloatArray]:
        """The derivatives of the given ``orders`` at ``xq``, each (len(xq), D), locating the
        queries once."""
        xq = np.clip(np.atleast_1d(np.asarray(xq, float)), self.x[0], self.x[-1])
        i = np.clip(np.searchsorted(self.x, xq, side="right") - 1, 0, len(self._h) - 1)
        h = self._h[i]
        u = ((xq - self.x[i]) / h)[:, None]
        c = self._c[i]
        return [self._eval(c, u, h, nu) for nu in orders]

    @staticmethod
    def _eval(c: np.ndarray, u: np.ndarray, h: np.ndarray, nu: int) -> np.ndarray:
        if nu == 0:
            out = c[:, 0] + u * (c[:, 1] + u * (c[:, 2] + u * (c[:, 3] + u * (c[:, 4] + u * c[:, 5]))))
        elif nu == 1:
            out = c[:, 1] + u * (2 * c[:, 2] + u * (3 * c[:, 3] + u * (4 * c[:, 4] + u * 5 * c[:, 5])))
        elif nu == 2:
            out = 2 * c[:, 2] + u * (6 * c[:, 3] + u * (12 * c[:, 4] + u * 20 * c[:, 5]))
        elif nu == 3:
            out = 6 * c[:, 3] + u * (24 * c[:, 4] + u * 60 * c[:, 5])
        else:
            raise ValueError(f"derivative order {nu} is not available (0-3)")
        return out / (h ** nu)[:, None]
