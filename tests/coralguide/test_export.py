"""Mission export: QGroundControl .plan and QGC WPL 110 files from a plan dict."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from plan_samples import make_plan

from coralguide.export import (
    ExportOptions,
    MavCmd,
    MavFrame,
    PlanError,
    export_plan,
    plan_waypoints,
    thin_waypoints,
    vehicle_mission,
)

VEHICLE_TYPE = {"asv": 11, "auv": 12}


def _read_wpl(path: Path) -> list[list[str]]:
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [line.split("\t") for line in lines[1:]]
    assert all(len(row) == 12 for row in rows), "every item line has 12 tab-separated fields"
    return rows


def _nav_rows_wpl(rows: list[list[str]]) -> list[tuple[float, float, float]]:
    return [(float(r[8]), float(r[9]), float(r[10])) for r in rows[1:] if int(r[3]) == 16]


def _nav_rows_qgc(doc: dict) -> list[tuple[float, float, float]]:
    return [tuple(item["params"][4:7]) for item in doc["mission"]["items"] if item["command"] == 16]


def _kept_waypoints(plan: dict, vehicle: str, spacing_m: float = 0.5) -> np.ndarray:
    _, points = plan_waypoints(plan, vehicle)
    return points[thin_waypoints(points, spacing_m)]


def _constant_speed_plan(speeds_m_s: list[float], leg_m: float = 2.0) -> dict:
    """A plan whose waypoints sit every ``leg_m`` along a north line, leg i flown at speeds_m_s[i]."""
    plan = make_plan("straight")
    times = np.concatenate([[0.0], np.cumsum([leg_m / v for v in speeds_m_s])])
    plan["waypoints"] = [
        {"t": float(t), "asv": [i * leg_m, 0.0, 0.0], "auv": [i * leg_m + 0.5, 0.0, 5.0]} for i, t in enumerate(times)
    ]
    return plan


# ----------------------------------------------------------------------------------
# Files and structure


@pytest.mark.parametrize("fmt, suffix", [("qgc", ".plan"), ("waypoints", ".waypoints")])
def test_writes_one_file_per_vehicle_named_from_the_stem(tmp_path: Path, fmt: str, suffix: str) -> None:
    stem = tmp_path / "out" / "mission"
    paths = export_plan(make_plan(), stem, fmt)
    assert paths == [tmp_path / "out" / f"mission.asv{suffix}", tmp_path / "out" / f"mission.auv{suffix}"]
    assert all(p.is_file() and p.stat().st_size > 0 for p in paths)


def test_qgc_plan_follows_the_qgroundcontrol_plan_format(tmp_path: Path) -> None:
    plan = make_plan("curved")
    for vehicle, path in zip(("asv", "auv"), export_plan(plan, tmp_path / "m", "qgc")):
        doc = json.loads(path.read_text(encoding="utf-8"))
        assert doc["fileType"] == "Plan" and doc["version"] == 1
        assert isinstance(doc["groundStation"], str) and doc["groundStation"]
        mission = doc["mission"]
        assert mission["version"] == 2
        assert mission["firmwareType"] == 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
        assert mission["vehicleType"] == VEHICLE_TYPE[vehicle]
        assert mission["cruiseSpeed"] > 0 and mission["hoverSpeed"] > 0
        assert mission["cruiseSpeed"] <= plan["limits"][vehicle]["max_speed"]
        home = mission["plannedHomePosition"]
        assert len(home) == 3 and all(isinstance(v, float) for v in home)
        assert doc["geoFence"] == {"version": 2, "circles": [], "polygons": []}
        assert doc["rallyPoints"] == {"version": 2, "points": []}
        items = mission["items"]
        assert [item["doJumpId"] for item in items] == list(range(1, len(items) + 1))
        for item in items:
            assert item["type"] == "SimpleItem"
            assert item["autoContinue"] is True
            assert len(item["params"]) == 7 and all(isinstance(v, (int, float)) for v in item["params"])
            if item["command"] == 16:
                assert item["frame"] == 3  # GLOBAL_RELATIVE_ALT
            else:
                assert item["command"] == 178 and item["frame"] == 2  # DO_CHANGE_SPEED in MAV_FRAME_MISSION


def test_waypoints_file_has_home_first_then_numbered_items(tmp_path: Path) -> None:
    plan = make_plan("curved")
    for vehicle, path in zip(("asv", "auv"), export_plan(plan, tmp_path / "m", "waypoints")):
        rows = _read_wpl(path)
        assert [int(r[0]) for r in rows] == list(range(len(rows)))
        home = rows[0]
        assert (home[1], home[2], home[3], home[11]) == ("1", "0", "16", "1")
        assert float(home[10]) == plan["origin"]["alt_m"]
        first_nav = next(r for r in rows[1:] if r[3] == "16")
        assert (float(home[8]), float(home[9])) == (float(first_nav[8]), float(first_nav[9]))
        assert all(r[1] == "0" for r in rows[1:]), "only home is current"
        assert {r[3] for r in rows[1:]} == {"16", "178"}


def test_waypoints_file_loads_with_pymavlink(tmp_path: Path) -> None:
    mavwp = pytest.importorskip("pymavlink.mavwp")
    plan = make_plan("straight", hold_s=4.0)
    path = export_plan(plan, tmp_path / "m", "waypoints")[1]
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(path))
    rows = _read_wpl(path)
    assert count == len(rows)
    navs = [loader.wp(i) for i in range(1, count) if loader.wp(i).command == 16]
    kept = _kept_waypoints(plan, "auv")
    assert len(navs) == len(kept)
    assert [w.z for w in navs] == pytest.approx((-kept[:, 2]).tolist(), abs=1e-6)


def test_mavlink_numbers_match_pymavlink() -> None:
    mavutil = pytest.importorskip("pymavlink.mavutil")
    m = mavutil.mavlink
    assert MavCmd.NAV_WAYPOINT == m.MAV_CMD_NAV_WAYPOINT
    assert MavCmd.DO_CHANGE_SPEED == m.MAV_CMD_DO_CHANGE_SPEED
    assert MavFrame.GLOBAL_RELATIVE_ALT == m.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert MavFrame.MISSION == m.MAV_FRAME_MISSION
    assert VEHICLE_TYPE == {"asv": m.MAV_TYPE_SURFACE_BOAT, "auv": m.MAV_TYPE_SUBMARINE}
    assert m.MAV_AUTOPILOT_ARDUPILOTMEGA == 3


# ----------------------------------------------------------------------------------
# Geometry


@pytest.mark.parametrize("fmt", ["qgc", "waypoints"])
@pytest.mark.parametrize("shape", ["straight", "curved"])
def test_latitude_longitude_round_trip_to_ned_within_a_centimetre(tmp_path: Path, fmt: str, shape: str) -> None:
    plan = make_plan(shape, hold_s=3.0)
    o = plan["origin"]
    for vehicle, path in zip(("asv", "auv"), export_plan(plan, tmp_path / "m", fmt)):
        if fmt == "qgc":
            navs = _nav_rows_qgc(json.loads(path.read_text(encoding="utf-8")))
        else:
            navs = _nav_rows_wpl(_read_wpl(path))
        kept = _kept_waypoints(plan, vehicle)
        assert len(navs) == len(kept)
        lat, lon, alt = (np.array(c) for c in zip(*navs))
        north, east, _ = pymap3d.geodetic2ned(lat, lon, o["alt_m"] + alt, o["lat_deg"], o["lon_deg"], o["alt_m"])
        horizontal_error = np.hypot(north - kept[:, 0], east - kept[:, 1])
        assert horizontal_error.max() < 0.01


@settings(max_examples=40, deadline=None)
@given(
    lat0=st.floats(-80.0, 80.0),
    lon0=st.floats(-180.0, 180.0),
    north=st.floats(-500.0, 500.0),
    east=st.floats(-500.0, 500.0),
    down=st.floats(0.0, 300.0),
)
def test_round_trip_holds_anywhere_on_earth(lat0: float, lon0: float, north: float, east: float, down: float) -> None:
    plan = make_plan("straight")
    plan["origin"] = {"lat_deg": lat0, "lon_deg": lon0, "alt_m": 12.0}
    plan["waypoints"] = [
        {"t": 0.0, "asv": [0.0, 0.0, 0.0], "auv": [0.0, 0.0, 1.0]},
        {"t": 60.0, "asv": [north, east, 0.0], "auv": [north, east, down]},
    ]
    mission = vehicle_mission(plan, "auv")
    nav = [item for item in mission.items if item.command == MavCmd.NAV_WAYPOINT][-1]
    lat, lon, alt = nav.params[4:7]
    n, e, _ = pymap3d.geodetic2ned(lat, lon, 12.0 + alt, lat0, lon0, 12.0)
    assert math.hypot(n - north, e - east) < 0.01
    assert alt == pytest.approx(-down, abs=1e-9)


@pytest.mark.parametrize("fmt", ["qgc", "waypoints"])
def test_altitude_is_minus_down_negative_underwater_zero_on_the_surface(tmp_path: Path, fmt: str) -> None:
    plan = make_plan("curved")
    paths = export_plan(plan, tmp_path / "m", fmt)
    for vehicle, path in zip(("asv", "auv"), paths):
        text = path.read_text(encoding="utf-8")
        navs = _nav_rows_qgc(json.loads(text)) if fmt == "qgc" else _nav_rows_wpl(_read_wpl(path))
        alts = np.array([n[2] for n in navs])
        kept = _kept_waypoints(plan, vehicle)
        assert alts == pytest.approx(-kept[:, 2], abs=1e-6)
        if vehicle == "auv":
            assert np.all(alts < 0)
        else:
            assert np.all(alts == 0.0)
            assert "-0.0" not in text


def test_waypoint_yaw_is_the_planned_heading_in_degrees() -> None:
    plan = make_plan("straight")
    mission = vehicle_mission(plan, "asv")
    yaws = [item.params[3] for item in mission.items if item.command == MavCmd.NAV_WAYPOINT]
    assert all(0.0 <= y < 360.0 for y in yaws)
    bearing = math.degrees(math.atan2(5.0, 12.0))  # the sample line runs 12 m north, 5 m east
    assert yaws[len(yaws) // 2] == pytest.approx(bearing, abs=0.01)


# ----------------------------------------------------------------------------------
# Items: thinning and speeds


def test_waypoints_closer_than_the_spacing_are_thinned_keeping_first_and_last() -> None:
    plan = make_plan("straight", hold_s=10.0)  # the ASV waits at its start while the AUV dives
    wp_t, asv_points = plan_waypoints(plan, "asv")
    asv = vehicle_mission(plan, "asv")
    auv = vehicle_mission(plan, "auv")
    assert asv.waypoint_indices[0] == 0 and asv.waypoint_indices[-1] == len(wp_t) - 1
    assert len(asv.waypoint_indices) < len(auv.waypoint_indices) <= len(wp_t)
    kept = asv_points[list(asv.waypoint_indices)]
    assert np.all(np.linalg.norm(np.diff(kept, axis=0), axis=1) >= 0.5)


def test_wider_spacing_keeps_fewer_waypoints() -> None:
    plan = make_plan("curved")
    dense = vehicle_mission(plan, "auv", options=ExportOptions(min_spacing_m=0.5))
    sparse = vehicle_mission(plan, "auv", options=ExportOptions(min_spacing_m=3.0))
    assert 2 <= len(sparse.waypoint_indices) < len(dense.waypoint_indices)


@settings(max_examples=150, deadline=None)
@given(
    points=st.lists(st.tuples(*[st.floats(-20.0, 20.0)] * 3), min_size=1, max_size=40),
    spacing=st.floats(0.01, 10.0),
)
def test_thinning_properties(points: list[tuple[float, float, float]], spacing: float) -> None:
    p = np.array(points)
    kept = thin_waypoints(p, spacing)
    assert kept[0] == 0 and kept[-1] == len(p) - 1
    assert kept == sorted(set(kept))
    gaps = np.linalg.norm(np.diff(p[kept], axis=0), axis=1)
    if len(kept) > 2:
        assert np.all(gaps >= spacing)
    # Thinning an already thinned list keeps it whole.
    assert thin_waypoints(p[kept], spacing) == list(range(len(kept)))


def test_one_speed_command_when_the_speed_is_constant() -> None:
    mission = vehicle_mission(_constant_speed_plan([0.4] * 6), "asv")
    speeds = [item for item in mission.items if item.command == MavCmd.DO_CHANGE_SPEED]
    navs = [item for item in mission.items if item.command == MavCmd.NAV_WAYPOINT]
    assert len(navs) == 7 and len(speeds) == 1
    assert mission.items[0] is speeds[0], "the first leg's speed comes before the first waypoint"
    assert speeds[0].params[:3] == pytest.approx((1.0, 0.4, -1.0))  # ground speed, m/s, throttle unchanged


def test_speed_command_follows_the_waypoint_where_the_speed_changes() -> None:
    mission = vehicle_mission(_constant_speed_plan([0.3, 0.3, 0.3, 0.6, 0.6, 0.31]), "asv")
    kinds = ["S" if item.command == MavCmd.DO_CHANGE_SPEED else "W" for item in mission.items]
    # 7 waypoints W0..W6: 0.6 after W3 (start of the 4th leg), 0.31 after W5 (the last leg).
    assert "".join(kinds) == "SWWWWSWWSW"
    speeds = [item.params[1] for item in mission.items if item.command == MavCmd.DO_CHANGE_SPEED]
    assert speeds == pytest.approx([0.3, 0.6, 0.31])


def test_small_speed_changes_add_no_command() -> None:
    mission = vehicle_mission(_constant_speed_plan([0.40, 0.41, 0.39, 0.40]), "asv")
    assert sum(item.command == MavCmd.DO_CHANGE_SPEED for item in mission.items) == 1


def test_speeds_are_clamped_to_the_vehicle_limit() -> None:
    plan = _constant_speed_plan([2.0, 0.2])  # 2 m/s is above the ASV's 0.8 m/s limit
    speeds = [item.params[1] for item in vehicle_mission(plan, "asv").items if item.command == MavCmd.DO_CHANGE_SPEED]
    assert speeds == pytest.approx([0.8, 0.2])


def test_item_counts_match_between_the_two_formats(tmp_path: Path) -> None:
    plan = make_plan("curved", hold_s=6.0)
    qgc = export_plan(plan, tmp_path / "a", "qgc")
    wpl = export_plan(plan, tmp_path / "b", "waypoints")
    for vehicle, q, w in zip(("asv", "auv"), qgc, wpl):
        doc_items = json.loads(q.read_text(encoding="utf-8"))["mission"]["items"]
        rows = _read_wpl(w)
        mission = vehicle_mission(plan, vehicle)
        assert len(doc_items) == len(rows) - 1 == len(mission.items)
        assert [i["command"] for i in doc_items] == [int(r[3]) for r in rows[1:]]


def test_export_does_not_modify_the_plan(tmp_path: Path) -> None:
    plan = make_plan("curved", hold_s=2.0)
    before = copy.deepcopy(plan)
    export_plan(plan, tmp_path / "m", "qgc")
    export_plan(plan, tmp_path / "m", "waypoints")
    assert plan == before


# ----------------------------------------------------------------------------------
# Bad input


def _without(plan: dict, dotted: str) -> dict:
    node = plan
    keys = dotted.split(".")
    for key in keys[:-1]:
        node = node[key]
    del node[keys[-1]]
    return plan


@pytest.mark.parametrize(
    "field",
    ["origin", "origin.lat_deg", "t", "vehicles.auv", "vehicles.asv.yaw", "limits.auv.max_speed", "waypoints"],
)
def test_missing_field_is_named_in_the_error(tmp_path: Path, field: str) -> None:
    plan = _without(make_plan(), field)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")) as info:
        export_plan(plan, tmp_path / "m", "qgc")
    assert "coralguide plan" in str(info.value), "the message says how to fix it"
    assert list(tmp_path.iterdir()) == [], "nothing is written for a bad plan"


def test_not_a_coralguide_plan_is_refused(tmp_path: Path) -> None:
    qgc_doc = {"fileType": "Plan", "version": 1, "mission": {}}
    with pytest.raises(PlanError, match="format") as info:
        export_plan(qgc_doc, tmp_path / "m", "qgc")
    assert "coralguide-plan" in str(info.value)
    with pytest.raises(ValueError, match="JSON object"):
        export_plan([1, 2, 3], tmp_path / "m", "qgc")  # type: ignore[arg-type]


def test_unsupported_version_is_refused(tmp_path: Path) -> None:
    plan = make_plan()
    plan["version"] = 2
    with pytest.raises(PlanError, match="version") as info:
        export_plan(plan, tmp_path / "m", "waypoints")
    assert info.value.field == "version"


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda p: p["vehicles"]["asv"]["yaw"].pop(), "vehicles.asv.yaw"),
        (lambda p: p["waypoints"][1].update(auv=[1.0, 2.0]), r"waypoints\[1\]\.auv"),
        (lambda p: p["waypoints"][2].update(t=-5.0), "waypoints"),
        (lambda p: p["origin"].update(lat_deg="56N"), r"origin\.lat_deg"),
        (lambda p: p["origin"].update(lat_deg=123.0), r"origin\.lat_deg"),
        (lambda p: p["limits"]["asv"].update(max_speed=0.0), r"limits\.asv\.max_speed"),
        (lambda p: p.update(t=[0.0, 0.2, 0.1] + p["t"][3:]), "t"),
    ],
)
def test_malformed_field_is_named_in_the_error(tmp_path: Path, mutate, field: str) -> None:
    plan = make_plan()
    mutate(plan)
    with pytest.raises(PlanError, match=field):
        export_plan(plan, tmp_path / "m", "qgc")


def test_unknown_format_lists_the_choices(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="qgc.*waypoints"):
        export_plan(make_plan(), tmp_path / "m", "kml")
    assert list(tmp_path.iterdir()) == []
