"""The CoralGuide planner: Algorithm 1 end to end, and the paper's A* ablation baseline.

``plan(scenario)`` runs, for the first vehicle (``--first``) and then the second:

1. A* for the first vehicle (``search``), with the clearance, depth and tether-reach
   heuristics; tether-aware coordinated A* for the second (``pairing``);
2. shortcuts and smoothing into one C2 curve per vehicle (``smoothing``, ``path``):
   continuous-curvature Bezier corners for the AUV, curvature averaging for the boat
   (whose turning radius the search keeps, with ``TURN_RADIUS_MARGIN`` in reserve);
3. trapezoidal timing and synchronization (eqs. 2-4, ``timing``) and the
   optimization of J over the synchronized knots (``optimize``, on the reference
   progress of ``progress``);
4. the synchronization as one C2 curve of both vehicles' progress (``coordination``),
   one time-optimal C2 clock along it within every speed and total-acceleration limit
   (``warp``), and sampling every 0.1 s (``trajectory``);

then verifies the result with the same checker as ``coralguide check``. A plan that
fails the check is re-planned with wider margins; one that still fails is refused.

With an uncertainty budget (``PlannerOptions.uncertainty`` or the scenario's
``[uncertainty]``; ``coralguide.uncertainty``) every vehicle's clearance is widened by k times
its sigma, the tether's chord limit holds for the chord the budget covers in the truth and its
cable keeps each point's share of the errors clear; the plan file records the budget and the
check verifies against it. Where no plan exists with the budget, ``budget_diagnosis`` says
what is too tight by how much and the largest k that plans: the fixed starts and goals are
measured before any search, in closed form.
The core reads no clock: pass a ``stopwatch`` (e.g. ``time.perf_counter``) to get
computation times in the metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from coralguide import __version__
from coralguide.astar import SearchFailed
from coralguide.baseline import baseline_trajectory
from coralguide.constraints import TetherConstraint, VehicleConstraint
from coralguide.coordination import CoordinationPath
from coralguide.errors import SourcedError
from coralguide.grid import ClearanceLattice
from coralguide.metrics import plan_metrics
from coralguide.motion import ArcMotion, CostWeights, GridMotion, segment_points
from coralguide.optimize import OptimizationSettings, optimize_progress
from coralguide.pairing import Pairing, PairingSettings, pair_follower
from coralguide.path import SmoothPath
from coralguide.planfile import FORMAT, VERSION, PlanData, parse_plan, to_json_safe
from coralguide.scenario import Scenario
from coralguide.search import PathResult, TetherReach, search_path
from coralguide.smoothing import arc_lengths, blend_corners, shortcut, smooth_heading
from coralguide.timing import VehiclePath, synchronize, trapezoid_time
from coralguide.trajectory import Trajectory, interpolated_yaw, path_yaw, sample_motion, sample_times
from coralguide.uncertainty import UncertaintyBudget
from coralguide.vehicles import VEHICLES
from coralguide.verify import CheckReport, check_plan
from coralguide.warp import TimeWarp, WarpSettings, shared_warp

# The boat's search turns no tighter than this many times its minimum turning radius,
# so that the curvature smoothing (whose end-drift correction bends the path by up to
# a few per cent) stays within the radius. Where no pairing exists with the reserves
# (this one, and the tether's slack) within RESERVED_EXPANSIONS, the plan is searched
# again without them.
TURN_RADIUS_MARGIN = 1.05
RESERVED_EXPANSIONS = 600


class PlanningError(SourcedError, RuntimeError):
    """No acceptable plan, with the scenario field to change and how."""


@dataclass(frozen=True)
class PlannerOptions:
    """Planner settings; the defaults are the CoralGuide method as evaluated."""

    first_vehicle: str | None = None  # None: the scenario's choice
    baseline: bool = False  # the paper's ablation row (plain A*, no pairing/sync/optimization)
    sample_dt_s: float = 0.1
    weights: CostWeights = field(default_factory=CostWeights)
    pairing: PairingSettings = field(default_factory=PairingSettings)
    optimization: OptimizationSettings = field(default_factory=OptimizationSettings)
    warp: WarpSettings = field(default_factory=WarpSettings)
    boat_window_m: float = 0.5  # half-width of the boat's curvature averaging [m]
    coordination_blend_m: float = 0.3  # largest corner blend of the coordination path [m of progress]
    # Planning margin on the tether: attachment points at most ``tether_slack_ratio`` of
    # its length apart (the check allows the whole length), or a little more than the
    # start and goal pairs themselves need, and never more than ``tether_max_chord_ratio``;
    # where no pairing keeps that, the plan is made with the maximum. Slack in reserve
    # for the tracking errors of the vehicles that fly the plan.
    tether_slack_ratio: float = 0.90
    tether_max_chord_ratio: float = 0.95
    heuristic_weight: float = 2.5
    retries: int = 2  # re-plans with wider margins if the check fails
    # Position uncertainty to budget for (coralguide.uncertainty); None: the scenario's
    # [uncertainty] section, if it has one. A zero budget plans as without one.
    uncertainty: UncertaintyBudget | None = None
    # Where no plan exists with the budget, say what is too tight by how much and the largest k
    # that plans (``budget_diagnosis``: several more plans, seconds to minutes on a loaded machine).
    # False: only that none exists, and why the search failed (a replan in flight cannot wait).
    diagnose_budget: bool = True
    # Expansions of each vehicle's lattice search before it gives up (``search.search_path``): the
    # paper scenarios' searches that find a path take at most a few hundred; one that cannot,
    # with its boat headings and budget margins, may take minutes to exhaust this.
    max_expansions: int = 200_000


@dataclass
class PlanResult:
    """A verified plan: the plan-file dict, its parsed form, check report and metrics."""

    plan: dict[str, Any]
    data: PlanData
    report: CheckReport
    metrics: dict[str, Any]
    attempts: int


class _Clock:
    def __init__(self, stopwatch: Callable[[], float] | None) -> None:
        self._sw = stopwatch
        self.spent: dict[str, float] = {}

    def measure(self, name: str, fn: Callable[[], Any]) -> Any:
        if self._sw is None:
            return fn()
        t0 = self._sw()
        out = fn()
        self.spent[name] = self.spent.get(name, 0.0) + self._sw() - t0
        return out


@dataclass
class _Setup:
    """Per-attempt constraints and motion models."""

    scenario: Scenario
    lattice: ClearanceLattice
    constraints: dict[str, VehicleConstraint]
    tether: TetherConstraint
    motions: dict[str, GridMotion | ArcMotion]
    starts: dict[str, Any]
    pairing: PairingSettings


def active_budget(scenario: Scenario, options: PlannerOptions) -> UncertaintyBudget | None:
    """The budget a plan is made with: the options', else the scenario's; None when zero and
    for the baseline (the paper's plain A*, which knows no margins)."""
    if options.baseline:
        return None
    budget = options.uncertainty if options.uncertainty is not None else scenario.uncertainty
    return None if budget is None or budget.is_zero else budget


def end_chords_ned(scenario: Scenario) -> dict[str, np.ndarray]:
    """The tether's chord (ROV attachment minus boat attachment, NED) at the start and goal."""
    t = scenario.tether
    return {
        key: np.add(getattr(scenario.auv, key), t.auv_attach_ned) - np.add(getattr(scenario.asv, key), t.asv_attach_ned)
        for key in ("start_ned", "goal_ned")
    }


def _planning_chord_ratio(scenario: Scenario, options: PlannerOptions, budget: UncertaintyBudget | None = None) -> float:
    """The share of the tether's length the plan keeps the attachment points within (with a
    budget: the chord the budget covers, ``UncertaintyBudget.budgeted_chord_m``)."""
    t = scenario.tether
    if budget is None:
        ends = [float(np.linalg.norm(c)) for c in end_chords_ned(scenario).values()]
    else:
        # The chord whose reserve (1 - ratio) L, in quadrature with the budget's margin, the
        # ends leave: L - sqrt(left^2 - margin^2), left = L - the budgeted chord without margin.
        ends = []
        for c in end_chords_ned(scenario).values():
            bare_m, margin_m = budget.chord_terms_m(c)
            bare, margin = float(bare_m[0]), float(margin_m[0])
            left = t.length_m - bare
            ends.append(t.length_m - math.sqrt(left**2 - margin**2) if left > margin else t.length_m)
    needed = max(ends) / t.length_m + 0.02
    return min(options.tether_max_chord_ratio, max(options.tether_slack_ratio, needed))


def _setup(scenario: Scenario, options: PlannerOptions, widen_m: float, turn_margin: float = TURN_RADIUS_MARGIN, chord_ratio: float | None = None) -> _Setup:
    world = scenario.world
    budget = active_budget(scenario, options)
    constraints = {
        v: VehicleConstraint(world, scenario.task(v).radius_m, scenario.task(v).clearance_m + widen_m, surface=v == "asv")
        for v in VEHICLES
    }
    if budget is not None:
        constraints = {v: replace(c, clearance_m=c.clearance_m + budget.clearance_margin_m(v)) for v, c in constraints.items()}
    base = scenario.tether_constraint()
    ratio = _planning_chord_ratio(scenario, options, budget) if chord_ratio is None else chord_ratio
    tether = replace(base, clearance_m=base.clearance_m + 1.5 * widen_m, max_chord_ratio=ratio)
    if budget is not None:
        tether = replace(tether, budget=budget)
    cap = max(c.required_m for c in constraints.values()) + options.weights.influence_m + 1.0
    lattice = ClearanceLattice(world, scenario.resolution_m, cap_m=cap)
    auv = scenario.auv
    motions: dict[str, GridMotion | ArcMotion] = {
        "auv": GridMotion(lattice, constraints["auv"], np.array(auv.start_ned), min_down_m=auv.radius_m, weights=options.weights),
        "asv": ArcMotion(constraints["asv"], scenario.resolution_m, turn_margin * scenario.asv.min_turn_radius_m, weights=options.weights),
    }
    starts = {"auv": "start", "asv": (scenario.asv.start_ned[0], scenario.asv.start_ned[1], scenario.asv.start_yaw_rad)}
    pairing = options.pairing
    if chord_ratio is None or turn_margin != 1.0:
        # With the reserves, a pairing that needs many more expansions than usual is
        # given up early: the plan is then made without them (and the full budget).
        pairing = replace(pairing, min_expansions=min(pairing.min_expansions, RESERVED_EXPANSIONS), expansions_per_waypoint=min(pairing.expansions_per_waypoint, 20))
    return _Setup(scenario, lattice, constraints, tether, motions, starts, pairing)


def _reach(scenario: Scenario, leader: str, chord_ratio: float) -> TetherReach:
    """Horizontal reach of the tether around the second vehicle's corridor."""
    follower = "auv" if leader == "asv" else "asv"
    auv = scenario.auv
    depth = max(auv.start_ned[2], auv.goal_ned[2]) + scenario.tether.auv_attach_ned[2] - scenario.tether.asv_attach_ned[2]
    chord = chord_ratio * scenario.tether.length_m
    reach = math.sqrt(max(chord**2 - depth**2, 0.25))
    task = scenario.task(follower)
    corridor = np.array([task.start_ned, task.goal_ned], float)
    if leader == "asv":
        # The water column the cable hangs through, down to the AUV's working depth.
        column = tuple(np.linspace(0.5, max(depth, 0.5), 4).tolist())
        return TetherReach(corridor, reach, world=scenario.world, cable_depths_m=column)
    return TetherReach(corridor, reach)


def _search(setup: _Setup, vehicle: str, reach: TetherReach | None, options: PlannerOptions) -> PathResult:
    task = setup.scenario.task(vehicle)
    try:
        return search_path(
            setup.motions[vehicle],
            setup.starts[vehicle],
            np.array(task.goal_ned),
            goal_yaw_rad=task.goal_yaw_rad if vehicle == "asv" else None,
            reach=reach,
            heuristic_weight=options.heuristic_weight,
            max_expansions=options.max_expansions,
        )
    except SearchFailed as exc:
        raise PlanningError(
            setup.scenario.source,
            f"{vehicle}.goal_ned",
            f"unreachable from {vehicle}.start_ned ({exc}); move the goal out of enclosed space, lower the "
            f"clearance or the ASV's turning radius, or refine resolution_m",
        ) from None


def _smooth_auv_leader(setup: _Setup, nodes: np.ndarray) -> SmoothPath:
    """Shortcut then blend the first vehicle's lattice path (AUV: holonomic)."""
    c = setup.constraints["auv"]
    step = setup.lattice.res / 2.0

    def straight_ok(i: int, j: int) -> bool:
        return bool(c.ok(segment_points(nodes[i], nodes[j], step), extra_m=step / 2).all())

    kept = nodes[shortcut(len(nodes), straight_ok)]
    return blend_corners(kept, lambda pts: bool(c.ok(pts, extra_m=0.06).all()))


def _smooth_boat(setup: _Setup, points: np.ndarray, path_ok, options: PlannerOptions) -> SmoothPath:
    """The boat's searched arcs as one C2 path within its turning radius."""
    task = setup.scenario.asv
    c = setup.constraints["asv"]

    def ok(path: SmoothPath, samples: np.ndarray) -> bool:
        return bool(c.ok(samples, extra_m=0.02).all()) and path_ok(path)

    radius = task.min_turn_radius_m
    return smooth_heading(
        points,
        task.start_yaw_rad,
        task.goal_yaw_rad,
        ok,
        max_curvature=1.0 / radius if radius > 0 else np.inf,
        window_m=options.boat_window_m,
    )


def _pairs_ok(setup: _Setup, leader: str, lead_pts: np.ndarray, foll_pts: np.ndarray, min_sep: float) -> np.ndarray:
    apart = np.linalg.norm(lead_pts - foll_pts, axis=1) >= min_sep
    if leader == "asv":
        return apart & setup.tether.ok(lead_pts, foll_pts)
    return apart & setup.tether.ok(foll_pts, lead_pts)


def _follower_path(setup: _Setup, leader: str, lead_wp: np.ndarray, pairing: Pairing, options: PlannerOptions) -> tuple[SmoothPath, np.ndarray]:
    """The second vehicle's C2 path and the arc position of each synchronized step."""
    follower = "auv" if leader == "asv" else "asv"
    pts = pairing.follower_points
    lead_at = lead_wp[pairing.leader_index]
    lead_mid = 0.5 * (lead_at[:-1] + lead_at[1:])
    lead_pairs = np.concatenate([lead_at, lead_mid])
    min_sep = options.pairing.min_separation_m

    def pairs_ok_on(path: SmoothPath, sync_s: np.ndarray) -> bool:
        on_path = path.position(sync_s)
        mids = path.position(0.5 * (sync_s[:-1] + sync_s[1:]))
        return bool(_pairs_ok(setup, leader, lead_pairs, np.concatenate([on_path, mids]), min_sep).all())

    if follower == "asv":
        pieces = [pts[:1]]
        sync_s = [0.0]
        for a, g in zip(pts[:-1], pairing.follower_geometry):
            seg = np.concatenate([a[None], g])
            sync_s.append(sync_s[-1] + float(np.linalg.norm(np.diff(seg, axis=0), axis=1).sum()))
            pieces.append(g)
        raw_curve = np.concatenate(pieces)
        raw_sync = np.array(sync_s)
        total = max(float(raw_sync[-1]), 1e-9)

        def boat_sync(path: SmoothPath) -> np.ndarray:
            # Curvature averaging keeps arc length: the steps map by their share of it.
            return raw_sync / total * path.length_m

        path = _smooth_boat(setup, raw_curve, lambda p: pairs_ok_on(p, boat_sync(p)), options)
        return path, boat_sync(path)

    c = setup.constraints["auv"]
    step = setup.lattice.res / 2.0

    def linear(i: int, j: int) -> np.ndarray:
        f = (np.arange(i, j + 1) - i) / (j - i)
        return pts[i] + f[:, None] * (pts[j] - pts[i])

    def straight_ok(i: int, j: int) -> bool:
        if not c.ok(segment_points(pts[i], pts[j], step), extra_m=step / 2).all():
            return False
        line = linear(i, j)
        mids = 0.5 * (line[:-1] + line[1:])
        return bool(_pairs_ok(setup, leader, np.concatenate([lead_at[i : j + 1], lead_mid[i:j]]), np.concatenate([line, mids]), min_sep).all())

    kept = shortcut(len(pts), straight_ok)
    new_pts = pts.copy()
    for i, j in zip(kept[:-1], kept[1:]):
        new_pts[i : j + 1] = linear(i, j)
    poly = new_pts[kept]
    poly_s = arc_lengths(poly)
    sync = np.empty(len(pts))
    for n_k, (i, j) in enumerate(zip(kept[:-1], kept[1:])):
        f = (np.arange(i, j + 1) - i) / (j - i)
        sync[i : j + 1] = poly_s[n_k] + f * (poly_s[n_k + 1] - poly_s[n_k])
    # Blends as large as stay clear and keep every pair feasible; smaller ones if not.
    path = sync_s = None
    for max_delta in (1.0, 0.3, 0.1):
        path = blend_corners(poly, lambda p: bool(c.ok(p, extra_m=0.06).all()), max_delta_m=max_delta)
        sync_s = path.from_source(sync)
        sync_s[0], sync_s[-1] = 0.0, path.length_m
        if pairs_ok_on(path, sync_s):
            break
    assert path is not None and sync_s is not None
    return path, sync_s


def _time_synchronized(paths: dict[str, VehiclePath], options: PlannerOptions) -> tuple[TimeWarp, CoordinationPath, dict[str, Any]]:
    """Eqs. 2-4 and the J optimization of the knots, the coordination path, the shared clock."""
    sync = synchronize([paths[v] for v in VEHICLES])
    knots = sync.knot_times_s
    info: dict[str, Any] = {}
    values = []
    for v in VEHICLES:
        res = optimize_progress(knots, paths[v].sync_s, options.optimization)
        values.append(res.knot_values_m)
        info[v] = {"J_before": res.cost_before, "J_after": res.cost_after, "optimized": res.success}
    coord = CoordinationPath(np.stack(values), max_blend_m=options.coordination_blend_m)
    warp = shared_warp([paths[v] for v in VEHICLES], coord, options.warp)
    info["sync_time_s"] = float(knots[-1])
    return warp, coord, info


def _assemble(scenario: Scenario, leader: str, traj: Trajectory, extra: dict[str, Any], budget: UncertaintyBudget | None = None) -> dict[str, Any]:
    w = scenario.world
    budget_field = {} if budget is None else {"uncertainty": budget.to_dict()}
    return to_json_safe(
        {
            "format": FORMAT,
            "version": VERSION,
            "scenario": scenario.name,
            "frame": "local_ned",
            "origin": scenario.origin.as_dict(),
            "bounds": {"north": list(w.bounds.north_m), "east": list(w.bounds.east_m), "down": [0.0, w.bounds.max_depth_m]},
            "seabed": w.seabed.to_dict(),
            "tether": {
                "length_m": scenario.tether.length_m,
                "asv_attach": list(scenario.tether.asv_attach_ned),
                "auv_attach": list(scenario.tether.auv_attach_ned),
                "lumped_points": scenario.tether.lumped_points,
            },
            "first_vehicle": leader,
            "asv_vehicle": scenario.asv_vehicle,
            "limits": {
                v: {
                    "max_speed": scenario.task(v).max_speed_m_s,
                    "max_accel": scenario.task(v).max_accel_m_s2,
                    "clearance": scenario.task(v).clearance_m,
                    "radius": scenario.task(v).radius_m,
                    **({"min_turn_radius": scenario.task(v).min_turn_radius_m} if v == "asv" else {}),
                }
                for v in VEHICLES
            },
            "t": traj.t_s,
            "vehicles": {v: {"position": traj.position[v], "velocity": traj.velocity[v], "yaw": traj.yaw[v]} for v in VEHICLES},
            "waypoints": [
                {"t": float(tw), "asv": traj.waypoints["asv"][i], "auv": traj.waypoints["auv"][i]} for i, tw in enumerate(traj.waypoint_t_s)
            ],
            "obstacles": [o.to_dict() for o in w.obstacles],
            "metrics": {},
            "planner": {"name": "coralguide", "version": __version__, **extra},
            **budget_field,
        }
    )


def _coralguide_trajectory(setup: _Setup, leader: str, options: PlannerOptions, clock: _Clock) -> tuple[Trajectory, dict[str, Any]]:
    scenario = setup.scenario
    follower = "auv" if leader == "asv" else "asv"
    res = scenario.resolution_m

    def lead_path() -> tuple[SmoothPath, np.ndarray, np.ndarray]:
        found = _search(setup, leader, _reach(scenario, leader, setup.tether.max_chord_ratio), options)
        if leader == "auv":
            curve = _smooth_auv_leader(setup, found.nodes)
        else:
            curve = _smooth_boat(setup, found.points, lambda p: True, options)
        count = max(1, int(math.ceil(curve.length_m / res)))
        wp_s = np.linspace(0.0, curve.length_m, count + 1)
        return curve, curve.position(wp_s), wp_s

    lead_curve, lead_wp, lead_wp_s = clock.measure(f"C{leader.upper()}", lead_path)
    ftask = scenario.task(follower)

    def follow() -> tuple[Pairing, np.ndarray, np.ndarray]:
        try:
            pairing = pair_follower(
                lead_wp,
                scenario.task(leader).max_speed_m_s,
                setup.motions[follower],
                setup.starts[follower],
                np.array(ftask.goal_ned),
                ftask.max_speed_m_s,
                setup.tether,
                leader_is_asv=leader == "asv",
                follower_goal_yaw_rad=ftask.goal_yaw_rad if follower == "asv" else None,
                settings=setup.pairing,
            )
        except SearchFailed as exc:
            # Tell an unreachable goal apart from a tether that cannot follow.
            _search(setup, follower, None, options)
            other = follower
            raise PlanningError(
                scenario.source,
                "tether.length_m",
                f"the {follower.upper()} cannot follow the {leader.upper()}'s path with the tether clear ({exc}); "
                f"try --first {other}, a longer tether, or goals closer together",
            ) from None
        curve, sync_s = _follower_path(setup, leader, lead_wp, pairing, options)
        return pairing, curve, sync_s

    pairing, foll_curve, foll_sync = clock.measure(f"C{follower.upper()}", follow)

    def timed() -> tuple[Trajectory, dict[str, Any]]:
        lead_sync = np.minimum(lead_wp_s[pairing.leader_index], lead_curve.length_m)
        paths = {
            leader: VehiclePath(leader, lead_curve, lead_sync, scenario.task(leader).max_speed_m_s, scenario.task(leader).max_accel_m_s2),
            follower: VehiclePath(follower, foll_curve, foll_sync, ftask.max_speed_m_s, ftask.max_accel_m_s2),
        }
        warp, coord, info = _time_synchronized(paths, options)
        t = sample_times(warp.duration_s, options.sample_dt_s)
        knot_t = warp.time_at(coord.knot_sigma)
        knot_t[0], knot_t[-1] = 0.0, warp.duration_s
        pos, vel, yaw, wps = {}, {}, {}, {}
        s_at = {}
        for i, v in enumerate(VEHICLES):
            m = sample_motion(paths[v], coord, i, warp, t)
            pos[v], vel[v], s_at[v] = m.position, m.velocity, m.s_m
            wps[v] = sample_motion(paths[v], coord, i, warp, knot_t).position
        pos["asv"][:, 2] = 0.0
        vel["asv"][:, 2] = 0.0
        wps["asv"][:, 2] = 0.0
        yaw["asv"] = path_yaw(paths["asv"], s_at["asv"], scenario.asv.start_yaw_rad)
        yaw["auv"] = interpolated_yaw(s_at["auv"] / max(paths["auv"].length_m, 1e-9), scenario.auv.start_yaw_rad, scenario.auv.goal_yaw_rad)
        info["expansions"] = {"pairing": pairing.expansions}
        info["synchronized_waypoints"] = len(knot_t)
        return Trajectory(t, pos, vel, yaw, knot_t, wps), info

    traj, info = clock.measure("CTRAJ", timed)
    return traj, info


def _baseline_trajectory(setup: _Setup, leader: str, options: PlannerOptions, clock: _Clock) -> tuple[Trajectory, dict[str, Any]]:
    scenario = setup.scenario
    follower = "auv" if leader == "asv" else "asv"
    found = {}
    found[leader] = clock.measure(f"C{leader.upper()}", lambda: _search(setup, leader, _reach(scenario, leader, setup.tether.max_chord_ratio), options))
    found[follower] = clock.measure(f"C{follower.upper()}", lambda: _search(setup, follower, None, options))

    def timed() -> tuple[Trajectory, dict[str, Any]]:
        limits = {v: (scenario.task(v).max_speed_m_s, scenario.task(v).max_accel_m_s2) for v in VEHICLES}
        start_yaw = {v: scenario.task(v).start_yaw_rad for v in VEHICLES}
        return baseline_trajectory({v: found[v] for v in VEHICLES}, limits, start_yaw, options.sample_dt_s), {"baseline": True}

    return clock.measure("CTRAJ", timed)


def plan(scenario: Scenario, options: PlannerOptions = PlannerOptions(), stopwatch: Callable[[], float] | None = None) -> PlanResult:
    """Plan both vehicles for ``scenario``; raises ``PlanningError`` when it cannot.

    A CoralGuide plan always passes ``check_plan`` (against its uncertainty budget, if it has
    one); the baseline is returned as it is, violations and all (that is what it is for).
    Where no plan exists with the budget, the error (field ``uncertainty``) says what is too
    tight by how much and the largest k that plans (``budget_diagnosis``).
    """
    leader = options.first_vehicle or scenario.first_vehicle
    if leader not in VEHICLES:
        raise PlanningError(scenario.source, "first_vehicle", f"must be 'asv' or 'auv', got {leader!r}")
    budget = active_budget(scenario, options)
    if budget is not None:
        from coralguide.budget_diagnosis import ends_reason

        reason = ends_reason(scenario, options, budget)
        if reason is not None:  # no search can move a start or a goal
            raise PlanningError(scenario.source, "uncertainty", reason)
    try:
        return _plan(scenario, options, leader, stopwatch)
    except PlanningError as exc:
        if budget is None or not options.diagnose_budget:
            raise
        from coralguide.budget_diagnosis import search_reason

        reason = search_reason(scenario, options, budget, exc, _plan_ok)
        if reason is None:
            raise
        raise PlanningError(scenario.source, "uncertainty", reason) from None


def _plan_ok(scenario: Scenario, options: PlannerOptions) -> PlanResult | None:
    """The plan of ``scenario`` with ``options``, None if there is none (for the budget diagnosis)."""
    try:
        return _plan(scenario, options, options.first_vehicle or scenario.first_vehicle, None)
    except PlanningError:
        return None


def _plan(scenario: Scenario, options: PlannerOptions, leader: str, stopwatch: Callable[[], float] | None) -> PlanResult:
    budget = active_budget(scenario, options)
    last_report: CheckReport | None = None
    attempts = options.retries + 1 if not options.baseline else 1
    for attempt in range(attempts):
        clock = _Clock(stopwatch)
        setup = _setup(scenario, options, widen_m=0.1 * attempt)
        build = _baseline_trajectory if options.baseline else _coralguide_trajectory
        try:
            traj, info = build(setup, leader, options, clock)
        except PlanningError as exc:
            if exc.field != "tether.length_m" or options.baseline:
                raise
            # Without the reserves (the boat's wider search turns, the tether's slack).
            clock = _Clock(stopwatch)
            relaxed = _setup(scenario, options, widen_m=0.1 * attempt, turn_margin=1.0, chord_ratio=options.tether_max_chord_ratio)
            traj, info = build(relaxed, leader, options, clock)
            info["reserves"] = False
        info["attempt"] = attempt + 1
        plan_dict = _assemble(scenario, leader, traj, info, budget)
        data = parse_plan(plan_dict, f"<plan of {scenario.name}>")
        report = check_plan(data)
        if report.ok or options.baseline:
            metrics = plan_metrics(data, report)
            for key in ("CASV", "CAUV", "CTRAJ"):
                metrics[key] = clock.spent.get(key) if stopwatch is not None else None
            if stopwatch is not None:
                metrics["CTOTAL"] = sum(clock.spent.values())
            plan_dict["metrics"] = to_json_safe(metrics)
            data.metrics = plan_dict["metrics"]
            return PlanResult(plan_dict, data, report, plan_dict["metrics"], attempt + 1)
        last_report = report
    assert last_report is not None
    first = "; ".join(str(v) for v in last_report.violations[:3])
    raise PlanningError(scenario.source, "(plan)", f"no plan passed verification after {attempts} attempts: {first}")


__all__ = ["PlanResult", "PlannerOptions", "PlanningError", "active_budget", "plan", "trapezoid_time"]
