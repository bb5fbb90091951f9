"""Independent re-verification of a plan file (``coralguide check``).

Nothing here trusts the planner: the plan's own samples are interpolated (cubic
Hermite on positions and velocities) at ``dense_dt_s``, the tether is rebuilt as a
catenary at every dense instant, and every constraint of the contract is tested:

- vehicles: inside the bounds, bodies (spheres of ``radius``) clear of obstacles and
  the seabed, apart from each other, the ASV on its constant surface level;
- tether: attachment points no further apart than its length, every lumped point
  clear of obstacles and above the seabed;
- limits, measured from the positions alone: speed (each step's distance over its
  duration) within ``max_speed``; total acceleration (along and across the path: the
  second divided difference of three consecutive positions, which is a weighted mean
  of the true acceleration over them) within ``max_accel``; the boat's curvature (the
  circle through positions ``TURN_BASELINE_M`` of travel before and after each
  sample) within 1 / ``min_turn_radius``;
- the velocity column: the exact derivative of the positions, to within
  ``VELOCITY_TOLERANCE_M_S`` (its mean over each step against the step's distance over
  its duration: for a smooth trajectory they differ by dt^2 / 12 times the jerk, a
  millimetre per second here; a sharp corner or a moved sample differs by
  centimetres to metres per second), and its own speed within ``max_speed``;
- synchronization: both vehicles at each synchronized waypoint at its time, sample
  spacing at most 0.1 s.

With an uncertainty budget recorded in the plan (``uncertainty``; ``coralguide.uncertainty``),
the plan must also hold in the truth while each vehicle is only where it believes it is: each
body k sigma clear (``budget_clearance``), the chord the budget covers within the tether's
length (``budget_tether_length``) and every cable point its share of both errors clear
(``budget_tether_clearance``); ``CheckReport.budget`` keeps the margin left of each.

The tolerances on the limits only absorb the plan file's 6-decimal rounding: a
trajectory within its limits at every instant is within them here.

Violations are merged into time intervals so that a report says what and when.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from coralguide.planfile import MAX_SAMPLE_SPACING_S, VEHICLES, PlanData
from coralguide.tether import catenary_batch
from coralguide.uncertainty import UncertaintyBudget

SPEED_TOLERANCE = 1.01
ACCEL_TOLERANCE = 1.02
TURN_TOLERANCE = 1.02
TURN_BASELINE_M = 0.15
VELOCITY_TOLERANCE_M_S = 0.01
WAYPOINT_TOLERANCE_M = 0.05
CHECK_TETHER_POINTS = 64


@dataclass
class Violation:
    """A constraint broken from ``start_s`` to ``end_s`` (plan time)."""

    kind: str  # collision, seabed, bounds, separation, surface, tether_length, tether_collision, speed, accel, turn, velocity, sync, sampling, budget_*
    subject: str  # asv, auv, tether, plan
    start_s: float
    end_s: float
    detail: str

    def __str__(self) -> str:
        when = f"t={self.start_s:.2f} s" if self.end_s - self.start_s < 1e-9 else f"t={self.start_s:.2f}-{self.end_s:.2f} s"
        return f"{when}: {self.subject}: {self.kind}: {self.detail}"


@dataclass
class Inspection:
    """Dense samples of a plan with every clearance the checks and metrics need."""

    t_s: np.ndarray
    position: dict[str, np.ndarray]
    tether_points: np.ndarray  # (N, P, 3)
    body_obstacle_m: dict[str, np.ndarray]  # body surface to nearest obstacle (N,)
    body_seabed_m: dict[str, np.ndarray]  # body surface to the seabed (N,)
    tether_obstacle_m: np.ndarray  # (N,) nearest lumped point to an obstacle (exact where < 0 and at the minimum)
    tether_seabed_m: np.ndarray  # (N,)
    chord_m: np.ndarray  # (N,)
    separation_m: np.ndarray  # (N,) distance between the vehicles' bodies


@dataclass(frozen=True)
class BudgetMargins:
    """What a plan has left beyond its uncertainty budget [m]; negative: the budget is broken.

    ``clearance_m``: per vehicle, the smallest body clearance (obstacles and seabed) less k
    sigma; ``tether_length_m``: the tether's length less the largest chord the budget covers;
    ``tether_clearance_m``: the smallest clearance of a cable point less its share of the errors.
    """

    budget: UncertaintyBudget
    clearance_m: dict[str, float]
    tether_length_m: float
    tether_clearance_m: float


@dataclass
class CheckReport:
    violations: list[Violation] = field(default_factory=list)
    inspection: Inspection | None = None
    budget: BudgetMargins | None = None  # with a budget recorded in the plan

    @property
    def ok(self) -> bool:
        return not self.violations

    def count(self, kinds: set[str]) -> int:
        return sum(1 for v in self.violations if v.kind in kinds)


def _intervals(t: np.ndarray, bad: np.ndarray) -> list[tuple[int, int]]:
    """Index runs (first, last) where ``bad`` holds."""
    if not bad.any():
        return []
    idx = np.flatnonzero(bad)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return list(zip(starts.tolist(), ends.tolist()))


def _screened_min(points: np.ndarray, field, spacing_m: np.ndarray | float, stride: int = 4) -> np.ndarray:
    """Per-instant minimum of a 1-Lipschitz ``field`` over the lumped points (N, P, 3).

    The field is first read at every ``stride``-th point; each other point is within
    ``stride // 2`` spacings of arc length (so of distance) of one of those, which
    bounds its value from below (``spacing_m``: scalar or per instant). Only instants
    whose bound is under zero or under the best coarse value are read at every point.
    The result is exact at every instant where it is negative and at the overall
    minimum; elsewhere it is the coarse minimum, an upper bound of an instant that is
    clean and not the closest.
    """
    n_pts = points.shape[1]
    coarse_idx = np.unique(np.concatenate([np.arange(0, n_pts, stride), [n_pts - 1]]))
    coarse = field(points[:, coarse_idx]).min(axis=1)
    lower = coarse - (stride // 2) * spacing_m
    refine = np.flatnonzero(lower < max(float(coarse.min(initial=np.inf)), 0.0))
    if refine.size:
        coarse[refine] = field(points[refine]).min(axis=1)
    return coarse


def inspect(plan: PlanData, dense_dt_s: float = 0.025) -> Inspection:
    """Dense samples of both vehicles and the tether, with their clearances."""
    t = plan.t_s
    n = int(np.ceil(t[-1] / dense_dt_s))
    td = np.unique(np.concatenate([np.linspace(0.0, t[-1], n + 1), t]))
    pos = {v: CubicHermiteSpline(t, plan.position[v], plan.velocity[v], axis=0)(td) for v in VEHICLES}
    world = plan.world
    body_obs, body_bed = {}, {}
    for v in VEHICLES:
        r = plan.limits[v].radius_m
        body_obs[v] = world.obstacle_distance(pos[v]) - r
        body_bed[v] = world.seabed.clearance(pos[v]) - r
    shapes = catenary_batch(pos["asv"] + plan.asv_attach_ned, pos["auv"] + plan.auv_attach_ned, plan.tether_length_m, CHECK_TETHER_POINTS)
    inner = shapes.points[:, 1:-1]
    # An over-stretched cable is drawn as its chord, whose points lie further apart.
    spacing = np.maximum(plan.tether_length_m, shapes.chord_m) / (CHECK_TETHER_POINTS - 1)
    tether_obs = _screened_min(inner, world.obstacle_distance, spacing)
    tether_bed = _screened_min(inner, world.seabed.clearance, spacing)
    sep = np.linalg.norm(pos["asv"] - pos["auv"], axis=1) - plan.limits["asv"].radius_m - plan.limits["auv"].radius_m
    return Inspection(td, pos, shapes.points, body_obs, body_bed, tether_obs, tether_bed, shapes.chord_m, sep)


def _runs(t_first: np.ndarray, t_last: np.ndarray, bad: np.ndarray, values: np.ndarray) -> list[tuple[float, float, int]]:
    """(start, end, index of the largest value) of each run of ``bad`` steps."""
    return [(float(t_first[a]), float(t_last[b]), a + int(np.argmax(values[a : b + 1]))) for a, b in _intervals(t_first, bad)]


def turn_curvature(position: np.ndarray, baseline_m: float = TURN_BASELINE_M) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal curvature [1/m] at each sample from the positions alone, and which samples have one.

    The circle through the sample and the samples ``baseline_m`` of horizontal travel
    before and after it (exact on a circle, the local mean curvature elsewhere). Samples
    without that much travel on both sides (at the ends) have none.
    """
    ne = position[:, :2]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ne, axis=0), axis=1))])
    idx = np.arange(len(s))
    lo = np.searchsorted(s, s - baseline_m, side="right") - 1
    hi = np.searchsorted(s, s + baseline_m, side="left")
    has = (lo >= 0) & (hi < len(s))
    kappa = np.zeros(len(s))
    i, a, b = idx[has], lo[has], hi[has]
    p, q, r = ne[a], ne[i], ne[b]
    u, w = q - p, r - p
    cross = np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])
    sides = np.linalg.norm(u, axis=1) * np.linalg.norm(r - q, axis=1) * np.linalg.norm(w, axis=1)
    kappa[has] = 2.0 * cross / np.maximum(sides, 1e-12)
    return kappa, has


def _limit_violations(plan: PlanData, v: str) -> list[Violation]:
    """Speed, total acceleration and turning from the positions; the velocity column against them."""
    out: list[Violation] = []
    lim = plan.limits[v]
    t = plan.t_s
    p = plan.position[v]
    vel = plan.velocity[v]
    dt = np.diff(t)
    step_velocity = np.diff(p, axis=0) / dt[:, None]
    speed = np.linalg.norm(step_velocity, axis=1)
    for a, b, i in _runs(t[:-1], t[1:], speed > lim.max_speed_m_s * SPEED_TOLERANCE, speed):
        out.append(Violation("speed", v, a, b, f"{speed[i]:.3f} m/s from the positions, limit {lim.max_speed_m_s:.3f} m/s"))
    column = np.linalg.norm(vel, axis=1)
    for a, b, i in _runs(t, t, column > lim.max_speed_m_s * SPEED_TOLERANCE, column):
        out.append(Violation("speed", v, a, b, f"{column[i]:.3f} m/s, limit {lim.max_speed_m_s:.3f} m/s"))
    if len(t) >= 3:
        h1, h2 = dt[:-1, None], dt[1:, None]
        accel_vec = 2.0 * (step_velocity[1:] - step_velocity[:-1]) / (h1 + h2)
        accel = np.linalg.norm(accel_vec, axis=1)
        for a, b, i in _runs(t[:-2], t[2:], accel > lim.max_accel_m_s2 * ACCEL_TOLERANCE, accel):
            out.append(Violation("accel", v, a, b, f"{accel[i]:.3f} m/s² from the positions, limit {lim.max_accel_m_s2:.3f} m/s²"))
    mismatch = np.linalg.norm(0.5 * (vel[1:] + vel[:-1]) - step_velocity, axis=1)
    for a, b, i in _runs(t[:-1], t[1:], mismatch > VELOCITY_TOLERANCE_M_S, mismatch):
        out.append(Violation("velocity", v, a, b, f"velocity column off the positions' derivative by {mismatch[i]:.3f} m/s (tolerance {VELOCITY_TOLERANCE_M_S} m/s)"))
    if lim.min_turn_radius_m > 0:
        kappa, _ = turn_curvature(p)
        limit = TURN_TOLERANCE / lim.min_turn_radius_m
        for a, b, i in _runs(t, t, kappa > limit, kappa):
            out.append(Violation("turn", v, a, b, f"turning radius {1.0 / kappa[i]:.3f} m, limit {lim.min_turn_radius_m:.3f} m"))
    return out


def _budget_checks(plan: PlanData, ins: Inspection, budget: UncertaintyBudget, add) -> BudgetMargins:
    """The budget's three checks on the dense samples; their violations through ``add``."""
    clearance = {}
    for v in VEHICLES:
        left = np.minimum(ins.body_obstacle_m[v], ins.body_seabed_m[v]) - budget.clearance_margin_m(v)
        clearance[v] = float(left.min())
        add("budget_clearance", v, left < 0, left,
            lambda i, v=v, left=left: f"body {-left[i]:.3f} m closer to an obstacle or the seabed than its budget ({budget.clearance_margin_m(v):.3f} m)")
    chord_vec = (ins.position["auv"] + plan.auv_attach_ned) - (ins.position["asv"] + plan.asv_attach_ned)
    length_left = plan.tether_length_m - budget.budgeted_chord_m(chord_vec)
    add("budget_tether_length", "tether", length_left < 0, length_left,
        lambda i: f"the budget covers ends {plan.tether_length_m - length_left[i]:.3f} m apart, tether is {plan.tether_length_m:.3f} m")
    inner = ins.tether_points[:, 1:-1]
    margins = budget.tether_point_margins_m(inner.shape[1] + 2)[1:-1]
    cable_left = (plan.world.clearance(inner) - margins).min(axis=1)
    add("budget_tether_clearance", "tether", cable_left < 0, cable_left,
        lambda i: f"cable {-cable_left[i]:.3f} m closer to an obstacle or the seabed than its budget")
    return BudgetMargins(budget, clearance, float(length_left.min()), float(cable_left.min()))


def check_plan(plan: PlanData, dense_dt_s: float = 0.025) -> CheckReport:
    """Every violation of the plan contract, merged into time intervals."""
    report = CheckReport()
    out = report.violations
    t = plan.t_s
    spacing = np.diff(t)
    if np.any(spacing > MAX_SAMPLE_SPACING_S + 1e-9):
        i = int(np.argmax(spacing))
        out.append(Violation("sampling", "plan", float(t[i]), float(t[i + 1]), f"samples {spacing[i]:.3f} s apart (at most {MAX_SAMPLE_SPACING_S} s)"))
    ins = inspect(plan, dense_dt_s)
    report.inspection = ins
    td = ins.t_s

    def add(kind: str, subject: str, bad: np.ndarray, values: np.ndarray, describe) -> None:
        for a, b in _intervals(td, bad):
            worst = a + int(np.argmin(values[a : b + 1]))
            out.append(Violation(kind, subject, float(td[a]), float(td[b]), describe(worst)))

    bounds = plan.world.bounds
    for v in VEHICLES:
        p = ins.position[v]
        r = plan.limits[v].radius_m
        inside = bounds.contains(p, margin_m=0.0)
        add("bounds", v, ~inside, np.zeros(len(td)), lambda i, p=p: f"at {np.round(p[i], 2).tolist()}, outside the bounds")
        add("collision", v, ins.body_obstacle_m[v] < 0, ins.body_obstacle_m[v],
            lambda i, v=v: f"body {-ins.body_obstacle_m[v][i]:.3f} m inside an obstacle")
        add("seabed", v, ins.body_seabed_m[v] < 0, ins.body_seabed_m[v],
            lambda i, v=v: f"body {-ins.body_seabed_m[v][i]:.3f} m into the seabed")
        del r
    surface = np.abs(ins.position["asv"][:, 2] - plan.position["asv"][0, 2]) > 1e-3
    add("surface", "asv", surface, -np.abs(ins.position["asv"][:, 2]), lambda i: f"ASV down {ins.position['asv'][i, 2]:.3f} m, not its surface value")
    add("separation", "plan", ins.separation_m < 0, ins.separation_m, lambda i: f"vehicles' bodies overlap by {-ins.separation_m[i]:.3f} m")
    over = ins.chord_m - plan.tether_length_m
    add("tether_length", "tether", over > 1e-6, -over, lambda i: f"ends {ins.chord_m[i]:.3f} m apart, tether is {plan.tether_length_m:.3f} m")
    add("tether_collision", "tether", ins.tether_obstacle_m < 0, ins.tether_obstacle_m, lambda i: f"{-ins.tether_obstacle_m[i]:.3f} m inside an obstacle")
    add("tether_seabed", "tether", ins.tether_seabed_m < 0, ins.tether_seabed_m, lambda i: f"{-ins.tether_seabed_m[i]:.3f} m below the seabed")
    if plan.uncertainty is not None and not plan.uncertainty.is_zero:
        report.budget = _budget_checks(plan, ins, plan.uncertainty, add)

    for v in VEHICLES:
        out.extend(_limit_violations(plan, v))

    for i, wt in enumerate(plan.waypoint_t_s):
        for v in VEHICLES:
            at = np.array([np.interp(wt, td, ins.position[v][:, a]) for a in range(3)])
            miss = float(np.linalg.norm(at - plan.waypoints[v][i]))
            if miss > WAYPOINT_TOLERANCE_M:
                out.append(Violation("sync", v, float(wt), float(wt), f"waypoint {i} missed by {miss:.3f} m"))
    if np.any(np.diff(plan.waypoint_t_s) < 0):
        out.append(Violation("sync", "plan", 0.0, float(t[-1]), "waypoint times go backwards"))
    out.sort(key=lambda v: (v.start_s, v.kind))
    return report
