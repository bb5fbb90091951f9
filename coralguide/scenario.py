"""Scenario files (TOML): the world, the tether and both vehicles' tasks and limits.

A scenario is refused, with a ``ScenarioError`` naming the file, the field and what
to change, when it has an unknown field or a value of the wrong type, when a start
or goal lies outside the bounds or too close to an obstacle or the seabed, or when
the tether cannot join the vehicles at the start or the goal. The format is
documented field by field in docs/formats.md and by the built-in scenarios in
``coralguide/scenarios/``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from coralguide.errors import SourcedError
from coralguide.constraints import TetherConstraint, VehicleConstraint
from coralguide.geodesy import GeoPoint
from coralguide.obstacles import Obstacle, obstacle_from_dict
from coralguide.platforms import ASV_PLATFORMS, DEFAULT_ASV_PLATFORM, SURFACE_LIMITS, UNDERWATER_LIMITS, check_asv_platform
from coralguide.uncertainty import UncertaintyBudget, UncertaintyError, budget_from_table
from coralguide.vehicles import VEHICLES
from coralguide.world import Bounds, Seabed, World


class ScenarioError(SourcedError, ValueError):
    """A scenario that cannot be planned, with where and why."""


@dataclass(frozen=True)
class VehicleTask:
    """One vehicle's start, goal and limits.

    Positions are NED metres relative to the origin; yaw is radians, 0 = north,
    positive clockwise seen from above. ``goal_yaw_rad`` None means any heading.
    """

    start_ned: tuple[float, float, float]
    goal_ned: tuple[float, float, float]
    start_yaw_rad: float
    goal_yaw_rad: float | None
    max_speed_m_s: float
    max_accel_m_s2: float
    clearance_m: float
    radius_m: float
    min_turn_radius_m: float = 0.0


@dataclass(frozen=True)
class TetherSpec:
    """Tether length and attachment offsets (NED metres from each vehicle's reference point)."""

    length_m: float
    asv_attach_ned: tuple[float, float, float]
    auv_attach_ned: tuple[float, float, float]
    clearance_m: float
    lumped_points: int


@dataclass(frozen=True)
class Scenario:
    """Everything the planner needs, validated."""

    name: str
    source: str
    origin: GeoPoint
    world: World
    resolution_m: float
    tether: TetherSpec
    asv: VehicleTask
    auv: VehicleTask
    first_vehicle: str
    asv_vehicle: str = DEFAULT_ASV_PLATFORM  # the surface role's platform (coralguide.platforms)
    uncertainty: UncertaintyBudget | None = None  # the [uncertainty] section (coralguide.uncertainty)

    def task(self, vehicle: str) -> VehicleTask:
        return self.asv if vehicle == "asv" else self.auv

    def vehicle_constraint(self, vehicle: str) -> VehicleConstraint:
        task = self.task(vehicle)
        return VehicleConstraint(self.world, task.radius_m, task.clearance_m, surface=vehicle == "asv")

    def tether_constraint(self) -> TetherConstraint:
        t = self.tether
        # Half the lumped-point spacing is added so that clear points imply a clear cable.
        spacing = t.length_m / (t.lumped_points - 1)
        return TetherConstraint(
            self.world,
            t.length_m,
            t.asv_attach_ned,
            t.auv_attach_ned,
            clearance_m=t.clearance_m + 0.5 * spacing,
            n_points=t.lumped_points,
        )

    def with_tasks(self, asv: VehicleTask, auv: VehicleTask, name: str | None = None) -> "Scenario":
        return replace(self, asv=asv, auv=auv, name=name or self.name)


# ----------------------------------------------------------------------------------
# Parsing helpers: each takes the raw value and a dotted field name for errors.


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, reason: str) -> ScenarioError:
        return ScenarioError(self.source, field, reason)

    def table(self, data: Any, field: str, allowed: set[str], required: set[str]) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.fail(field, f"must be a table, got {type(data).__name__}")
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise self.fail(
                f"{field}.{unknown[0]}" if field else unknown[0],
                f"unknown field; allowed here: {', '.join(sorted(allowed))}",
            )
        missing = sorted(required - set(data))
        if missing:
            raise self.fail(f"{field}.{missing[0]}" if field else missing[0], "required field is missing")
        return data

    def number(self, data: dict, key: str, field: str, *, positive: bool = False, default: float | None = None) -> float:
        name = f"{field}.{key}" if field else key
        if key not in data:
            if default is None:
                raise self.fail(name, "required field is missing")
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, f"must be a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise self.fail(name, "must be finite")
        if positive and value <= 0:
            raise self.fail(name, f"must be positive, got {value}")
        return float(value)

    def vector(self, value: Any, field: str, size: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != size:
            raise self.fail(field, f"must be a list of {size} numbers, got {value!r}")
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise self.fail(field, f"must be a list of {size} numbers, got {value!r}")
            out.append(float(v))
        return tuple(out)


_TOP = {"name", "description", "first_vehicle", "resolution_m", "origin", "bounds", "seabed", "tether", "obstacles", "asv", "auv", "uncertainty"}
_LIMIT_KEYS = {"max_speed_m_s", "max_accel_m_s2", "clearance_m", "radius_m", "min_turn_radius_m"}
_VEHICLE_KEYS = {"start_ned", "goal_ned", "start_yaw_deg", "goal_yaw_deg", *_LIMIT_KEYS}
# [asv] also takes ``vehicle`` (its platform) and one limits table per platform ([asv.bluerov2]).
_ASV_KEYS = _VEHICLE_KEYS | {"vehicle", *ASV_PLATFORMS}


def _asv_limits(r: _Reader, d: dict[str, Any], platform: str) -> dict[str, Any]:
    """The [asv] limit fields that hold for ``platform``: its defaults
    (``coralguide.platforms``), then the table's own fields if the table's ``vehicle`` is that
    platform, then its ``[asv.<platform>]`` table."""
    named = d.get("vehicle", DEFAULT_ASV_PLATFORM)
    limits: dict[str, Any] = dict(SURFACE_LIMITS[platform])
    if named == platform:
        limits.update({k: d[k] for k in _LIMIT_KEYS if k in d})
    if platform in d:
        own = r.table(d[platform], f"asv.{platform}", _LIMIT_KEYS, set())
        limits.update({k: r.number(own, k, f"asv.{platform}") for k in own})
    return limits


def _parse_vehicle(r: _Reader, data: Any, name: str, asv_vehicle: str | None = None) -> VehicleTask:
    d = r.table(data, name, _ASV_KEYS if name == "asv" else _VEHICLE_KEYS, {"start_ned", "goal_ned"})
    if name == "asv":
        problem = check_asv_platform(d.get("vehicle", DEFAULT_ASV_PLATFORM))
        if problem:
            raise r.fail("asv.vehicle", problem)
        for platform in ASV_PLATFORMS:
            if platform in d and not isinstance(d[platform], dict):
                raise r.fail(f"asv.{platform}", "must be a table of that platform's limits ([asv.%s])" % platform)
        platform = asv_vehicle or d.get("vehicle", DEFAULT_ASV_PLATFORM)
        limits = _asv_limits(r, d, platform)
        defaults, d = limits, {**{k: v for k, v in d.items() if k not in _LIMIT_KEYS}, **limits}
    else:
        defaults = UNDERWATER_LIMITS
    start = r.vector(d["start_ned"], f"{name}.start_ned", 3)
    goal = r.vector(d["goal_ned"], f"{name}.goal_ned", 3)
    if name == "asv" and (abs(start[2]) > 1e-9 or abs(goal[2]) > 1e-9):
        raise r.fail(f"{name}.start_ned" if abs(start[2]) > 1e-9 else f"{name}.goal_ned", "the ASV sails on the surface: its down must be 0")
    goal_yaw = d.get("goal_yaw_deg")
    if goal_yaw is not None:
        goal_yaw = math.radians(r.number(d, "goal_yaw_deg", name))
    return VehicleTask(
        start_ned=start,  # type: ignore[arg-type]
        goal_ned=goal,  # type: ignore[arg-type]
        start_yaw_rad=math.radians(r.number(d, "start_yaw_deg", name, default=0.0)),
        goal_yaw_rad=goal_yaw,
        max_speed_m_s=r.number(d, "max_speed_m_s", name, positive=True, default=defaults["max_speed_m_s"]),
        max_accel_m_s2=r.number(d, "max_accel_m_s2", name, positive=True, default=defaults["max_accel_m_s2"]),
        clearance_m=r.number(d, "clearance_m", name, default=defaults["clearance_m"]),
        radius_m=r.number(d, "radius_m", name, positive=True, default=defaults["radius_m"]),
        min_turn_radius_m=r.number(d, "min_turn_radius_m", name, default=defaults["min_turn_radius_m"]),
    )


def _parse_seabed(r: _Reader, data: Any) -> Seabed:
    d = r.table(data, "seabed", {"depth_m", "north_m", "east_m", "depths_m"}, set())
    if "depths_m" in d:
        try:
            return Seabed(north_m=d.get("north_m"), east_m=d.get("east_m"), depths_m=d["depths_m"])
        except (ValueError, TypeError) as exc:
            raise r.fail("seabed.depths_m", str(exc)) from None
    return Seabed(r.number(d, "depth_m", "seabed", positive=True))


def _parse_obstacles(r: _Reader, data: Any) -> list[Obstacle]:
    if data is None:
        return []
    if not isinstance(data, list):
        raise r.fail("obstacles", "must be an array of tables ([[obstacles]])")
    out: list[Obstacle] = []
    keys = {"box": {"type", "min", "max", "name"}, "cylinder": {"type", "center", "radius", "down", "name"}, "sphere": {"type", "center", "radius", "name"}}
    for i, item in enumerate(data):
        field = f"obstacles[{i}]"
        if not isinstance(item, dict) or item.get("type") not in keys:
            raise r.fail(f"{field}.type", "must be 'box', 'cylinder' or 'sphere'")
        r.table(item, field, keys[item["type"]], keys[item["type"]] - {"name"})
        try:
            out.append(obstacle_from_dict(item))
        except (ValueError, TypeError) as exc:
            raise r.fail(field, str(exc)) from None
    return out


def parse_scenario(data: dict[str, Any], source: str, *, asv_vehicle: str | None = None) -> Scenario:
    """Validate a scenario's TOML table; ``source`` names it in errors. ``asv_vehicle``
    (``--asv-vehicle``) overrides the platform the ``[asv]`` table names (default blueboat)."""
    if asv_vehicle is not None and check_asv_platform(asv_vehicle):
        raise ScenarioError(source, "--asv-vehicle", check_asv_platform(asv_vehicle) or "")
    r = _Reader(source)
    d = r.table(data, "", _TOP, {"bounds", "seabed", "tether", "asv", "auv"})
    name = d.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise r.fail("name", "must be a string")
    first = d.get("first_vehicle", "asv")
    if first not in VEHICLES:
        raise r.fail("first_vehicle", f"must be 'asv' or 'auv', got {first!r}")
    resolution = r.number(d, "resolution_m", "", positive=True, default=0.5)

    o = r.table(d.get("origin", {}), "origin", {"lat_deg", "lon_deg", "alt_m"}, set())
    origin = GeoPoint(
        lat_deg=r.number(o, "lat_deg", "origin", default=55.9533),
        lon_deg=r.number(o, "lon_deg", "origin", default=-3.1883),
        alt_m=r.number(o, "alt_m", "origin", default=0.0),
    )
    if not -90 <= origin.lat_deg <= 90 or not -180 <= origin.lon_deg <= 180:
        raise r.fail("origin", "latitude must be within ±90° and longitude within ±180°")

    b = r.table(d["bounds"], "bounds", {"north_m", "east_m"}, {"north_m", "east_m"})
    north = r.vector(b["north_m"], "bounds.north_m", 2)
    east = r.vector(b["east_m"], "bounds.east_m", 2)
    for key, pair in (("north_m", north), ("east_m", east)):
        if pair[0] >= pair[1]:
            raise r.fail(f"bounds.{key}", f"must be [min, max] with min < max, got {list(pair)}")
    seabed = _parse_seabed(r, d["seabed"])
    world = World(Bounds(north, east, seabed.max_depth_m), seabed, _parse_obstacles(r, d.get("obstacles")))  # type: ignore[arg-type]

    t = r.table(d["tether"], "tether", {"length_m", "asv_attach_ned", "auv_attach_ned", "clearance_m", "lumped_points"}, {"length_m"})
    lumped = t.get("lumped_points", 32)
    if isinstance(lumped, bool) or not isinstance(lumped, int) or lumped < 4:
        raise r.fail("tether.lumped_points", f"must be an integer >= 4, got {lumped!r}")
    tether = TetherSpec(
        length_m=r.number(t, "length_m", "tether", positive=True),
        asv_attach_ned=r.vector(t.get("asv_attach_ned", [0.0, 0.0, 0.15]), "tether.asv_attach_ned", 3),  # type: ignore[arg-type]
        auv_attach_ned=r.vector(t.get("auv_attach_ned", [0.0, 0.0, -0.1]), "tether.auv_attach_ned", 3),  # type: ignore[arg-type]
        clearance_m=r.number(t, "clearance_m", "tether", default=0.1),
        lumped_points=lumped,
    )
    try:
        budget = budget_from_table(d["uncertainty"], source) if "uncertainty" in d else None
    except UncertaintyError as exc:
        raise r.fail(exc.field, exc.reason) from None
    scenario = Scenario(
        name=name,
        source=source,
        origin=origin,
        world=world,
        resolution_m=resolution,
        tether=tether,
        asv=_parse_vehicle(r, d["asv"], "asv", asv_vehicle),
        auv=_parse_vehicle(r, d["auv"], "auv"),
        first_vehicle=first,
        asv_vehicle=asv_vehicle or (d["asv"].get("vehicle", DEFAULT_ASV_PLATFORM) if isinstance(d["asv"], dict) else DEFAULT_ASV_PLATFORM),
        uncertainty=budget,
    )
    validate_tasks(scenario)
    return scenario


def validate_tasks(scenario: Scenario) -> None:
    """Refuse starts and goals that are outside, in collision, or untethered."""
    r = _Reader(scenario.source)
    for vehicle in VEHICLES:
        task = scenario.task(vehicle)
        vc = scenario.vehicle_constraint(vehicle)
        for key, point in (("start_ned", task.start_ned), ("goal_ned", task.goal_ned)):
            p = np.asarray(point)[None, :]
            field = f"{vehicle}.{key}"
            if not scenario.world.bounds.contains(p, margin_m=task.radius_m)[0]:
                raise r.fail(field, f"{list(point)} is outside the bounds (keep {task.radius_m} m inside them and between the surface and the seabed)")
            clear = float(vc.clearance(p)[0])
            if clear < vc.required_m:
                where = "inside an obstacle or the seabed" if clear < 0 else f"only {clear:.2f} m from an obstacle or the seabed"
                raise r.fail(field, f"{list(point)} is {where}; move it at least {vc.required_m:.2f} m clear (radius + clearance)")
    tc = scenario.tether_constraint()
    for key in ("start_ned", "goal_ned"):
        asv = np.asarray(getattr(scenario.asv, key))[None, :]
        auv = np.asarray(getattr(scenario.auv, key))[None, :]
        field = "tether.length_m"
        if not tc.chord_ok(asv, auv)[0]:
            chord = float(np.linalg.norm((auv + tc.auv_attach_ned) - (asv + tc.asv_attach_ned)))
            raise r.fail(
                field,
                f"{tc.length_m} m is too short for the {key.split('_')[0]} configuration: the attachment points are "
                f"{chord:.2f} m apart and the planner keeps {100 * (1 - tc.max_chord_ratio):.0f}% slack; "
                f"use at least {chord / tc.max_chord_ratio:.2f} m or move the vehicles closer",
            )
        clear = float(tc.clearance(asv, auv)[0])
        if clear < tc.clearance_m:
            raise r.fail(
                f"asv.{key} / auv.{key}",
                f"the tether between the vehicles' {key.split('_')[0]} positions comes within {clear:.2f} m of an "
                f"obstacle or the seabed (needs {tc.clearance_m:.2f} m); move the vehicles apart or the AUV shallower",
            )


def _toml_error(source: str, exc: tomllib.TOMLDecodeError) -> ScenarioError:
    return ScenarioError(source, "(syntax)", f"not valid TOML: {exc}")


def builtin_names() -> list[str]:
    """Names of the scenarios shipped with CoralGuide."""
    folder = resources.files("coralguide") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_description(name: str) -> str:
    data = tomllib.loads((resources.files("coralguide") / "scenarios" / f"{name}.toml").read_text())
    return str(data.get("description", ""))


def load_scenario(name_or_path: str, *, asv_vehicle: str | None = None) -> Scenario:
    """A built-in scenario by name, or a TOML file by path; ``asv_vehicle`` overrides the
    surface role's platform (``--asv-vehicle``; None: the file's, default blueboat)."""
    if name_or_path in builtin_names():
        text = (resources.files("coralguide") / "scenarios" / f"{name_or_path}.toml").read_text()
        source = f"<built-in {name_or_path}>"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(
                name_or_path, "(file)",
                f"no such file and no built-in scenario of that name; built-ins: {', '.join(builtin_names())}",
            )
        text = path.read_text(encoding="utf-8")
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _toml_error(source, exc) from None
    return parse_scenario(data, source, asv_vehicle=asv_vehicle)


def _chord(tc: TetherConstraint, pair: dict[str, np.ndarray]) -> float:
    return float(np.linalg.norm((pair["auv"] + np.asarray(tc.auv_attach_ned)) - (pair["asv"] + np.asarray(tc.asv_attach_ned))))


def _engages(world: World, starts: dict[str, np.ndarray], goals: dict[str, np.ndarray], within_m: float) -> bool:
    """True when some vehicle's straight run from start to goal passes within
    ``within_m`` of an obstacle, so that the structure is part of the task."""
    s = np.linspace(0.0, 1.0, 41)[:, None]
    return any(
        float(world.obstacle_distance(starts[v] + s * (goals[v] - starts[v])).min()) <= within_m for v in VEHICLES
    )


def randomized(
    scenario: Scenario,
    seed: int,
    *,
    min_path_m: float = 3.0,
    max_path_m: float = 10.0,
    engage_m: float | None = 1.5,
    attempts: int = 20000,
    budget: UncertaintyBudget | None = None,
    budget_attempts: int = 40,
) -> Scenario:
    """The scenario with starts and goals drawn at random, as the paper's evaluation does.

    Draws are deterministic for a seed and always valid: inside the bounds, clear of
    obstacles and the seabed, the tether feasible at start and goal, and each vehicle's
    straight start-goal distance within [min_path_m, max_path_m]. Where the world has
    obstacles, some vehicle's straight run passes within ``engage_m`` of one (None:
    anywhere), as in the paper's scenarios, which are built around their structure.
    With an uncertainty ``budget``, only draws whose starts and goals hold it
    (``coralguide.budget_diagnosis.end_limits``) are kept; without one (or a zero one) the
    draws are as they always were. After ``budget_attempts`` draws valid but for the budget
    (the paper's scenarios at sea needed at most 12 of them, over 300 seeds each), the site cannot
    hold it: ScenarioError saying by how much the closest draw fell short, and where.
    """
    if budget is not None and budget.is_zero:
        budget = None
    if budget is not None:
        from coralguide.budget_diagnosis import end_limits  # lazily: the diagnosis reads plans
    rng = np.random.default_rng(seed)
    w = scenario.world
    tc = scenario.tether_constraint()
    vcs = {v: scenario.vehicle_constraint(v) for v in VEHICLES}

    def draw(vehicle: str, near: np.ndarray | None, within: float) -> np.ndarray | None:
        task = scenario.task(vehicle)
        # The boat needs room for a turning circle on either side of any heading, or a
        # random start facing a wall or a pile would leave it no feasible first move.
        room = 2.0 * task.min_turn_radius_m if vehicle == "asv" else 0.0
        m = task.radius_m + 0.5 + room
        if w.bounds.north_m[1] - w.bounds.north_m[0] <= 2 * m or w.bounds.east_m[1] - w.bounds.east_m[0] <= 2 * m:
            return None  # the site is too small for this vehicle to start anywhere
        for _ in range(200):
            if near is None:
                n = rng.uniform(w.bounds.north_m[0] + m, w.bounds.north_m[1] - m)
                e = rng.uniform(w.bounds.east_m[0] + m, w.bounds.east_m[1] - m)
            else:
                ang = rng.uniform(0, 2 * np.pi)
                dist = rng.uniform(0, within)
                n, e = near[0] + dist * np.cos(ang), near[1] + dist * np.sin(ang)
            if not w.bounds.contains(np.array([n, e, 0.0]), margin_m=m):
                continue
            if vehicle == "asv":
                p = np.array([n, e, 0.0])
            else:
                bed = float(w.seabed.depth(np.array([n, e]))) - task.radius_m - task.clearance_m - 0.3
                if bed < 1.0:
                    continue
                p = np.array([n, e, rng.uniform(1.0, bed)])
            if vcs[vehicle].ok(p[None, :], extra_m=0.1 + room)[0]:
                return p
        return None

    # Starts and goals keep the tether well slack: a boat with a turning radius may
    # first have to turn away from the other vehicle, which a nearly taut tether at the
    # start would forbid (such draws have no feasible pairing at all).
    reach = tc.max_chord_ratio * tc.length_m - 2.0 * scenario.asv.min_turn_radius_m
    reach = max(reach, 0.5 * tc.length_m)
    over_budget, closest = 0, None
    for _ in range(attempts):
        first = "asv" if rng.random() < 0.5 else "auv"
        other = "auv" if first == "asv" else "asv"
        starts, goals = {}, {}
        starts[first] = draw(first, None, 0)
        if starts[first] is None:
            continue
        starts[other] = draw(other, starts[first], reach)
        if starts[other] is None:
            continue
        goals[first] = draw(first, starts[first], max_path_m)
        if goals[first] is None:
            continue
        goals[other] = draw(other, goals[first], reach)
        if goals[other] is None:
            continue
        lengths = [float(np.linalg.norm(goals[v] - starts[v])) for v in VEHICLES]
        if not all(min_path_m <= length <= max_path_m for length in lengths):
            continue
        if not all(tc.ok(pair["asv"][None], pair["auv"][None], extra_m=0.1)[0] and _chord(tc, pair) <= reach for pair in (starts, goals)):
            continue
        if engage_m is not None and w.obstacles and not _engages(w, starts, goals, engage_m):
            continue
        yaw = {v: float(rng.uniform(-np.pi, np.pi)) for v in VEHICLES}
        if budget is not None:
            ends = {v: replace(scenario.task(v), start_ned=tuple(starts[v]), goal_ned=tuple(goals[v])) for v in VEHICLES}
            worst = max(end_limits(scenario.with_tasks(ends["asv"], ends["auv"]), tc.max_chord_ratio, budget), key=lambda e: e.shortfall_m)
            if worst.shortfall_m > 0:
                over_budget += 1
                closest = worst if closest is None or worst.shortfall_m < closest.shortfall_m else closest
                if over_budget >= budget_attempts:
                    raise ScenarioError(scenario.source, "(seed)", f"no start and goal of seed {seed} hold the uncertainty budget "
                                        f"({budget.describe()}) in {over_budget} draws valid but for it: the closest fell "
                                        f"{closest.shortfall_m:.2f} m short ({closest.what}); plan with a smaller budget "
                                        "(--uncertainty) or in a larger site")
                continue
        tasks = {
            v: replace(
                scenario.task(v),
                start_ned=tuple(float(x) for x in starts[v]),
                goal_ned=tuple(float(x) for x in goals[v]),
                start_yaw_rad=yaw[v],
                goal_yaw_rad=None,
            )
            for v in VEHICLES
        }
        result = scenario.with_tasks(tasks["asv"], tasks["auv"], name=scenario.name)
        validate_tasks(result)
        return result
    raise ScenarioError(scenario.source, "(seed)", f"no valid random start/goal found for seed {seed} in {attempts} draws; the world may be too crowded")

