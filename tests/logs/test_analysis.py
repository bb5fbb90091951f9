"""`coralguide analyze` numbers against values the tests compute on their own from the
flight model of run_samples.py (ground truth goes through SIM_STATE's 1e-7 degree
integers, so positions are good to ~6 mm)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from run_samples import MISSION0_S, FlightModel, write_run, planned

from coralguide.metrics import plan_metrics
from coralguide.planfile import parse_plan
from coralguide.tether import catenary_batch
from coralguide.verify import check_plan
from logs.analysis import analyze
from logs.rundata import load_mcap

QUANT_MM = 6.5  # half a 1e-7 degree step of latitude is 5.6 mm; of longitude here 3.1 mm


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    model = FlightModel()
    path = tmp_path_factory.mktemp("an") / "run.mcap"
    write_run(path, model)
    return model, analyze(load_mcap(path))


def _running_window(model: FlightModel) -> tuple[float, float]:
    m = model.state_times()
    running = m[np.array(model.states(m)) == "running"]
    return float(running[0]), float(running[-1])


def _expected_deviation(model: FlightModel, vehicle: str, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pid, tau = model.plan_clock(m)
    return model.truth(vehicle, m) - model.plan_position(vehicle, pid, tau), model.plan_velocity(vehicle, pid, tau)


def test_deviation_per_axis_against_the_plan_clock(flown) -> None:
    model, analysis = flown
    lo, hi = _running_window(model)
    m = model.truth_times()
    m = m[(m >= lo) & (m <= hi)]
    for v in ("asv", "auv"):
        got = analysis.summary["sources"]["truth"]["deviation"][v]
        dev, _ = _expected_deviation(model, v, m)
        assert got["samples"] == len(m)
        np.testing.assert_allclose(got["mean_abs_mm"], 1000 * np.abs(dev).mean(axis=0), atol=QUANT_MM / 2)
        np.testing.assert_allclose(got["max_abs_mm"], 1000 * np.abs(dev).max(axis=0), atol=QUANT_MM)
        assert got["mean_3d_mm"] == pytest.approx(1000 * np.linalg.norm(dev, axis=1).mean(), abs=QUANT_MM / 2)


def test_along_and_cross_track(flown) -> None:
    model, analysis = flown
    lo, hi = _running_window(model)
    m = model.truth_times()
    m = m[(m >= lo) & (m <= hi)]
    for v in ("asv", "auv"):
        dev, vel = _expected_deviation(model, v, m)
        speed = np.linalg.norm(vel, axis=1)
        moving = speed > 0.05
        u = vel[moving] / speed[moving, None]
        along = np.einsum("ij,ij->i", dev[moving], u)
        cross = np.linalg.norm(dev[moving] - along[:, None] * u, axis=1)
        got = analysis.summary["sources"]["truth"]["deviation"][v]
        assert got["along_mean_mm"] == pytest.approx(1000 * along.mean(), abs=QUANT_MM / 2)
        assert got["cross_mean_mm"] == pytest.approx(1000 * cross.mean(), abs=QUANT_MM / 2)
    auv = analysis.summary["sources"]["truth"]["deviation"]["auv"]
    assert auv["along_mean_mm"] < -50  # the AUV lags: behind the plan, not beside it
    assert analysis.summary["sources"]["truth"]["deviation"]["asv"]["cross_mean_mm"] == pytest.approx(1000 * np.hypot(0.3, 0.05 / np.sqrt(2)), abs=8)


def test_arrival_skew_is_in_mission_seconds(flown) -> None:
    """The AUV is 0.5 plan-seconds late; the simulator runs twice as fast as the wall
    clock, so a wall-clock analysis would see 0.25 s."""
    model, analysis = flown
    rows = analysis.summary["sources"]["truth"]["arrivals"]["waypoints"]
    interior = [r for r in rows[:-1] if "skew_s" in r]
    assert len(interior) >= len(rows) - 3
    skews = np.array([r["skew_s"] for r in interior])
    assert skews.mean() == pytest.approx(-model.auv_lag_s, abs=0.03)
    assert np.all(np.abs(skews + model.auv_lag_s) < 0.1)
    assert np.allclose([r["asv_late_s"] for r in interior], 0.0, atol=0.1)
    assert np.allclose([r["auv_late_s"] for r in interior], model.auv_lag_s, atol=0.1)


def test_a_vehicle_slow_into_a_waypoint_has_no_arrival_there(tmp_path) -> None:
    """Open water, the AUV first: the boat reaches its goal early and waits there while the
    AUV walks on; those waypoints are the boat's "slow" ones and carry no skew."""
    model = FlightModel(plan=planned("open", "auv"))
    write_run(tmp_path / "run.mcap", model)
    summary = analyze(load_mcap(tmp_path / "run.mcap")).summary["sources"]["truth"]["arrivals"]
    plan = model.data[0]
    speed = {v: np.linalg.norm(np.diff(np.asarray(plan.waypoints[v]), axis=0), axis=1) / np.diff(plan.waypoint_t_s) for v in ("asv", "auv")}
    slow = speed["asv"] < 0.1
    assert slow.sum() >= 5, "the plan has the boat waiting at its goal"
    rows = summary["waypoints"]
    assert [bool(r.get("asv_slow")) for r in rows] == slow.tolist()
    assert [bool(r.get("auv_slow")) for r in rows] == (speed["auv"] < 0.1).tolist()
    assert not any("skew_s" in r for r in rows if r.get("asv_slow") or r.get("auv_slow"))
    assert summary["summary"]["both_moving"] == int((~slow & (speed["auv"] >= 0.1)).sum())
    assert summary["summary"]["with_both"] >= summary["summary"]["both_moving"] - 1


class _ParksShortOfItsGoal(FlightModel):
    """Open water, the AUV first: the boat sails its plan exactly (no offsets) but pulls up 3 cm
    short of the waypoint where its plan parks it, and 3 s later creeps over the line at 1 cm/s."""

    def park(self) -> int:
        plan = self.data[0]
        speed = np.linalg.norm(np.diff(np.asarray(plan.waypoints["asv"]), axis=0), axis=1) / np.diff(plan.waypoint_t_s)
        slow = speed < 0.1
        return int(next(j for j in range(len(slow) - 1) if not slow[j] and slow[j + 1])) + 1

    def truth(self, vehicle: str, mission_s: np.ndarray) -> np.ndarray:
        out = super().truth(vehicle, mission_s)
        if vehicle != "asv":
            return out
        plan, k = self.data[0], self.park()
        goal = np.asarray(plan.waypoints["asv"][k])
        approach = goal - np.asarray(plan.waypoints["asv"][k - 1])
        approach /= np.linalg.norm(approach)
        _, tau = self.plan_clock(mission_s)
        past = (out - goal) @ approach
        limit = -0.03 + 0.01 * np.maximum(0.0, tau - plan.waypoint_t_s[k] - 3.0)
        held = (tau > plan.waypoint_t_s[k - 1]) & (past > limit)
        out[held] -= (past - limit)[held, None] * approach
        return out


def test_a_vehicle_that_pulls_up_just_short_of_where_it_parks_arrives_when_it_gets_there(tmp_path) -> None:
    model = _ParksShortOfItsGoal(plan=planned("open", "auv"), asv_cross_m=0.0, asv_heave_m=0.0)
    write_run(tmp_path / "run.mcap", model)
    rows = analyze(load_mcap(tmp_path / "run.mcap")).summary["sources"]["truth"]["arrivals"]["waypoints"]
    k = model.park()
    row = next(r for r in rows if r["index"] == k)
    # within the arrival radius of it when its plan was (the plan's own last stretch counted on):
    # on time, not 6 s late (the creep over the line)
    assert abs(row["asv_late_s"]) < 0.15, row
    final = rows[-1]  # where both plans come to rest: the AUV, 0.5 s behind its plan all along, is 0.5 s late there too
    assert final["auv_late_s"] == pytest.approx(model.auv_lag_s, abs=0.15), final


class _HeldBesideItsGoal(_ParksShortOfItsGoal):
    """The AUV first in open water: the boat flies its plan exactly, but over its last metre into
    where its plan parks it (to the end: its goal) a current sets it ``beside_m`` off, 60 degrees
    off its approach (half that short, the rest across), as one held downstream of its goal."""

    beside_m = 0.1

    def truth(self, vehicle: str, mission_s: np.ndarray) -> np.ndarray:
        out = FlightModel.truth(self, vehicle, mission_s)
        if vehicle != "asv":
            return out
        points = np.asarray(self.data[0].waypoints["asv"])
        k = self.park()
        goal = points[-1]  # the plan creeps the last centimetre from points[k] to it
        approach = goal - points[k - 1]
        approach /= np.linalg.norm(approach)
        off = -math.cos(math.radians(60)) * approach + math.sin(math.radians(60)) * np.array([-approach[1], approach[0], 0.0])
        to_go = np.linalg.norm((out - goal)[:, :2], axis=1)
        out += (self.beside_m * np.clip(1.0 - to_go, 0.0, 1.0))[:, None] * off
        return out


def test_a_vehicle_held_beside_its_goal_arrives_when_it_reaches_it_and_its_miss_is_reported(tmp_path) -> None:
    model = _HeldBesideItsGoal(plan=planned("open", "auv"), asv_cross_m=0.0, asv_heave_m=0.0, auv_lag_s=0.0)
    points = np.asarray(model.data[0].waypoints["asv"])
    assert np.allclose(points[model.park():], points[-1], atol=0.05), "the boat parks at its goal"
    write_run(tmp_path / "run.mcap", model)
    truth = analyze(load_mcap(tmp_path / "run.mcap")).summary["sources"]["truth"]
    row = next(r for r in truth["arrivals"]["waypoints"] if r["index"] == model.park())
    # 10 cm off its goal the boat never comes within 5 cm of it, nor crosses the plane through it
    # (it used to have no arrival); within the arrival radius it arrives on time, give or take
    # the corner it cuts to the radius, as its plan still moved there
    assert abs(row["asv_late_s"]) < 0.4, row
    assert truth["goals"]["asv"]["end_mm"] == pytest.approx(1000 * model.beside_m, abs=QUANT_MM)
    assert truth["goals"]["asv"]["closest_mm"] <= truth["goals"]["asv"]["end_mm"]
    assert truth["goals"]["asv"]["plan_done"]
    assert truth["goals"]["auv"]["end_mm"] < QUANT_MM, truth["goals"]["auv"]


def test_estimate_against_ground_truth(flown) -> None:
    model, analysis = flown
    evt = analysis.summary["estimate_vs_truth"]
    for v in ("asv", "auv"):
        np.testing.assert_allclose(evt[v]["mean_abs_mm"], 1000 * np.abs(model.estimate_error[v]), atol=QUANT_MM / 2)
    est = analysis.summary["sources"]["estimate"]["deviation"]["auv"]
    lo, hi = _running_window(model)
    m = model.state_times()
    m = m[(m >= lo) & (m <= hi)]
    dev, _ = _expected_deviation(model, "auv", m)
    np.testing.assert_allclose(est["mean_abs_mm"], 1000 * np.abs(dev + np.asarray(model.estimate_error["auv"])).mean(axis=0), atol=0.5)


def test_tether_and_clearance(flown) -> None:
    model, analysis = flown
    lo, hi = _running_window(model)
    m = np.arange(lo, hi, 0.02)
    plan = model.data[0]
    a = model.truth("asv", m) + plan.asv_attach_ned
    b = model.truth("auv", m) + plan.auv_attach_ned
    dist = np.linalg.norm(a - b, axis=1)
    got = analysis.summary["sources"]["truth"]["tether"]
    assert got["distance_mean_m"] == pytest.approx(dist.mean(), abs=0.005)
    assert got["distance_max_m"] == pytest.approx(dist.max(), abs=0.01)
    assert got["slack_min_m"] == pytest.approx(plan.tether_length_m - dist.max(), abs=0.01)
    assert got["time_above_90pct_s"] == pytest.approx(0.02 * np.sum(dist / plan.tether_length_m > 0.9), abs=0.3)
    shapes = catenary_batch(a, b, plan.tether_length_m, 64)
    assert got["tether_obstacle_min_m"] == pytest.approx(plan.world.obstacle_distance(shapes.points[:, 1:-1]).min(), abs=0.02)
    assert got["tether_seabed_min_m"] == pytest.approx(plan.world.seabed.clearance(shapes.points[:, 1:-1]).min(), abs=0.02)
    auv_body = plan.world.obstacle_distance(model.truth("auv", m)) - plan.limits["auv"].radius_m
    assert got["auv_obstacle_min_m"] == pytest.approx(auv_body.min(), abs=0.02)


def test_flown_table1_of_a_perfect_flight_is_the_plans(tmp_path) -> None:
    """Flown exactly as planned, the flown Table I equals coralguide.metrics of the plan."""
    model = FlightModel(asv_cross_m=0.0, asv_heave_m=0.0, auv_lag_s=0.0, speedup=1.0,
                        estimate_error={"asv": (0.0, 0.0, 0.0), "auv": (0.0, 0.0, 0.0)})  # fmt: skip
    path = tmp_path / "perfect.mcap"
    write_run(path, model, other_telemetry=False)
    analysis = analyze(load_mcap(path))
    data = parse_plan(model.plan)
    want = plan_metrics(data, check_plan(data))
    got = analysis.summary["sources"]["estimate"]["table1"]
    for key in ("LASV", "LAUV", "AVGD"):
        assert got[key] == pytest.approx(want[key], rel=0.01), key
    for key in ("STDS", "STDU", "STDT"):
        assert got[key] == pytest.approx(want[key], abs=0.01), key
    assert got["DOBS"] == pytest.approx(want["DOBS"], abs=0.02)
    assert got["NC"] == want["NC"] == 0 and got["NT"] == want["NT"] == 0
    assert got["DURATION"] == pytest.approx(want["DURATION"], abs=0.15)
    dev = analysis.summary["sources"]["estimate"]["deviation"]
    assert dev["asv"]["max_3d_mm"] < 1.0 and dev["auv"]["max_3d_mm"] < 1.0


def test_replans_judge_each_sample_against_the_plan_in_force(tmp_path) -> None:
    model = FlightModel(replan_at_s=20.0)
    path = tmp_path / "replan.mcap"
    write_run(path, model)
    analysis = analyze(load_mcap(path))
    s = analysis.summary
    assert s["replans"]["RFRQ"] == 1 and len(s["replans"]["events"]) == 1
    # Plan 1 is plan 0 moved 0.5 m north: judged against plan 0, the ASV would be ~0.5 m off.
    asv = s["sources"]["truth"]["deviation"]["asv"]
    assert asv["max_3d_mm"] < 1000 * np.hypot(0.3, 0.05) + QUANT_MM
    rows = s["sources"]["truth"]["arrivals"]["waypoints"]
    assert any(r["plan_id"] == 1 and "skew_s" in r for r in rows)


def test_a_run_without_ground_truth_is_judged_by_its_estimate(tmp_path) -> None:
    from logs.recorder import RunRecorder
    from run_samples import snapshot

    model = FlightModel()
    path = tmp_path / "no-truth.mcap"
    with RunRecorder.open(path) as rec:
        rec.write_plan(model.plan, int(model.log_ns(MISSION0_S)) - 1)
        for m in model.state_times():
            rec.write_state(snapshot(model, float(m), 0), int(model.log_ns(m)))
    s = analyze(load_mcap(path)).summary
    assert set(s["sources"]) == {"estimate"} and s["estimate_vs_truth"] is None
    flown_s = float(model.data[0].t_s[-1])  # every state of the plan's run is judged
    assert s["sources"]["estimate"]["deviation"]["auv"]["samples"] >= 0.95 * flown_s * model.state_rate_hz


def test_a_run_that_never_flew_its_plan_says_so(tmp_path) -> None:
    from logs.recorder import RunRecorder
    from logs.report import format_report
    from run_samples import snapshot

    model = FlightModel()
    path = tmp_path / "preflight.mcap"
    with RunRecorder.open(path) as rec:
        rec.write_plan(model.plan, int(model.log_ns(MISSION0_S)) - 1)
        for m in model.state_times()[:30]:
            s = snapshot(model, float(m), 0)
            s["state"] = "preflight"
            rec.write_state(s, int(model.log_ns(m)))
    s = analyze(load_mcap(path)).summary
    assert s["flown_s"] == 0.0 and any("never flown" in w for w in s["warnings"])
    assert s["sources"]["estimate"]["deviation"]["auv"] is None and s["sources"]["estimate"]["tether"] is None
    text = format_report(s)
    assert "never flown" in text and "  AUV north mean / max" in text
