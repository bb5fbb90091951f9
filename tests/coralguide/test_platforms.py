"""The surface role's platform: the scenario's [asv] vehicle, its limits, and the plan file's record."""

from __future__ import annotations

import copy
import json
import tomllib
from importlib import resources

import pytest

from coralguide.planfile import PlanFileError, parse_plan
from coralguide.planner import plan
from coralguide.platforms import SURFACE_LIMITS
from coralguide.scenario import ScenarioError, load_scenario, parse_scenario


def _tank() -> dict:
    return tomllib.loads((resources.files("coralguide") / "scenarios" / "tank.toml").read_text())


def test_the_surface_platform_defaults_to_the_blueboat_with_the_files_limits():
    s = load_scenario("tank")
    assert s.asv_vehicle == "blueboat"
    assert (s.asv.max_speed_m_s, s.asv.min_turn_radius_m, s.asv.radius_m) == (0.5, 0.8, SURFACE_LIMITS["blueboat"]["radius_m"])


def test_asv_vehicle_override_takes_that_platforms_limits():
    s = load_scenario("tank", asv_vehicle="bluerov2")
    assert s.asv_vehicle == "bluerov2"
    # [asv.bluerov2] in tank.toml, the rest from the BlueROV2's defaults; the boat's own fields do not apply
    assert (s.asv.max_speed_m_s, s.asv.max_accel_m_s2, s.asv.min_turn_radius_m) == (0.3, 0.2, 0.5)
    assert s.asv.radius_m == SURFACE_LIMITS["bluerov2"]["radius_m"]
    assert s.asv.start_ned == load_scenario("tank").asv.start_ned


def test_vehicle_field_in_the_file_and_its_own_limits():
    data = _tank()
    data["asv"]["vehicle"] = "bluerov2"
    del data["asv"]["bluerov2"]
    s = parse_scenario(data, "t.toml")
    assert s.asv_vehicle == "bluerov2" and s.asv.max_speed_m_s == 0.5  # the table's own fields are the BlueROV2's now
    assert parse_scenario(data, "t.toml", asv_vehicle="blueboat").asv.max_speed_m_s == SURFACE_LIMITS["blueboat"]["max_speed_m_s"]


@pytest.mark.parametrize("change, field", [
    (lambda d: d["asv"].__setitem__("vehicle", "catamaran"), "asv.vehicle"),
    (lambda d: d["asv"]["bluerov2"].__setitem__("max_speed", 0.2), "asv.bluerov2.max_speed"),
    (lambda d: d["asv"]["bluerov2"].__setitem__("max_speed_m_s", "fast"), "asv.bluerov2.max_speed_m_s"),
])
def test_bad_platform_fields_are_refused_with_their_names(change, field):
    data = copy.deepcopy(_tank())
    change(data)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "t.toml", asv_vehicle="bluerov2")
    assert field in str(info.value)


def test_an_unknown_override_is_refused():
    with pytest.raises(ScenarioError, match="--asv-vehicle"):
        load_scenario("tank", asv_vehicle="kayak")


def test_the_plan_file_records_the_platform_and_old_files_are_blueboat_plans():
    raw = plan(load_scenario("tank", asv_vehicle="bluerov2")).plan
    assert raw["asv_vehicle"] == "bluerov2"
    back = parse_plan(json.loads(json.dumps(raw)))
    assert back.asv_vehicle == "bluerov2"
    old = dict(raw)
    del old["asv_vehicle"]
    assert parse_plan(old).asv_vehicle == "blueboat"
    old["asv_vehicle"] = "raft"
    with pytest.raises(PlanFileError, match="asv_vehicle"):
        parse_plan(old)
