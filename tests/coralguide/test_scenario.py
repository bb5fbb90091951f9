"""Scenario files: the built-ins, randomised tasks, and refusal of bad files with where and why."""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scenario_samples import ringed_goal_table, write_scenario

from coralguide.scenario import (
    Scenario,
    ScenarioError,
    builtin_description,
    builtin_names,
    load_scenario,
    parse_scenario,
    randomized,
)

PAPER = ("open", "bop", "turbine", "bop_turbine")


def _builtin_table(name: str) -> dict[str, Any]:
    return tomllib.loads((resources.files("coralguide") / "scenarios" / f"{name}.toml").read_text())


def _write(tmp_path: Path, data: dict[str, Any], name: str = "bad.toml") -> Path:
    return write_scenario(tmp_path / name, data)


def _refused(path: Path) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    err = info.value
    assert err.source == str(path)
    assert str(path) in str(err) and err.field in str(err) and err.reason in str(err)
    return err


# ----------------------------------------------------------------------------------
# Built-ins


def test_builtin_names() -> None:
    assert builtin_names() == ["bop", "bop_turbine", "open", "tank", "turbine"]


@pytest.mark.parametrize("name", ["bop", "bop_turbine", "open", "tank", "turbine"])
def test_every_builtin_loads(name: str) -> None:
    scenario = load_scenario(name)
    assert isinstance(scenario, Scenario)
    assert scenario.name == name
    assert scenario.source == f"<built-in {name}>"
    assert builtin_description(name)
    assert scenario.first_vehicle in ("asv", "auv")
    assert scenario.asv.start_ned[2] == 0.0 and scenario.asv.goal_ned[2] == 0.0
    for vehicle in ("asv", "auv"):
        task = scenario.task(vehicle)
        ok = scenario.vehicle_constraint(vehicle).ok(np.array([task.start_ned, task.goal_ned]))
        assert ok.all(), f"{name}: {vehicle} start/goal not clear"
    tc = scenario.tether_constraint()
    assert tc.ok(np.array([scenario.asv.start_ned, scenario.asv.goal_ned]), np.array([scenario.auv.start_ned, scenario.auv.goal_ned])).all()


def test_paper_scenarios_share_the_papers_setup() -> None:
    # 20 x 20 m, 10 m deep, 9 m tether (section V of the paper).
    for name in PAPER:
        s = load_scenario(name)
        assert s.world.bounds.north_m == (-10.0, 10.0) and s.world.bounds.east_m == (-10.0, 10.0)
        assert s.world.seabed.max_depth_m == 10.0
        assert s.tether.length_m == 9.0
    assert load_scenario("open").world.obstacles == []
    assert all(load_scenario(n).world.obstacles for n in ("bop", "turbine", "bop_turbine"))
    tank = load_scenario("tank")
    assert tank.world.bounds.north_m == (0.0, 12.0) and tank.world.bounds.east_m == (0.0, 10.0)
    assert tank.world.seabed.max_depth_m == 3.0


def test_turbine_monopile_pierces_the_surface() -> None:
    world = load_scenario("turbine").world
    # Every point on the surface within the pile's radius is inside an obstacle.
    assert float(world.obstacle_distance(np.array([[0.0, 0.0, 0.0]]))[0]) < 0


def test_a_file_that_copies_a_builtin_loads_the_same(tmp_path: Path) -> None:
    path = _write(tmp_path, _builtin_table("bop"), "copy.toml")
    mine, builtin = load_scenario(str(path)), load_scenario("bop")
    assert mine.source == str(path)
    assert (mine.asv, mine.auv, mine.tether) == (builtin.asv, builtin.auv, builtin.tether)
    assert [o.to_dict() for o in mine.world.obstacles] == [o.to_dict() for o in builtin.world.obstacles]


def test_defaults_and_units() -> None:
    data = _builtin_table("open")
    data["asv"].pop("start_yaw_deg")
    data["auv"]["goal_yaw_deg"] = 90.0
    s = parse_scenario(data, "defaults.toml")
    assert s.asv.start_yaw_rad == 0.0 and s.asv.goal_yaw_rad is None
    assert s.auv.goal_yaw_rad == pytest.approx(math.pi / 2)
    assert s.auv.start_yaw_rad == pytest.approx(math.radians(45.0))
    # BlueBoat and BlueROV2 defaults.
    assert (s.asv.max_speed_m_s, s.asv.radius_m, s.asv.min_turn_radius_m) == (0.8, 0.6, 1.0)
    assert (s.auv.max_speed_m_s, s.auv.radius_m, s.auv.min_turn_radius_m) == (0.5, 0.35, 0.0)
    assert s.tether.lumped_points == 32 and s.tether.clearance_m == 0.1


# ----------------------------------------------------------------------------------
# Randomised tasks


@pytest.mark.parametrize("name, seeds", [(name, 5) for name in PAPER] + [("tank", 1)])
def test_randomized_tasks_are_feasible_and_3_to_10_m_long(name: str, seeds: int) -> None:
    base = load_scenario(name)
    for seed in range(seeds):
        s = randomized(base, seed)
        assert s.world is base.world and s.tether == base.tether
        tc = s.tether_constraint()
        for vehicle in ("asv", "auv"):
            task = s.task(vehicle)
            length = float(np.linalg.norm(np.subtract(task.goal_ned, task.start_ned)))
            assert 3.0 <= length <= 10.0
            assert s.vehicle_constraint(vehicle).ok(np.array([task.start_ned, task.goal_ned])).all()
            assert task.goal_yaw_rad is None
            assert -math.pi <= task.start_yaw_rad <= math.pi
            # Limits are the scenario's; only the positions and headings change.
            assert task.max_speed_m_s == base.task(vehicle).max_speed_m_s
        assert s.asv.start_ned[2] == 0.0 and s.asv.goal_ned[2] == 0.0
        assert s.auv.start_ned[2] >= 1.0
        asv = np.array([s.asv.start_ned, s.asv.goal_ned])
        auv = np.array([s.auv.start_ned, s.auv.goal_ned])
        assert tc.ok(asv, auv).all()


def test_randomized_is_deterministic_per_seed() -> None:
    base = load_scenario("bop")
    a, b = randomized(base, 7), randomized(base, 7)
    assert (a.asv, a.auv) == (b.asv, b.auv)
    others = {(randomized(base, seed).asv.start_ned) for seed in range(6)}
    assert len(others) == 6


def _small_world(half_width_m: float) -> Scenario:
    data = _builtin_table("open")
    data["bounds"] = {"north_m": [-half_width_m, half_width_m], "east_m": [-half_width_m, half_width_m]}
    data["asv"] = {"start_ned": [-1.0, -1.0, 0.0], "goal_ned": [1.0, 1.0, 0.0]}
    data["auv"] = {"start_ned": [-1.0, 0.0, 3.0], "goal_ned": [1.0, 0.0, 3.0]}
    return parse_scenario(data, "small.toml")


def test_randomized_gives_up_with_a_scenario_error_when_nothing_fits() -> None:
    with pytest.raises(ScenarioError) as info:
        randomized(_small_world(5.0), 0, min_path_m=20.0, attempts=50)  # no 20 m leg fits in a 10 m box
    assert info.value.field == "(seed)" and "seed 0" in info.value.reason


def test_randomized_in_a_pool_too_small_for_the_boat_is_a_scenario_error() -> None:
    # 6 x 6 m is a valid world for the given tasks, but leaves no room for random
    # boat starts with a turning circle on each side: an error naming the seed, not a crash.
    with pytest.raises(ScenarioError) as info:
        randomized(_small_world(3.0), 0, attempts=50)
    assert info.value.field == "(seed)"


# ----------------------------------------------------------------------------------
# Refusals


def _edit(base: str, *changes: tuple[tuple[str, ...], Any]) -> dict[str, Any]:
    """A built-in scenario table with values replaced (a value of ``...`` deletes the key)."""
    data = copy.deepcopy(_builtin_table(base))
    for path, value in changes:
        node = data
        for key in path[:-1]:
            node = node[int(key)] if isinstance(node, list) else node[key]
        if value is ...:
            del node[path[-1]]
        elif isinstance(node, list):
            node[int(path[-1])] = value
        else:
            node[path[-1]] = value
    return data


REFUSALS = [
    # (base scenario, edits, field, words in the reason)
    ("open", [(("colour",), "red")], "colour", ["unknown field"]),
    ("open", [(("asv", "speed_m_s"), 1.0)], "asv.speed_m_s", ["unknown field", "max_speed_m_s"]),
    ("open", [(("tether", "diameter_m"), 0.01)], "tether.diameter_m", ["unknown field"]),
    ("bop", [(("obstacles", "0", "colour"), "red")], "obstacles[0].colour", ["unknown field"]),
    ("open", [(("tether",), ...)], "tether", ["required field is missing"]),
    ("open", [(("auv", "goal_ned"), ...)], "auv.goal_ned", ["required field is missing"]),
    ("open", [(("tether", "length_m"), "nine")], "tether.length_m", ["must be a number", "str"]),
    ("open", [(("resolution_m",), True)], "resolution_m", ["must be a number", "bool"]),
    ("open", [(("asv", "max_speed_m_s"), -0.5)], "asv.max_speed_m_s", ["must be positive"]),
    ("open", [(("asv", "start_ned"), [1.0, 2.0])], "asv.start_ned", ["list of 3 numbers"]),
    ("open", [(("auv", "goal_ned"), [1.0, "deep", 3.0])], "auv.goal_ned", ["list of 3 numbers"]),
    ("open", [(("asv",), 5)], "asv", ["must be a table"]),
    ("open", [(("first_vehicle",), "rov")], "first_vehicle", ["'asv' or 'auv'"]),
    ("open", [(("name",), 3)], "name", ["must be a string"]),
    ("open", [(("origin", "lat_deg"), 95.0)], "origin", ["latitude"]),
    ("open", [(("bounds", "north_m"), [5.0, -5.0])], "bounds.north_m", ["min < max"]),
    ("open", [(("seabed", "depth_m"), 0.0)], "seabed.depth_m", ["must be positive"]),
    ("open", [(("seabed",), {"north_m": [0.0, 1.0], "east_m": [0.0, 1.0], "depths_m": [[5.0, 5.0]]})], "seabed.depths_m", ["1x2"]),
    ("open", [(("tether", "lumped_points"), 2)], "tether.lumped_points", [">= 4"]),
    ("bop", [(("obstacles", "0", "type"), "cone")], "obstacles[0].type", ["'box', 'cylinder' or 'sphere'"]),
    ("bop", [(("obstacles", "2", "radius"), ...)], "obstacles[2].radius", ["required field is missing"]),
    ("bop", [(("obstacles", "1", "max"), [1.0, 1.0, 1.0])], "obstacles[1]", ["min must be below max"]),
    ("bop", [(("obstacles",), {"type": "box"})], "obstacles", ["array of tables"]),
    ("open", [(("asv", "start_ned"), [0.0, 0.0, 1.0])], "asv.start_ned", ["surface", "down must be 0"]),
    # Positions: outside the bounds, into the seabed, inside an obstacle.
    ("open", [(("asv", "goal_ned"), [15.0, 0.0, 0.0])], "asv.goal_ned", ["outside the bounds"]),
    ("open", [(("asv", "start_ned"), [9.7, 0.0, 0.0])], "asv.start_ned", ["outside the bounds", "0.6 m inside"]),
    ("open", [(("auv", "start_ned"), [-1.0, -5.0, 11.0])], "auv.start_ned", ["outside the bounds"]),
    ("open", [(("auv", "start_ned"), [-1.0, -5.0, 9.8])], "auv.start_ned", ["only 0.20 m from", "0.65 m clear"]),
    ("bop", [(("auv", "start_ned"), [0.0, 0.0, 8.0])], "auv.start_ned", ["inside an obstacle"]),
    ("turbine", [(("asv", "goal_ned"), [0.0, 0.5, 0.0])], "asv.goal_ned", ["inside an obstacle"]),
    ("turbine", [(("asv", "goal_ned"), [0.0, 1.2, 0.0])], "asv.goal_ned", ["only 0.20 m from", "0.90 m clear"]),
    # The tether: too short for the start, then for the goal, then through the monopile.
    ("open", [(("tether", "length_m"), 4.0)], "tether.length_m", ["too short for the start", "4.53 m apart", "4.77 m"]),
    ("open", [(("tether", "length_m"), 5.0)], "tether.length_m", ["too short for the goal"]),
    (
        "turbine",
        [(("asv", "start_ned"), [-2.5, 0.0, 0.0]), (("auv", "start_ned"), [2.5, 0.0, 3.0])],
        "asv.start_ned / auv.start_ned",
        ["tether", "obstacle"],
    ),
]


@pytest.mark.parametrize("base, edits, field, words", REFUSALS, ids=[r[2] + "-" + r[3][0][:12] for r in REFUSALS])
def test_bad_files_are_refused_naming_file_field_and_reason(tmp_path: Path, base: str, edits: list, field: str, words: list[str]) -> None:
    err = _refused(_write(tmp_path, _edit(base, *edits)))
    assert err.field == field
    for word in words:
        assert word in err.reason


def test_toml_syntax_errors_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("name = \"x\"\n[bounds\nnorth_m = [0, 1]\n", encoding="utf-8")
    err = _refused(path)
    assert err.field == "(syntax)" and "not valid TOML" in err.reason


def test_missing_files_are_refused_listing_the_builtins(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(missing))
    assert info.value.field == "(file)"
    assert "bop_turbine" in info.value.reason and str(missing) in str(info.value)


def test_unreachable_goal_is_the_planners_to_find(tmp_path: Path) -> None:
    # The loader checks each position on its own; an ASV goal walled in by a surface
    # ring is valid here, and refused by the planner (see test_planner.py).
    path = _write(tmp_path, ringed_goal_table(), "ring.toml")
    scenario = load_scenario(str(path))
    assert scenario.asv.goal_ned == (5.0, 5.0, 0.0)
