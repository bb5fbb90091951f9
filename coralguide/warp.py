"""Step 4b of Algorithm 1: one time law for both vehicles, within every limit.

Both vehicles move along the coordination path (``coordination``): at its arc
length sigma, vehicle v is at s_v(sigma) on its C2 path p_v (``path``). One clock
sigma(t) drives both, so they reach every synchronized waypoint together. With
x = (dsigma/dt)^2 and x' = dx/dsigma, vehicle v moves with

    velocity     = p_v'(s) s_v' sqrt(x)
    acceleration = alpha_v x + beta_v x',   alpha_v = p_v''(s) s_v'^2 + p_v'(s) s_v'',
                                            beta_v = p_v'(s) s_v' / 2,

the beta term along the path (speeding up or slowing down) and the alpha term the
turn (curvature times speed squared, across the path) and the change of the speeds'
ratio along the coordination path. ``|velocity| <= v_max`` and ``|acceleration| <=
a_max`` (total: along and across the path) bound x and x' at every sigma: the
time-optimal path parameterization (Bobrow; Pham's TOPP-RA) finds the fastest x by a
backward pass (the largest x from which the pair can still brake in time) and a
forward pass (accelerate as hard as allowed) under the largest x both vehicles allow
(the maximum velocity curve). Where either vehicle's limit binds, the shared clock
slows both: the synchronization keeps them together. Start and stop ramp the
acceleration at ``start_jerk_m_s3`` (x <= (J^2 / 4) (6 sigma / J)^(4/3)), so the pair
leaves rest and comes to rest with zero acceleration.

The fastest x has corners where accelerating turns into braking; a moving minimum
then mean over ``smoothing_m`` of sigma makes it C1 (never above x), and sigma(t) is the quintic
Hermite curve through sigma, its rate and its rate's rate at the grid (C2), so each
position p_v(s_v(sigma(t))) is C2 in time and its velocity is its exact derivative.
The plan is at ``margin`` of each limit; the result is verified densely against
``check_share`` of each; where it is exceeded the allowed x is lowered there and the
passes rerun (as a last resort the whole clock is slowed uniformly, which scales
speeds by sqrt(k) and accelerations by k).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from coralguide.coordination import CoordinationPath
from coralguide.hermite import QuinticHermite
from coralguide.timing import VehiclePath


@dataclass(frozen=True)
class WarpSettings:
    grid_m: float = 0.05  # spacing of the sigma grid [m of coordination path]
    smoothing_m: float = 0.2  # window of the moving minimum and mean that make x C1 [m of sigma]
    margin: float = 0.96  # share of v_max and a_max planned for
    start_jerk_m_s3: float = 1.0  # jerk of the start and the stop
    repairs: int = 6  # local re-plans of x before the uniform slow-down
    check_per_step: int = 4  # verification samples per grid step
    check_dt_s: float = 0.02  # and at most this far apart in time
    check_share: float = 0.98  # share of each limit the verification holds to (room between samples)


@dataclass
class Motion:
    """Progress [m], positions, velocities and accelerations (k, 3) of one vehicle."""

    s_m: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class TimeWarp:
    """The shared clock sigma(t): metres along the coordination path at plan time t.

    C2, non-decreasing from 0 at t = 0 to ``span_m`` at ``duration_s``, at rest at both.
    """

    def __init__(self, t_s: np.ndarray, sigma_m: np.ndarray, x: np.ndarray, dx_dsigma: np.ndarray) -> None:
        self.t_nodes = t_s
        self.sigma_nodes = sigma_m
        self._f = QuinticHermite(t_s, sigma_m, np.sqrt(x), 0.5 * dx_dsigma)
        self.duration_s = float(t_s[-1])
        self.span_m = float(sigma_m[-1])

    def __call__(self, t_s: np.ndarray, nu: int = 0) -> np.ndarray:
        """``nu``-th time derivative of sigma at plan times ``t_s``."""
        return self._f(t_s, nu)[:, 0]

    def derivatives(self, t_s: np.ndarray) -> list[np.ndarray]:
        """sigma, its rate and its rate's rate at ``t_s``, each (k, 1)."""
        return self._f.derivatives(t_s)

    def time_at(self, sigma_m: np.ndarray) -> np.ndarray:
        """Plan times at which the clock reads ``sigma_m`` (Newton on the C2 clock)."""
        target = np.clip(np.atleast_1d(np.asarray(sigma_m, float)), 0.0, self.span_m)
        t = np.interp(target, self.sigma_nodes, self.t_nodes)
        for _ in range(3):
            rate = self(t, 1)
            step = np.where(rate > 1e-9, (self(t) - target) / np.maximum(rate, 1e-9), 0.0)
            t = np.clip(t - step, 0.0, self.duration_s)
        return t


def motion(path: VehiclePath, coord: CoordinationPath, index: int, sigma: np.ndarray, rate: np.ndarray, rate_dot: np.ndarray) -> Motion:
    """Chain rule through p(s(sigma(t))): exact positions and derivatives of vehicle ``index``."""
    s, s1, s2 = (a[index] for a in coord.derivatives(sigma))
    pos, g, c = path.path.derivatives(s)
    ds_dt = s1 * rate
    d2s_dt2 = s2 * rate**2 + s1 * rate_dot
    velocity = g * ds_dt[:, None]
    acceleration = c * (ds_dt**2)[:, None] + g * d2s_dt2[:, None]
    return Motion(s, pos, velocity, acceleration)


def _alpha_beta(path: VehiclePath, coord: CoordinationPath, index: int, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """alpha, beta (k, 3) and the speed coefficient |p'| s' (k,) of vehicle ``index`` at ``sigma``."""
    s, s1, s2 = (a[index] for a in coord.derivatives(sigma))
    g, c = path.path.derivatives(s, (1, 2))
    return c * (s1**2)[:, None] + g * s2[:, None], 0.5 * g * s1[:, None], np.linalg.norm(g, axis=1) * s1


@dataclass
class _Steps:
    """The constraints of every grid step j -> j+1: rows |P x_j+1 + R x_j| <= a, and the
    largest x at each grid point. For each vehicle two rows, its acceleration at either
    end of the step with x' = (x_j+1 - x_j) / dsigma: at j, P = beta_j / dsigma and
    R = alpha_j - beta_j / dsigma; at j+1, P = alpha_j+1 + beta_j+1 / dsigma and
    R = -beta_j+1 / dsigma. (Holding both ends, rather than the midpoint, keeps the
    passes from zig-zagging between the two vehicles' bounds.)"""

    pp: np.ndarray  # (rows, N-1) |P|^2
    rr: np.ndarray  # (rows, N-1) |R|^2
    pr: np.ndarray  # (rows, N-1) P.R
    accel: np.ndarray  # (rows,)
    x_max: np.ndarray  # (N,)


def _steps(vehicles: list[VehiclePath], coord: CoordinationPath, sigma: np.ndarray, settings: WarpSettings) -> _Steps:
    ds = np.diff(sigma)[:, None]
    pp, rr, pr, accel = [], [], [], []
    # The start and the stop at bounded jerk: sigma = J t^3 / 6 from rest, with J in
    # sigma units such that the faster-moving vehicle's jerk is ``start_jerk_m_s3``.
    x_max = np.full(len(sigma), np.inf)
    for end, dist in ((0, sigma), (-1, sigma[-1] - sigma)):
        lead = max(float(np.linalg.norm(vp.path.derivative(coord(sigma[end : end + 1 or None])[i], 1)) * coord(sigma[end : end + 1 or None], 1)[i, 0]) for i, vp in enumerate(vehicles))
        jerk = settings.start_jerk_m_s3 / max(lead, 1e-6)
        x_max = np.minimum(x_max, 0.25 * jerk**2 * (6.0 * np.maximum(dist, 0.0) / jerk) ** (4.0 / 3.0))
    for i, vp in enumerate(vehicles):
        v_lim = settings.margin * vp.max_speed_m_s
        a_lim = settings.margin * vp.max_accel_m_s2
        alpha, beta, speed = _alpha_beta(vp, coord, i, sigma)
        x_max = np.minimum(x_max, np.where(speed > 1e-12, (v_lim / np.maximum(speed, 1e-12)) ** 2, np.inf))
        b = np.linalg.norm(beta, axis=1)
        along = np.einsum("ij,ij->i", alpha, beta) / np.maximum(b, 1e-300)
        across = np.sqrt(np.maximum(np.einsum("ij,ij->i", alpha, alpha) - np.where(b > 1e-12, along**2, 0.0), 0.0))
        # The smallest |alpha x + beta x'| over x' is x |alpha across beta|.
        x_max = np.minimum(x_max, np.where(across > 1e-12, a_lim / np.maximum(across, 1e-12), np.inf))
        rows = (
            (beta[:-1] / ds, alpha[:-1] - beta[:-1] / ds),  # at the step's start
            (alpha[1:] + beta[1:] / ds, -beta[1:] / ds),  # at its end
        )
        for p_vec, r_vec in rows:
            pp.append(np.einsum("ij,ij->i", p_vec, p_vec))
            rr.append(np.einsum("ij,ij->i", r_vec, r_vec))
            pr.append(np.einsum("ij,ij->i", p_vec, r_vec))
            accel.append(a_lim)
    return _Steps(np.array(pp), np.array(rr), np.array(pr), np.array(accel), np.minimum(x_max, 1e6))


def _largest_root(a: float, b: float, c: float) -> float:
    """Largest real root of a x^2 + 2 b x + c (nan if none; a > 0)."""
    disc = b * b - a * c
    return (-b + math.sqrt(disc)) / a if disc >= 0.0 else math.nan


def _passes(steps: _Steps, x_cap: np.ndarray) -> np.ndarray:
    """Backward (how fast may the pair be here and still brake in time) and forward
    (accelerate as hard as allowed) passes under the cap ``x_cap``, as in TOPP-RA.

    A step's constraint |P y + R x|^2 <= a^2 is an ellipse (a strip on a straight path)
    in (x, y) = (x_j, x_j+1). The backward pass keeps the largest x_j from which some
    x_j+1 in [0, K_j+1] is allowed (the largest x of that convex region: the ellipse's
    widest point, or where its boundary meets y = K or y = 0); the forward pass takes
    the largest allowed x_j+1. Each row bounds the step on its own and the step takes
    the smallest bound.
    """
    n = len(x_cap)
    cap = x_cap.tolist()
    pp, rr, pr = steps.pp.tolist(), steps.rr.tolist(), steps.pr.tolist()
    accel2 = (steps.accel**2).tolist()
    vehicles = range(len(accel2))  # constraint rows
    reach = cap[:]
    for j in range(n - 2, -1, -1):
        k_next = reach[j + 1]
        best = cap[j]
        for v in vehicles:
            a, b, c, lim = pp[v][j], pr[v][j], rr[v][j], accel2[v]
            if c <= 1e-18:
                continue  # x_j does not enter this step's acceleration
            # Where the boundary meets y = K; and y = 0, unless P and R point the same way
            # (the reference's own acceleration outweighs what a step of the clock can
            # change: the pair would stall), where the steady y = x is taken instead.
            low = math.sqrt(lim / c) if b <= 0.0 else math.sqrt(lim / (a + 2.0 * b + c))
            bound = max(_largest_root(c, b * k_next, a * k_next * k_next - lim), min(low, k_next) if b > 0.0 else low)
            det = a * c - b * b
            if det > 1e-18 and a > 1e-18:
                x_top = math.sqrt(lim * a / det)
                if 0.0 <= -b / a * x_top <= k_next:
                    bound = max(bound, x_top)
            best = min(best, bound)
        reach[j] = max(best, 0.0)
    x = reach[:]
    for j in range(n - 1):
        xj = x[j]
        best = reach[j + 1]
        for v in vehicles:
            a = pp[v][j]
            if a <= 1e-18:
                continue
            y = _largest_root(a, pr[v][j] * xj, rr[v][j] * xj * xj - accel2[v])
            if y == y and y < best:
                best = y
        x[j + 1] = max(best, 0.0)
    return np.array(x)


_END_STEPS = 7  # halvings of the grid step towards each end


def _grid(span_m: float, step_m: float) -> np.ndarray:
    """Sigma from 0 to ``span_m``, ``step_m`` apart, refined by halving towards both ends:
    the jerk-limited start and stop last only millimetres of sigma."""
    n = max(4, int(math.ceil(span_m / step_m)))
    inner = np.linspace(0.0, span_m, n + 1)
    first = inner[1]
    fine = first * 0.5 ** np.arange(1, _END_STEPS + 1)
    return np.unique(np.concatenate([inner, fine, span_m - fine]))


def _build(sigma: np.ndarray, x: np.ndarray) -> TimeWarp:
    ds = np.diff(sigma)
    root = np.sqrt(x)
    # Each step at constant acceleration (x linear in sigma): dt = 2 dsigma / (r_j + r_j+1).
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / np.maximum(root[:-1] + root[1:], 1e-12))])
    dx = np.gradient(x, sigma)
    dx[0] = dx[-1] = 0.0  # the jerk-limited start and stop leave rest with no acceleration
    return TimeWarp(t, sigma, x, dx)


def _check(vehicles: list[VehiclePath], coord: CoordinationPath, warp: TimeWarp, settings: WarpSettings) -> tuple[np.ndarray, np.ndarray]:
    """Clock readings of dense checks and the factor by which x must shrink at each for
    the motion to be within ``check_share`` of every limit (1 where it already is)."""
    nodes = warp.t_nodes
    dt = np.diff(nodes)
    # At least ``check_per_step`` samples per step, and one every ``check_dt_s`` in slow
    # ones; in the start's and the stop's steps (where the acceleration ramps within
    # a few hundredths of a second) one every quarter of that.
    spacing = np.full(len(dt), settings.check_dt_s)
    spacing[: _END_STEPS + 1] = spacing[-_END_STEPS - 1 :] = 0.25 * settings.check_dt_s
    count = np.clip(np.ceil(dt / spacing), settings.check_per_step, 1000).astype(int)
    start = np.repeat(nodes[:-1], count)
    frac = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    t = np.concatenate([start + np.repeat(dt / count, count) * frac, nodes[-1:]])
    sigma, rate, rate_dot = (a[:, 0] for a in warp.derivatives(t))
    need = np.ones(len(t))
    share = settings.check_share
    for i, vp in enumerate(vehicles):
        m = motion(vp, coord, i, sigma, rate, rate_dot)
        speed = np.linalg.norm(m.velocity, axis=1) / (share * vp.max_speed_m_s)
        accel = np.linalg.norm(m.acceleration, axis=1) / (share * vp.max_accel_m_s2)
        need = np.minimum(need, np.minimum(1.0 / np.maximum(speed, 1e-12) ** 2, 1.0 / np.maximum(accel, 1e-12)))
    return sigma, need


def _smooth(sigma: np.ndarray, x: np.ndarray, width_m: float) -> np.ndarray:
    """Moving minimum then moving mean over ``width_m`` of sigma: C1-ready and never above x.

    The window narrows towards both ends (to the distance from the end), where
    the jerk-limited start and stop already meet the rest of the profile tangentially.
    """
    half = np.minimum(0.5 * width_m, 0.5 * np.minimum(sigma, sigma[-1] - sigma))
    lo = np.searchsorted(sigma, sigma - half, side="left")
    hi = np.searchsorted(sigma, sigma + half, side="right") - 1
    eroded = x.copy()
    for k in range(1, int(np.max(hi - np.arange(len(x)), initial=0)) + 1):
        idx = np.arange(len(x))
        right = np.minimum(idx + k, len(x) - 1)
        left = np.maximum(idx - k, 0)
        eroded = np.where(idx + k <= hi, np.minimum(eroded, x[right]), eroded)
        eroded = np.where(idx - k >= lo, np.minimum(eroded, x[left]), eroded)
    # Mean of the (piecewise linear) eroded x over the window, from its running integral.
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (eroded[:-1] + eroded[1:]) * np.diff(sigma))])
    wide = half > 1e-12
    out = eroded.copy()
    a, b = sigma[wide] - half[wide], sigma[wide] + half[wide]
    out[wide] = (np.interp(b, sigma, integral) - np.interp(a, sigma, integral)) / (b - a)
    return out


def shared_warp(vehicles: list[VehiclePath], coord: CoordinationPath, settings: WarpSettings = WarpSettings()) -> TimeWarp:
    """The fastest C2 clock along ``coord`` under which every vehicle keeps its limits."""
    if coord.length_m < 1e-9:  # nobody moves: a clock that stays at 0 for a second
        t = np.array([0.0, 1.0])
        return TimeWarp(t, np.zeros(2), np.zeros(2), np.zeros(2))
    sigma = _grid(coord.length_m, settings.grid_m)
    n = len(sigma)
    steps = _steps(vehicles, coord, sigma, settings)
    cap = steps.x_max.copy()
    x = cap
    need = np.ones(n)
    for _ in range(settings.repairs + 1):
        raw = _passes(steps, cap)
        x = _smooth(sigma, raw, settings.smoothing_m)
        x[0] = x[-1] = 0.0
        warp = _build(sigma, x)
        at, need = _check(vehicles, coord, warp, settings)
        if need.min() >= 1.0:
            return warp
        # Lower the allowed x around every violation, by what it needs and a little more.
        bad = need < 1.0
        j = np.clip(np.searchsorted(sigma, at[bad]), 0, n - 1)
        factor = np.ones(n)
        np.minimum.at(factor, j, 0.995 * need[bad])
        factor = minimum_filter1d(factor, 5, mode="nearest")
        lower = factor < 1.0
        cap[lower] = np.minimum(cap[lower], (raw * factor)[lower])
    # Last resort: slow the whole clock uniformly.
    return _build(sigma, x * min(float(need.min()) * settings.margin, 1.0))
