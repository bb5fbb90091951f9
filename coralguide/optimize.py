"""Step 3b of Algorithm 1: trajectory optimization of J (scipy least squares).

With the synchronized knot times ``T`` fixed, each vehicle's progress along its path
is the smoothed piecewise-linear reference s(t) of its knot values ``y``
(``progress``: C2, at rest at both ends). It is linear in its data, so

    J(y) = alpha * int |s'(t)|^2 dt + beta * int |s''(t)|^2 dt

is a quadratic form in ``y``. It is minimised over the knot increments
``d_i = y_i+1 - y_i`` as a bounded linear least-squares problem
(``scipy.optimize.lsq_linear``, BVLS): the increments are bounded below by zero
(progress never goes backwards) and stay within a band of their synchronized
values, the end of the path is pinned by a heavily weighted row, and a tracking
term keeps every knot within ``band_m`` of the value the tether-aware search
verified - which is how the tether and obstacle constraints enter: the path geometry
is fixed (collision-free), and each pair of simultaneous positions stays within a
few centimetres of a verified pair. Speed and acceleration limits (curvature
included) are enforced afterwards by the shared time scaling of ``warp``, which
slows both vehicles together wherever either one's limit binds.

|B'| = s' holds exactly because the path is parameterized by arc length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from coralguide.progress import Progress


@dataclass(frozen=True)
class OptimizationSettings:
    alpha: float = 1.0  # weight of the velocity term
    beta: float = 1.0  # weight of the acceleration term
    band_m: float = 0.15  # largest shift of a knot from its synchronized value [m]
    tracking_weight: float = 1.0  # pull of each knot towards its synchronized value
    samples_per_segment: int = 4
    smoothing_s: float = 0.5  # half-width of the progress kernel (``progress``) [s]


@dataclass
class OptimizationResult:
    knot_values_m: np.ndarray
    cost_before: float
    cost_after: float
    success: bool


def _sample_times(knots: np.ndarray, per_segment: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample times inside every segment (and the knots) with trapezoid weights."""
    frac = np.linspace(0.0, 1.0, per_segment + 1)[:-1]
    t = (knots[:-1, None] + frac[None, :] * np.diff(knots)[:, None]).ravel()
    t = np.concatenate([t, knots[-1:]])
    w = np.zeros_like(t)
    dt = np.diff(t)
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    return t, w


def optimize_progress(
    knot_times_s: np.ndarray,
    knot_values_m: np.ndarray,
    settings: OptimizationSettings = OptimizationSettings(),
) -> OptimizationResult:
    """Knot values minimising J for one vehicle (ends fixed); returns the input values
    unchanged (``success`` False) if the optimum strays beyond the band."""
    T = np.asarray(knot_times_s, float)
    y0 = np.asarray(knot_values_m, float)
    m = len(T)
    ref = Progress(T, y0, settings.smoothing_s)
    edges = np.concatenate([[0.0], ref.knot_tau, [ref.span_s]])
    tq, wq = _sample_times(edges, settings.samples_per_segment)
    sw = np.sqrt(wq)[:, None]
    d1 = sw * ref.basis(tq, 1)
    d2 = sw * ref.basis(tq, 2)

    def cost(y: np.ndarray) -> float:
        return float(settings.alpha * np.sum((d1 @ y) ** 2) + settings.beta * np.sum((d2 @ y) ** 2))

    before = cost(y0)
    if m <= 2:
        return OptimizationResult(y0, before, before, True)
    inc0 = np.diff(y0)
    # y = C @ inc with y_0 = 0.
    cum = np.vstack([np.zeros((1, m - 1)), np.tril(np.ones((m - 1, m - 1)))])
    lo = np.maximum(inc0 - settings.band_m, 0.0)
    hi = inc0 + settings.band_m
    total = float(y0[-1])
    scale = max(total, 1.0)
    tracking = settings.tracking_weight
    for _ in range(4):
        rows = [
            np.sqrt(settings.alpha) * d1 @ cum,
            np.sqrt(settings.beta) * d2 @ cum,
            np.sqrt(tracking) * cum,
            1e3 * scale * np.ones((1, m - 1)),
        ]
        rhs = [np.zeros(len(tq)), np.zeros(len(tq)), np.sqrt(tracking) * y0, [1e3 * scale * total]]
        a, b = np.vstack(rows), np.concatenate(rhs)
        # The bounds rarely bind: one unconstrained solve first, BVLS (whose active-set
        # iterations cost a dense solve each, hundreds on a long transit) only if needed.
        x = np.linalg.lstsq(a, b, rcond=None)[0]
        if np.any(x < lo - 1e-12) or np.any(x > hi + 1e-12):
            x = lsq_linear(a, b, bounds=(lo, np.maximum(hi, lo + 1e-12)), method="bvls").x
        inc = x * (total / max(float(x.sum()), 1e-12))
        y = cum @ inc
        if np.max(np.abs(y - y0)) <= settings.band_m:
            return OptimizationResult(y, before, cost(y), True)
        tracking *= 10.0
    return OptimizationResult(y0, before, before, False)
