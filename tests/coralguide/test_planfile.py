"""The plan file contract: round trip, refusal of every malformed field, atomic writes."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from plan_samples import make_plan

from coralguide.geodesy import GeoPoint
from coralguide.obstacles import Box, Cylinder, Sphere
from coralguide.planfile import FORMAT, VERSION, PlanFileError, load_plan, parse_plan, save_plan, to_json_safe

DELETE = object()


def _mutated(changes: list[tuple[tuple, Any]]) -> dict[str, Any]:
    plan = make_plan()
    for path, value in changes:
        node = plan
        for key in path[:-1]:
            node = node[key]
        if value is DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value(node[path[-1]]) if callable(value) else value
    return plan


def _refused(data: Any, field: str) -> PlanFileError:
    with pytest.raises(PlanFileError) as info:
        parse_plan(data, "mission.json")
    err = info.value
    assert err.field == field, str(err)
    assert err.source == "mission.json" and str(err).startswith(f"mission.json: {field}: ")
    return err


# ----------------------------------------------------------------------------------
# Round trip


@pytest.mark.parametrize("kwargs", [{}, {"shape": "curved", "hold_s": 4.0}, {"seabed_grid": True, "obstacles": False}])
def test_save_and_load_round_trip(tmp_path: Path, kwargs: dict) -> None:
    plan = make_plan(**kwargs)
    path = tmp_path / "plan.json"
    save_plan(plan, path)
    data = load_plan(path)
    assert data.source == str(path)
    assert data.raw["format"] == FORMAT and data.raw["version"] == VERSION
    assert data.scenario == "sample" and data.first_vehicle == "asv"
    assert data.origin == GeoPoint(**plan["origin"]) and data.origin.as_dict() == plan["origin"]
    np.testing.assert_allclose(data.t_s, plan["t"], atol=1e-6)
    for v in ("asv", "auv"):
        for key in ("position", "velocity", "yaw"):
            np.testing.assert_allclose(getattr(data, key)[v], plan["vehicles"][v][key], atol=1e-6)
        np.testing.assert_allclose(data.waypoints[v], [w[v] for w in plan["waypoints"]], atol=1e-6)
        assert data.limits[v].max_speed_m_s == plan["limits"][v]["max_speed"]
        assert data.limits[v].radius_m == plan["limits"][v]["radius"]
    np.testing.assert_allclose(data.waypoint_t_s, [w["t"] for w in plan["waypoints"]], atol=1e-6)
    assert data.tether_length_m == plan["tether"]["length_m"]
    np.testing.assert_allclose(data.asv_attach_ned, plan["tether"]["asv_attach"])
    assert [o.to_dict() for o in data.world.obstacles] == plan["obstacles"]
    assert data.world.seabed.to_dict() == {k: v for k, v in plan["seabed"].items()}
    assert data.world.bounds.north_m == tuple(plan["bounds"]["north"])
    assert data.metrics == pytest.approx(plan["metrics"])
    # Saving what was loaded gives the same file again.
    again = tmp_path / "again.json"
    save_plan(data.raw, again)
    assert again.read_text(encoding="utf-8") == path.read_text(encoding="utf-8")


def test_obstacles_come_back_as_their_shapes() -> None:
    data = parse_plan(make_plan())
    assert [type(o) for o in data.world.obstacles] == [Box, Cylinder, Sphere]


def test_json_safe_copy_of_numpy_values() -> None:
    safe = to_json_safe({"a": np.array([1.0, np.nan]), "b": np.int64(3), "c": (np.float32(0.5), float("inf")), "d": 1.23456789})
    assert safe == {"a": [1.0, None], "b": 3, "c": [0.5, None], "d": 1.234568}
    json.dumps(safe, allow_nan=False)


# ----------------------------------------------------------------------------------
# Malformed fields


def _shift(rows: list) -> list:
    return [x + 1.0 for x in rows]


MALFORMED = [
    ([(("format",), "other-plan")], "format"),
    ([(("version",), 2)], "version"),
    ([(("frame",), "enu")], "frame"),
    ([(("origin",), DELETE)], "origin"),
    ([(("origin", "lat_deg"), DELETE)], "origin.lat_deg"),
    ([(("origin", "lat_deg"), "north")], "origin.lat_deg"),
    ([(("origin", "alt_m"), None)], "origin.alt_m"),
    ([(("bounds",), DELETE)], "bounds"),
    ([(("bounds", "east"), DELETE)], "bounds.east"),
    ([(("bounds", "north"), "wide")], "bounds.north"),
    ([(("bounds", "north"), [1.0])], "bounds.north"),
    ([(("bounds", "east"), [5.0, -5.0])], "bounds.east"),
    ([(("bounds", "down"), [0.0])], "bounds.down"),
    ([(("seabed",), {"depth_m": -1.0})], "seabed"),
    ([(("seabed",), 5)], "seabed"),
    ([(("seabed",), {"north_m": [0, 1], "east_m": [0, 1], "depths_m": [[1.0]]})], "seabed"),
    ([(("obstacles",), DELETE)], "obstacles"),
    ([(("obstacles",), {"type": "box"})], "obstacles"),
    ([(("obstacles", 1, "type"), "cone")], "obstacles[1]"),
    ([(("obstacles", 0, "min"), DELETE)], "obstacles[0]"),
    ([(("obstacles", 2), "sphere")], "obstacles[2]"),
    ([(("tether",), DELETE)], "tether"),
    ([(("tether", "length_m"), DELETE)], "tether.length_m"),
    ([(("tether", "length_m"), 0.0)], "tether.length_m"),
    ([(("tether", "length_m"), "nine")], "tether.length_m"),
    ([(("tether", "asv_attach"), [0.0, 0.0])], "tether.asv_attach"),
    ([(("tether", "auv_attach"), ["a", 0, 0])], "tether.auv_attach"),
    ([(("tether", "lumped_points"), "many")], "tether.lumped_points"),
    ([(("tether", "lumped_points"), 1)], "tether.lumped_points"),
    ([(("limits",), DELETE)], "limits"),
    ([(("limits", "auv"), DELETE)], "limits.auv"),
    ([(("limits", "asv", "max_speed"), DELETE)], "limits.asv.max_speed"),
    ([(("limits", "asv", "max_speed"), "fast")], "limits.asv.max_speed"),
    ([(("limits", "asv", "max_speed"), -0.5)], "limits.asv.max_speed"),
    ([(("limits", "auv", "max_accel"), 0)], "limits.auv.max_accel"),
    ([(("limits", "auv", "clearance"), None)], "limits.auv.clearance"),
    ([(("limits", "auv", "radius"), "big")], "limits.auv.radius"),
    ([(("limits", "auv", "radius"), -0.1)], "limits.auv.radius"),
    ([(("t",), DELETE)], "t"),
    ([(("t",), "abc")], "t"),
    ([(("t",), lambda t: [[x] for x in t])], "t"),
    ([(("t",), _shift)], "t"),
    ([(("t",), lambda t: t[::-1])], "t"),
    ([(("t",), lambda t: t[:1])], "t"),
    ([(("vehicles",), DELETE)], "vehicles"),
    ([(("vehicles", "auv"), DELETE)], "vehicles.auv"),
    ([(("vehicles", "asv", "yaw"), DELETE)], "vehicles.asv.yaw"),
    ([(("vehicles", "asv", "position"), lambda p: [row[:2] for row in p])], "vehicles.asv.position"),
    ([(("vehicles", "asv", "velocity"), lambda p: p[:-1])], "vehicles.asv.velocity"),
    ([(("vehicles", "auv", "yaw"), lambda y: y[:-2] + [float("nan"), 0.0])], "vehicles.auv.yaw"),
    ([(("vehicles", "auv", "position"), lambda p: p[:3] + [[0.0, None, 1.0]] + p[4:])], "vehicles.auv.position"),
    ([(("waypoints",), [])], "waypoints"),
    ([(("waypoints",), {"t": 0})], "waypoints"),
    ([(("waypoints", 0, "auv"), DELETE)], "waypoints"),
    ([(("waypoints", 0, "t"), "soon")], "waypoints"),
    ([(("waypoints", 1, "asv"), [1.0, 2.0])], "waypoints"),
    ([(("waypoints", 1, "asv"), [1.0, float("inf"), 0.0])], "waypoints"),
    ([(("first_vehicle",), "rov")], "first_vehicle"),
    ([(("first_vehicle",), DELETE)], "first_vehicle"),
    ([(("metrics",), "fast")], "metrics"),
]


@pytest.mark.parametrize("changes, field", MALFORMED, ids=[f"{m[1]}-{i}" for i, m in enumerate(MALFORMED)])
def test_every_malformed_field_is_named(changes: list, field: str) -> None:
    _refused(_mutated(changes), field)


@pytest.mark.parametrize("data", [None, [], "plan", {"format": "coralguide-plan"}])
def test_things_that_are_not_plans(data: Any) -> None:
    _refused(data, "format" if not isinstance(data, dict) else "version")


def test_optional_fields_have_defaults() -> None:
    plan = make_plan()
    del plan["seabed"], plan["metrics"], plan["tether"]["asv_attach"], plan["limits"]["asv"]["radius"]
    data = parse_plan(plan)
    assert data.world.seabed.is_flat and data.world.seabed.max_depth_m == plan["bounds"]["down"][1]
    assert data.metrics == {}
    np.testing.assert_array_equal(data.asv_attach_ned, [0.0, 0.0, 0.0])
    assert data.limits["asv"].radius_m == 0.0
    assert data.lumped_points == 32


# ----------------------------------------------------------------------------------
# Files


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(PlanFileError) as info:
        load_plan(tmp_path / "none.json")
    assert info.value.field == "(file)" and str(tmp_path / "none.json") in str(info.value)


def test_directory_instead_of_a_file(tmp_path: Path) -> None:
    with pytest.raises(PlanFileError) as info:
        load_plan(tmp_path)
    assert info.value.field == "(file)"


def test_invalid_json(tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text('{"format": "coralguide-plan", ', encoding="utf-8")
    with pytest.raises(PlanFileError) as info:
        load_plan(path)
    assert info.value.field == "(syntax)" and "not valid JSON" in info.value.reason


def test_binary_file(tmp_path: Path) -> None:
    path = tmp_path / "image.json"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(PlanFileError) as info:
        load_plan(path)
    assert info.value.field == "(file)"


def test_malformed_field_in_a_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    save_plan(_mutated([(("tether", "length_m"), "nine")]), path)
    with pytest.raises(PlanFileError) as info:
        load_plan(path)
    assert info.value.source == str(path) and info.value.field == "tether.length_m"


def test_save_replaces_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    save_plan(make_plan(duration_s=10.0), path)
    save_plan(make_plan(duration_s=20.0), path)
    assert load_plan(path).t_s[-1] == pytest.approx(20.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]
    # Compact JSON without NaN: any JSON reader takes it.
    json.loads(path.read_text(encoding="utf-8"))


def test_failed_save_keeps_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    save_plan(make_plan(duration_s=10.0), path)
    before = path.read_bytes()
    bad = make_plan()
    bad["planner"] = {"options": {1, 2}}  # a set: not JSON
    with pytest.raises(TypeError):
        save_plan(bad, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_failed_rename_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.mkdir()
    (target / "inside").write_text("x", encoding="utf-8")  # a non-empty directory cannot be replaced
    with pytest.raises(OSError):
        save_plan(make_plan(), target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_save_writes_plain_json_of_numpy_arrays(tmp_path: Path) -> None:
    plan = copy.deepcopy(make_plan())
    plan["t"] = np.asarray(plan["t"])
    plan["vehicles"]["asv"]["position"] = np.asarray(plan["vehicles"]["asv"]["position"])
    path = tmp_path / "np.json"
    save_plan(plan, path)
    np.testing.assert_allclose(load_plan(path).t_s, plan["t"], atol=1e-6)
