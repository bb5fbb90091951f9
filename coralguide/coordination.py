"""Step 4a of Algorithm 1: the synchronization as one smooth curve, in the plane of
both vehicles' progress.

Eqs. (3)-(4) make both vehicles reach every synchronized waypoint together, each at
a constant speed over each segment: in the plane (s_asv, s_auv) of their arc-length
positions, that is the polyline through the synchronized pairs (y_asv,k, y_auv,k),
straight between them (the speeds' ratio is constant over a segment). A segment
along one axis is a wait of the other vehicle. That polyline is the coordination
path; its corners are blended like a path's corners (``smoothing.blend_corners``,
continuous curvature) with blends of at most ``max_blend_m``, so the speed ratio
changes smoothly from segment to segment and a vehicle comes smoothly to rest before
it waits. Parametrized by its own arc length sigma, the curve is C2, both
progresses never decrease (a blend stays inside the angle of its corner, and every
segment points into the quadrant of non-negative progress), and at every sigma at
least one vehicle moves (|ds/dsigma| = 1), so the shared clock sigma(t) of ``warp``
is a time law along one regular path.

A blend cuts its corner by under half its size: the pair then passes a synchronized
waypoint within that distance (in metres of progress) of the configuration the
tether-aware search verified, which the plan check verifies again.
"""

from __future__ import annotations

import numpy as np

from coralguide.path import SmoothPath
from coralguide.smoothing import blend_corners


class CoordinationPath:
    """Both vehicles' progress [m] along their paths as a C2 function of sigma [m].

    ``knot_values`` (V, M): each vehicle's arc position at the M synchronized waypoints
    (non-decreasing; equal neighbours are waits). ``knot_sigma`` (M,): where each
    waypoint's blended corner is nearest the polyline's corner (the waypoint's time).
    """

    def __init__(self, knot_values: np.ndarray, max_blend_m: float = 0.3) -> None:
        y = np.asarray(knot_values, float)
        if y.ndim != 2 or y.shape[0] > 3 or np.any(np.diff(y, axis=1) < -1e-12):
            raise ValueError("knot values must be (vehicles <= 3, M) and non-decreasing")
        self.vehicles = y.shape[0]
        pts = np.zeros((y.shape[1], 3))
        pts[:, : self.vehicles] = y.T
        moving = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
        self._curve = blend_corners(pts, None, max_delta_m=max_blend_m) if moving.sum() >= 2 else None
        self.length_m = self._curve.length_m if self._curve is not None else 0.0
        poly_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        self.knot_sigma = self._curve.from_source(poly_s) if self._curve is not None else np.zeros(len(pts))
        self._start = pts[0, : self.vehicles]

    def __call__(self, sigma: np.ndarray, nu: int = 0) -> np.ndarray:
        """(V, k): each vehicle's progress (nu = 0) or its nu-th derivative in sigma."""
        sigma = np.atleast_1d(np.asarray(sigma, float))
        if self._curve is None:
            out = np.zeros((len(sigma), self.vehicles))
            return (out + self._start).T if nu == 0 else out.T
        f = self._curve.position(sigma) if nu == 0 else self._curve.derivative(sigma, nu)
        return f[:, : self.vehicles].T

    def derivatives(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Progress and its first two derivatives in sigma, each (V, k), in one lookup."""
        sigma = np.atleast_1d(np.asarray(sigma, float))
        if self._curve is None:
            zero = np.zeros((self.vehicles, len(sigma)))
            return zero + self._start[:, None], zero, zero
        p, d1, d2 = self._curve.derivatives(sigma)
        v = self.vehicles
        return p[:, :v].T, d1[:, :v].T, d2[:, :v].T

    @property
    def path(self) -> SmoothPath | None:
        return self._curve
