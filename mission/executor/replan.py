"""Replanning during a mission: the planning core, run again from where the vehicles are.

A plan file holds everything the planner needs but the starts: the world (bounds, seabed,
obstacles), the tether, each vehicle's limits and which vehicle leads. ``replan`` turns it
back into a ``coralguide`` scenario whose starts are the vehicles' current estimates and
whose goals are the plan's goals (or the plan's starts, to return), plans it with the same
method, and returns the new, verified plan. An obstacle reported during the mission is added
to the world first. Starts are nudged inside the bounds and out of the planner's margin
around obstacles (a vehicle the current set beside one); the boat's is put on the surface.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Iterable

import numpy as np

from coralguide.obstacles import Obstacle
from coralguide.planfile import PlanData, parse_plan
from coralguide.planner import PlannerOptions, PlanningError, plan
from coralguide.scenario import Scenario, TetherSpec, VehicleTask
from coralguide.vehicles import VEHICLES
from coralguide.world import World
from mission.executor.plan_track import PlanTrack

_DEFAULT_RESOLUTION_M = 0.5
_DEFAULT_TETHER_CLEARANCE_M = 0.1
_DEFAULT_TURN_RADIUS_M = 1.0
_START_EXTRA_M = 0.05  # a new start this far beyond the planner's margin, so its first moves are clear
# A replan runs while the executor waits, the vehicles holding on their own: each search may expand
# this many nodes (the paper scenarios' searches that succeed take at most ~300; the planner's own
# limit, 200 000, let one failing search in a sea sweep run for over ten minutes of a loaded CPU).
REPLAN_MAX_EXPANSIONS = 5_000


def _inside(world: World, point: np.ndarray, margin_m: float) -> np.ndarray:
    b = world.bounds
    p = np.array(point, dtype=float)
    p[0] = min(max(p[0], b.north_m[0] + margin_m), b.north_m[1] - margin_m)
    p[1] = min(max(p[1], b.east_m[0] + margin_m), b.east_m[1] - margin_m)
    return p


def _clear_of_obstacles(world: World, point: np.ndarray, need_m: float, *, surface: bool, step_m: float = 0.05,
                        max_m: float = 3.0) -> np.ndarray:
    """``point`` moved straight away from what is nearest (up the clearance's gradient; level,
    for the boat) until it is ``need_m`` clear, at most ``max_m``: a vehicle that drifted inside
    the planner's margin starts its new plan just outside it (the search cannot leave a start
    inside it), and its approach leg there leads away from the obstacle."""
    p = np.array(point, dtype=float)
    axes = np.eye(3)[:2] if surface else np.eye(3)
    h = 0.02
    moved = 0.0
    while float(world.clearance(p[None])[0]) < need_m and moved < max_m:
        ahead, behind = np.split(world.clearance(np.concatenate([p + h * axes, p - h * axes])), 2)
        grad = axes.T @ (ahead - behind) / (2 * h)
        norm = float(np.linalg.norm(grad))
        if norm < 1e-6:
            break
        p += step_m * grad / norm
        moved += step_m
    return p


def scenario_from_plan(data: PlanData, starts: dict[str, np.ndarray], start_yaw_rad: dict[str, float],
                       goals: dict[str, np.ndarray] | None = None, extra_obstacles: Iterable[Obstacle] = ()) -> Scenario:
    """The scenario that replans ``data`` from ``starts`` to ``goals`` (default: the plan's goals)."""
    raw: dict[str, Any] = data.raw
    world = data.world
    obstacles = list(extra_obstacles)
    if obstacles:
        world = World(world.bounds, world.seabed, list(world.obstacles) + obstacles)
    goals = goals or {v: data.position[v][-1] for v in VEHICLES}
    tasks = {}
    for vehicle in VEHICLES:
        limits = data.limits[vehicle]
        raw_limits = raw.get("limits", {}).get(vehicle, {})
        # The planner's margin around obstacles, with the plan's uncertainty budget as it keeps it: a
        # start nudged only out of the bare margin is one the budgeted search refuses.
        budget = data.uncertainty.clearance_margin_m(vehicle) if data.uncertainty is not None else 0.0
        margin = limits.radius_m + limits.clearance_m
        start = _inside(world, starts[vehicle], margin)
        goal = np.array(goals[vehicle], dtype=float)
        if vehicle == "asv":
            start[2] = goal[2] = float(data.position["asv"][0][2])
        start = _inside(world, _clear_of_obstacles(world, start, margin + budget + _START_EXTRA_M, surface=vehicle == "asv"), margin)
        tasks[vehicle] = VehicleTask(
            start_ned=tuple(float(x) for x in start), goal_ned=tuple(float(x) for x in goal),
            start_yaw_rad=float(start_yaw_rad.get(vehicle, 0.0)), goal_yaw_rad=None,
            max_speed_m_s=limits.max_speed_m_s, max_accel_m_s2=limits.max_accel_m_s2,
            clearance_m=limits.clearance_m, radius_m=limits.radius_m,
            min_turn_radius_m=float(raw_limits.get("min_turn_radius", _DEFAULT_TURN_RADIUS_M if vehicle == "asv" else 0.0)),
        )
    tether_raw = raw.get("tether", {})
    tether = TetherSpec(
        length_m=data.tether_length_m,
        asv_attach_ned=tuple(float(x) for x in data.asv_attach_ned),
        auv_attach_ned=tuple(float(x) for x in data.auv_attach_ned),
        clearance_m=float(tether_raw.get("clearance_m", _DEFAULT_TETHER_CLEARANCE_M)),
        lumped_points=int(data.lumped_points),
    )
    resolution = float(raw.get("resolution_m", raw.get("planner", {}).get("resolution_m", _DEFAULT_RESOLUTION_M)))
    return Scenario(
        name=f"{data.scenario or 'plan'}-replan", source=f"replan of {data.source}", origin=data.origin, world=world,
        resolution_m=resolution, tether=tether, asv=tasks["asv"], auv=tasks["auv"], first_vehicle=data.first_vehicle,
        asv_vehicle=data.asv_vehicle,
    )


# The surface vehicle pivots on the spot (a skid-steered BlueBoat, a vectored BlueROV2), though it is
# planned as nonholonomic: when no plan leaves its heading now (its bow at an obstacle, every forward
# arc blocked), the replan tries it turned by these.
_BOAT_PIVOTS_RAD = (math.pi / 2, -math.pi / 2, math.pi, math.pi / 4, -math.pi / 4, 3 * math.pi / 4, -3 * math.pi / 4)


def replan(data: PlanData, starts: dict[str, np.ndarray], start_yaw_rad: dict[str, float], *,
           goals: dict[str, np.ndarray] | None = None, extra_obstacles: Iterable[Obstacle] = (), plan_id: int = 1) -> PlanData:
    """A new verified plan from ``starts``; raises the planner's ``PlanningError`` (a SourcedError)
    if none exists from the boat's heading now nor from any of its pivots."""
    boat_yaw = float(start_yaw_rad.get("asv", 0.0))
    first_error: PlanningError | None = None
    for pivot in (0.0, *_BOAT_PIVOTS_RAD):
        scenario = scenario_from_plan(data, starts, {**start_yaw_rad, "asv": boat_yaw + pivot}, goals, extra_obstacles)
        try:
            # The flown plan's uncertainty budget holds for its replans too (the vehicles' beliefs are no better);
            # no diagnosis of a budget that cannot be met: it plans again and again while the executor waits.
            result = plan(scenario, PlannerOptions(first_vehicle=data.first_vehicle, uncertainty=data.uncertainty, diagnose_budget=False,
                                                   max_expansions=REPLAN_MAX_EXPANSIONS))
        except PlanningError as exc:
            first_error = first_error or exc
            continue
        result.plan["replan"] = {"plan_id": plan_id, "from": data.source, "boat_pivot_deg": round(math.degrees(pivot))}
        return parse_plan(result.plan, f"{data.source} (replan {plan_id})")
    assert first_error is not None
    raise first_error


def yaw_or(value: float | None, fallback: float) -> float:
    return fallback if value is None or not math.isfinite(value) else float(value)


def replanned_track(track: PlanTrack, estimates: dict, why: str, report: Callable[..., None], *,
                    goals: dict[str, np.ndarray] | None = None, extra_obstacles: Iterable[Obstacle] = ()) -> PlanTrack | None:
    """The next plan (``track``'s id + 1) from the vehicles' ``estimates``, reported as events
    (``report(kind, text, level, **data)``: a ``replan`` event counts it, RFRQ); None when a
    vehicle has no estimate or the planner finds no plan (reported, the mission holds)."""
    if any(estimates[v] is None for v in VEHICLES):
        return None
    starts = {v: np.asarray(estimates[v].position_ned, dtype=float) for v in VEHICLES}
    yaws = {v: yaw_or(estimates[v].yaw_rad, track.start_yaw(v)) for v in VEHICLES}
    plan_id = track.plan_id + 1
    report("info", f"replanning ({why})", "warning", plan_id=plan_id)
    try:
        data = replan(track.plan, starts, yaws, goals=goals, extra_obstacles=extra_obstacles, plan_id=plan_id)
    except Exception as exc:  # noqa: BLE001 - the planner's error is reported, the mission holds
        report("info", f"replan failed: {exc}", "error", plan_id=plan_id)
        return None
    new = PlanTrack(data, plan_id)
    report("replan", f"plan {plan_id} ({why}): {new.duration_s:.1f} s, {new.waypoint_count} waypoints", "info", plan_id=plan_id, plan=data.raw)
    return new


def strayed_from_plan(points: dict, estimates: dict, limit_m: float | None) -> str | None:
    """Which vehicle is more than ``limit_m`` from its plan point, in words (None: neither, or no limit)."""
    if limit_m is None:
        return None
    for v in VEHICLES:
        e = estimates[v]
        if e is not None and e.position_ned is not None:
            distance = float(np.linalg.norm(np.asarray(e.position_ned) - points[v].position_ned))
            if distance > limit_m:
                return f"{v} {distance:.1f} m from its plan"
    return None
