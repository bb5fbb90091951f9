"""Step 4a of Algorithm 1: each vehicle's reference progress along its path, C2 and monotone.

Between synchronized knots (times ``T_i`` of eq. 3, arc positions ``y_i``) a vehicle
moves at its constant segment speed of eq. (4): its progress is the piecewise-linear
function L through the knots, at rest before the first and after the last. That is
smoothed by a triangular kernel of half-width ``h`` (two moving averages):

    s(tau) = (L * hat_h)(tau) = y_0 + sum_k m_k G(tau - T_k),

where m_k is the change of slope of L at knot k and G = ramp * hat_h is a smoothed
ramp (cubic within h of the knot, linear beyond). So s is C2 (s'' is piecewise
linear and continuous), never runs backwards (an average of non-negative speeds),
starts and ends at rest with zero acceleration, and brings a vehicle smoothly to rest
where it waits for its partner. It is linear in the knot values y, which the
optimization of J (``optimize``) uses. The knots are shifted by ``h`` so that the
reference clock tau starts at 0 with both vehicles at rest; a knot's value is reached
within about (change of segment speed) * h / 6 of its time.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from coralguide.obstacles import FloatArray


def _kernel_terms(u: np.ndarray, h: float, nu: int) -> np.ndarray:
    """G (nu=0), its derivative H (1, the kernel's CDF) and hat (2) at offsets ``u``."""
    a = np.abs(u)
    inside = a < h
    if nu == 0:
        out = np.where(u >= h, u, 0.0)
        left = inside & (u < 0)
        right = inside & (u >= 0)
        out = np.where(left, (u + h) ** 3 / (6 * h * h), out)
        return np.where(right, u + (h - u) ** 3 / (6 * h * h), out)
    if nu == 1:
        out = np.where(u >= h, 1.0, 0.0)
        out = np.where(inside & (u < 0), (u + h) ** 2 / (2 * h * h), out)
        return np.where(inside & (u >= 0), 1.0 - (h - u) ** 2 / (2 * h * h), out)
    if nu == 2:
        return np.where(inside, (h - a) / (h * h), 0.0)
    if nu == 3:
        return np.where(inside, -np.sign(u) / (h * h), 0.0)
    raise ValueError(f"derivative order {nu} is not available (0-3)")


class Progress:
    """Reference progress s(tau) [m] of one vehicle, tau in [0, ``span_s``].

    ``knot_times_s`` (M,) eq. (3)'s knots (first 0, increasing); ``knot_values_m`` (M,)
    non-decreasing arc positions; ``smoothing_s`` the kernel's half-width h.
    ``knot_tau`` are the knots on the reference clock (shifted by h).
    """

    def __init__(self, knot_times_s: FloatArray, knot_values_m: FloatArray, smoothing_s: float) -> None:
        t = np.asarray(knot_times_s, float)
        if len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("knot times must be at least two, strictly increasing")
        self.h = float(smoothing_s)
        self.knot_tau = t - t[0] + self.h
        self.span_s = float(self.knot_tau[-1] + self.h)
        m = len(t)
        dt = np.diff(self.knot_tau)
        # Segment speeds V = A y, slope changes m = B V: the map D = B A from values to slope changes.
        a = np.zeros((m - 1, m))
        a[np.arange(m - 1), np.arange(m - 1)] = -1.0 / dt
        a[np.arange(m - 1), np.arange(1, m)] = 1.0 / dt
        b = np.zeros((m, m - 1))
        b[np.arange(m - 1), np.arange(m - 1)] = 1.0
        b[np.arange(1, m), np.arange(m - 1)] -= 1.0
        self._d = b @ a
        self.set_values(knot_values_m)

    def set_values(self, knot_values_m: FloatArray) -> None:
        y = np.asarray(knot_values_m, float)
        if y.shape != self.knot_tau.shape:
            raise ValueError(f"{len(y)} knot values for {len(self.knot_tau)} knot times")
        self.values = y
        self._slope_changes = self._d @ y
        self.total_m = float(y[-1])
        # The same function as one piecewise cubic (pieces between the knots +- h), for
        # fast evaluation: value and derivatives at each piece's start, the third
        # derivative (constant on a piece) at its middle.
        h = self.h
        edges = np.unique(np.clip(np.concatenate([[0.0, self.span_s], self.knot_tau - h, self.knot_tau, self.knot_tau + h]), 0.0, self.span_s))
        left, mid = edges[:-1], 0.5 * (edges[:-1] + edges[1:])
        coef = np.stack([self._direct(mid, 3) / 6.0, self._direct(left, 2) / 2.0, self._direct(left, 1), self._direct(left, 0)])
        pp = PPoly(coef, edges)
        self._pieces = [pp, pp.derivative(1), pp.derivative(2), pp.derivative(3)]

    def _direct(self, tau: np.ndarray, nu: int) -> np.ndarray:
        out = _kernel_terms(tau[:, None] - self.knot_tau[None, :], self.h, nu) @ self._slope_changes
        return out + self.values[0] if nu == 0 else out

    def basis(self, tau_s: FloatArray, nu: int = 0) -> np.ndarray:
        """(len(tau), M) matrix B with s^(nu)(tau) = B @ knot values."""
        tau = np.atleast_1d(np.asarray(tau_s, float))
        g = _kernel_terms(tau[:, None] - self.knot_tau[None, :], self.h, nu) @ self._d
        if nu == 0:
            g[:, 0] += 1.0
        return g

    def __call__(self, tau_s: FloatArray, nu: int = 0) -> np.ndarray:
        """``nu``-th derivative (0-3) of the progress at ``tau_s``."""
        if not 0 <= nu <= 3:
            raise ValueError(f"derivative order {nu} is not available (0-3)")
        tau = np.clip(np.atleast_1d(np.asarray(tau_s, float)), 0.0, self.span_s)
        out = self._pieces[nu](tau)
        if nu == 0:
            out = np.clip(out, self.values[0], self.total_m)
        return out
