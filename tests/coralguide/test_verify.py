"""The independent plan checker: clean plans pass, every injected violation is found, with when."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
from plan_samples import make_plan

from coralguide.planfile import parse_plan
from coralguide.planner import plan as make_coralguide_plan
from coralguide.scenario import load_scenario
from coralguide.tether import catenary_batch
from coralguide.verify import CHECK_TETHER_POINTS, Violation, check_plan

DT = 0.1


def _clean(**kwargs: Any) -> dict[str, Any]:
    """The synthetic plan with an AUV speed limit its descent respects."""
    plan = make_plan(**kwargs)
    plan["limits"]["auv"]["max_speed"] = 1.0
    return plan


def _index(plan: dict, t: float) -> int:
    return int(round(t / DT))


def _violations(plan: dict, kind: str | None = None, subject: str | None = None) -> list[Violation]:
    report = check_plan(parse_plan(plan))
    return [v for v in report.violations if (kind is None or v.kind == kind) and (subject is None or v.subject == subject)]


def _smoothstep_inverse(y: float) -> float:
    lo, hi = 0.0, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 3 * mid**2 - 2 * mid**3 < y else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.fixture(scope="module")
def bop_plan() -> dict[str, Any]:
    return make_coralguide_plan(load_scenario("bop")).plan


# ----------------------------------------------------------------------------------
# Clean plans


@pytest.mark.parametrize("kwargs", [{}, {"shape": "curved"}, {"hold_s": 4.0}, {"seabed_grid": True}])
def test_clean_synthetic_plans_pass(kwargs: dict) -> None:
    report = check_plan(parse_plan(_clean(**kwargs)))
    assert report.ok, [str(v) for v in report.violations]
    assert report.violations == [] and report.count({"collision", "speed"}) == 0


def test_a_real_plan_passes_with_its_clearances_measured(bop_plan: dict) -> None:
    data = parse_plan(bop_plan)
    report = check_plan(data)
    assert report.ok, [str(v) for v in report.violations]
    ins = report.inspection
    assert ins is not None
    assert ins.t_s[0] == 0.0 and ins.t_s[-1] == pytest.approx(data.t_s[-1])
    assert np.max(np.diff(ins.t_s)) <= 0.025 + 1e-9
    assert ins.tether_points.shape == (len(ins.t_s), CHECK_TETHER_POINTS, 3)
    for v in ("asv", "auv"):
        assert ins.body_obstacle_m[v].min() >= 0 and ins.body_seabed_m[v].min() >= 0
    assert ins.tether_obstacle_m.min() >= 0 and ins.tether_seabed_m.min() >= 0
    assert ins.chord_m.max() <= data.tether_length_m


def test_dense_samples_pass_through_the_plan_samples() -> None:
    plan = _clean(shape="curved")
    data = parse_plan(plan)
    ins = check_plan(data).inspection
    at = np.searchsorted(ins.t_s, data.t_s)
    for v in ("asv", "auv"):
        np.testing.assert_allclose(ins.position[v][at], data.position[v], atol=1e-9)


# ----------------------------------------------------------------------------------
# Injected violations


def test_a_sample_moved_into_an_obstacle_is_a_collision_at_its_time() -> None:
    plan = _clean()
    i = _index(plan, 15.0)
    plan["vehicles"]["auv"]["position"][i] = [3.0, -6.0, 8.0]  # inside the box obstacle
    found = _violations(plan, "collision", "auv")
    assert len(found) == 1
    v = found[0]
    assert v.start_s <= 15.0 <= v.end_s and v.end_s - v.start_s < 0.2
    assert "inside an obstacle" in v.detail
    assert str(v).startswith(f"t={v.start_s:.2f}-{v.end_s:.2f} s: auv: collision: ")


def test_a_sample_moved_into_the_seabed() -> None:
    plan = _clean()
    for i in range(_index(plan, 20.0), _index(plan, 21.0) + 1):
        plan["vehicles"]["auv"]["position"][i][2] = 9.9
        plan["vehicles"]["auv"]["velocity"][i][2] = 0.0
    found = _violations(plan, "seabed", "auv")
    assert len(found) == 1 and found[0].start_s <= 20.0 and found[0].end_s >= 21.0
    assert "0.250 m into the seabed" in found[0].detail


def test_a_shorter_tether_is_overstretched_from_when_the_auv_is_too_deep() -> None:
    # The AUV dives from 2 to 7 m with a smoothstep; with 5 m of tether the ends are too
    # far apart once down - 0.25 > sqrt(5^2 - 1) (horizontal offset 1 m).
    plan = _clean()
    plan["tether"]["length_m"] = 5.0
    down = 0.25 + math.sqrt(24.0)
    t_over = 30.0 * _smoothstep_inverse((down - 2.0) / 5.0)
    found = _violations(plan, "tether_length")
    assert len(found) == 1
    assert found[0].subject == "tether"
    assert found[0].start_s == pytest.approx(t_over, abs=0.03)
    assert found[0].end_s == pytest.approx(30.0)
    assert "tether is 5.000 m" in found[0].detail


def test_an_auv_pulled_away_stretches_the_tether_while_it_is_away() -> None:
    plan = _clean()
    for i in range(_index(plan, 10.0), _index(plan, 12.0) + 1):
        plan["vehicles"]["auv"]["position"][i][0] += 9.0
    found = _violations(plan, "tether_length")
    assert len(found) == 1
    assert 9.8 <= found[0].start_s <= 10.0 and 12.0 <= found[0].end_s <= 12.2


def test_speed_over_the_limit_is_reported_for_its_samples() -> None:
    plan = _clean()
    for i in range(_index(plan, 5.0), _index(plan, 6.0) + 1):
        plan["vehicles"]["asv"]["velocity"][i] = [1.0, 0.5, 0.0]
    found = _violations(plan, "speed", "asv")
    assert len(found) == 1
    assert (found[0].start_s, found[0].end_s) == pytest.approx((5.0, 6.0))
    assert found[0].detail == "1.118 m/s, limit 0.800 m/s"
    assert _violations(plan, "speed", "auv") == []


def test_a_plan_flown_too_fast_breaks_speed_and_acceleration() -> None:
    plan = _clean(duration_s=8.0)
    kinds = {(v.kind, v.subject) for v in _violations(plan)}
    assert {("speed", "asv"), ("speed", "auv"), ("accel", "asv"), ("accel", "auv")} <= kinds


def test_a_sample_moved_sideways_breaks_speed_acceleration_and_the_velocity_column(bop_plan: dict) -> None:
    # One mid-mission AUV sample 0.3 m sideways, the velocity column untouched: 3 m/s
    # between samples. The positions say so, whatever the velocity column says.
    plan = copy.deepcopy(bop_plan)
    i = len(plan["t"]) // 2
    plan["vehicles"]["auv"]["position"][i][1] += 0.3
    t_i = plan["t"][i]
    for kind in ("speed", "accel", "velocity"):
        found = _violations(plan, kind, "auv")
        assert len(found) == 1, kind
        # The steps (or, for the acceleration, the triples of samples) that touch sample i.
        assert found[0].start_s <= t_i <= found[0].end_s and found[0].end_s - found[0].start_s <= 0.4 + 1e-9
    assert "from the positions" in _violations(plan, "speed", "auv")[0].detail
    assert _violations(plan, None, "asv") == []


def test_a_velocity_column_that_is_not_the_derivative_is_found() -> None:
    # Positions untouched, the ASV's velocity column 5 % high for a second.
    plan = _clean()
    for i in range(_index(plan, 10.0), _index(plan, 11.0) + 1):
        plan["vehicles"]["asv"]["velocity"][i] = (1.05 * np.array(plan["vehicles"]["asv"]["velocity"][i])).tolist()
    found = _violations(plan, "velocity", "asv")
    assert found and all(9.9 <= v.start_s and v.end_s <= 11.1 + 1e-9 for v in found)
    assert "tolerance 0.01 m/s" in found[0].detail
    assert _violations(plan, "speed") == [] and _violations(plan, "accel") == []


def test_a_corner_in_the_positions_is_found_even_if_the_velocity_turns_smoothly() -> None:
    # The curved ASV track, with its positions from t = 12 s replaced by a straight run
    # in the direction it had at t = 12: the corner in the positions is a jump in
    # their derivative, an acceleration the synthetic velocities do not show.
    plan = _clean(shape="curved")
    k = _index(plan, 12.0)
    pos = np.array(plan["vehicles"]["asv"]["position"])
    heading = pos[k] - pos[k - 1]
    turn = np.array([-heading[1], heading[0], 0.0])
    pos[k + 1 :] = pos[k] + np.outer(np.arange(1, len(pos) - k), turn)
    plan["vehicles"]["asv"]["position"] = pos.tolist()
    found = _violations(plan, "accel", "asv")
    assert found and found[0].start_s <= 12.0 <= found[0].end_s


def test_a_boat_turning_tighter_than_it_can_is_found_with_its_radius() -> None:
    plan = _clean(shape="curved")  # a 7 m quarter circle
    plan["limits"]["asv"]["min_turn_radius"] = 6.0
    assert _violations(plan, "turn") == []
    plan["limits"]["asv"]["min_turn_radius"] = 7.5
    found = _violations(plan, "turn", "asv")
    assert len(found) == 1
    assert found[0].detail.startswith("turning radius 7.0") and found[0].detail.endswith("limit 7.500 m")
    # The AUV has no turning radius: its own curve is never a turn violation.
    assert _violations(plan, "turn", "auv") == []


def test_turn_curvature_from_positions_is_exact_on_a_circle_and_zero_on_a_line() -> None:
    from coralguide.verify import turn_curvature

    ang = np.linspace(0.0, 2.0, 300)
    circle = np.column_stack([2.5 * np.sin(ang), 2.5 * (1 - np.cos(ang)), np.zeros(300)])
    kappa, has = turn_curvature(circle)
    np.testing.assert_allclose(kappa[has], 0.4, rtol=1e-9)
    assert not has[0] and not has[-1] and has[150]
    line = np.column_stack([np.linspace(0, 5, 50), np.zeros(50), np.zeros(50)])
    np.testing.assert_allclose(turn_curvature(line)[0], 0.0, atol=1e-12)
    # A vehicle standing still has no curvature to measure.
    assert not turn_curvature(np.zeros((20, 3)))[1].any()


def test_a_moved_waypoint_breaks_synchronization() -> None:
    plan = _clean()
    plan["waypoints"][3]["auv"][0] += 1.0
    found = _violations(plan, "sync")
    assert len(found) == 1
    v = found[0]
    assert (v.subject, v.start_s, v.end_s) == ("auv", plan["waypoints"][3]["t"], plan["waypoints"][3]["t"])
    assert v.detail == "waypoint 3 missed by 1.000 m"
    assert str(v) == f"t={v.start_s:.2f} s: auv: sync: waypoint 3 missed by 1.000 m"


def test_a_late_waypoint_is_missed_by_both_vehicles() -> None:
    plan = _clean()
    plan["waypoints"][5]["t"] += 1.0  # mid-transit: both vehicles are elsewhere a second later
    found = _violations(plan, "sync")
    assert {v.subject for v in found} == {"asv", "auv"}


def test_waypoint_times_going_backwards() -> None:
    plan = _clean()
    plan["waypoints"][2]["t"], plan["waypoints"][3]["t"] = plan["waypoints"][3]["t"], plan["waypoints"][2]["t"]
    assert any(v.subject == "plan" and "backwards" in v.detail for v in _violations(plan, "sync"))


def test_a_gap_in_the_samples() -> None:
    plan = _clean()
    drop = set(range(_index(plan, 10.0) + 1, _index(plan, 10.5)))
    plan["t"] = [t for i, t in enumerate(plan["t"]) if i not in drop]
    for v in ("asv", "auv"):
        for key in ("position", "velocity", "yaw"):
            plan["vehicles"][v][key] = [x for i, x in enumerate(plan["vehicles"][v][key]) if i not in drop]
    found = _violations(plan, "sampling")
    assert len(found) == 1
    assert (found[0].start_s, found[0].end_s) == pytest.approx((10.0, 10.5))
    assert "0.500 s apart" in found[0].detail


def test_asv_leaving_the_surface() -> None:
    plan = _clean()
    for i in range(_index(plan, 10.0), _index(plan, 11.0) + 1):
        plan["vehicles"]["asv"]["position"][i][2] = 0.5
    found = _violations(plan, "surface", "asv")
    assert len(found) == 1 and found[0].start_s < 10.0 + 1e-9 and found[0].end_s > 11.0 - 1e-9


def test_leaving_the_bounds() -> None:
    plan = _clean()
    for i in range(_index(plan, 20.0), _index(plan, 21.0) + 1):
        plan["vehicles"]["asv"]["position"][i][0] = 12.0
    found = _violations(plan, "bounds", "asv")
    assert len(found) == 1 and "outside the bounds" in found[0].detail
    assert found[0].start_s <= 20.0 and found[0].end_s >= 21.0


def test_vehicles_overlapping() -> None:
    plan = _clean()
    for i in range(_index(plan, 8.0), _index(plan, 9.0) + 1):
        asv = plan["vehicles"]["asv"]["position"][i]
        plan["vehicles"]["auv"]["position"][i] = [asv[0], asv[1], 0.5]
        plan["vehicles"]["auv"]["velocity"][i] = list(plan["vehicles"]["asv"]["velocity"][i])
    found = _violations(plan, "separation")
    assert len(found) == 1 and found[0].subject == "plan"
    assert "overlap by 0.450 m" in found[0].detail


def test_tether_through_a_small_obstacle_between_the_lumped_points_the_screen_reads() -> None:
    # A 5 cm ball on the 64-point cable at t = 12 s, around a point that the checker's
    # coarse screen (every 4th point) does not read: it must still be found.
    plan = _clean()
    data = parse_plan(plan)
    i = _index(plan, 12.0)
    cable = catenary_batch(
        (data.position["asv"][i] + data.asv_attach_ned)[None],
        (data.position["auv"][i] + data.auv_attach_ned)[None],
        data.tether_length_m,
        CHECK_TETHER_POINTS,
    ).points[0]
    plan["obstacles"].append({"type": "sphere", "center": cable[31].tolist(), "radius": 0.05})
    report = check_plan(parse_plan(plan))
    found = [v for v in report.violations if v.kind == "tether_collision"]
    assert len(found) == 1 and found[0].start_s <= 12.0 <= found[0].end_s
    assert found[0].end_s - found[0].start_s < 0.5
    assert report.inspection.tether_obstacle_m.min() == pytest.approx(-0.05, abs=1e-6)
    assert not [v for v in report.violations if v.kind == "collision"]


def test_tether_collision_while_overstretched_is_found_too() -> None:
    # Over-stretched, the cable is drawn as its chord, its points further apart than
    # L / (N - 1). A 1 cm ball between the screened points at t = 28 s, while another
    # ball stays 2 cm from the cable at t = 0, must still count as a tether collision.
    plan = _clean(obstacles=False)
    plan["tether"]["length_m"] = 5.0
    data = parse_plan(plan)

    def cable(i: int):
        return catenary_batch(
            (data.position["asv"][i] + data.asv_attach_ned)[None],
            (data.position["auv"][i] + data.auv_attach_ned)[None],
            data.tether_length_m,
            CHECK_TETHER_POINTS,
        )

    late = cable(_index(plan, 28.0))
    assert late.overstretched[0]
    behind = cable(0).points[0, 1] - 0.03 * np.array([12.0, 5.0, 0.0]) / 13.0  # behind the boat's travel
    plan["obstacles"] = [
        {"type": "sphere", "center": late.points[0, 31].tolist(), "radius": 0.01},
        {"type": "sphere", "center": behind.tolist(), "radius": 0.01},
    ]
    report = check_plan(parse_plan(plan))
    found = [v for v in report.violations if v.kind == "tether_collision"]
    assert len(found) == 1 and found[0].start_s <= 28.0 <= found[0].end_s
    assert report.inspection.tether_obstacle_m.min() == pytest.approx(-0.01, abs=1e-6)


def test_a_long_tether_lies_on_the_seabed() -> None:
    plan = _clean()
    plan["tether"]["length_m"] = 30.0
    found = _violations(plan, "tether_seabed")
    assert found and found[0].subject == "tether" and "below the seabed" in found[0].detail
    assert not _violations(plan, "tether_length")


def test_violations_are_sorted_by_time() -> None:
    plan = _clean()
    plan["waypoints"][3]["auv"][0] += 1.0
    plan["vehicles"]["auv"]["position"][_index(plan, 15.0)] = [3.0, -6.0, 8.0]
    plan["tether"]["length_m"] = 5.0
    report = check_plan(parse_plan(plan))
    starts = [v.start_s for v in report.violations]
    assert starts == sorted(starts) and len(starts) >= 3
    assert not report.ok


def test_tampering_with_a_real_plan_is_found(bop_plan: dict) -> None:
    plan = copy.deepcopy(bop_plan)
    n = len(plan["t"])
    # Sink the AUV into the BOP frame for the middle second of the plan.
    mid = n // 2
    for i in range(mid - 5, mid + 6):
        plan["vehicles"]["auv"]["position"][i] = [0.0, 0.0, 8.0]
    found = _violations(plan, "collision", "auv")
    assert found and found[0].start_s <= plan["t"][mid] <= found[0].end_s
