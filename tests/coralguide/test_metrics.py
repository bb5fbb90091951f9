"""Table I metrics of a checked plan, on plans whose values are known in closed form."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from plan_samples import AUV_OFFSET_NE, make_plan

from coralguide.metrics import plan_metrics
from coralguide.planfile import parse_plan
from coralguide.verify import CheckReport, check_plan

ASV_START, ASV_GOAL = np.array([-6.0, -3.0, 0.0]), np.array([6.0, 2.0, 0.0])


def _metrics(plan: dict[str, Any]) -> tuple[dict[str, Any], CheckReport]:
    data = parse_plan(plan)
    report = check_plan(data)
    return plan_metrics(data, report), report


def _translating(velocity_ne: tuple[float, float], duration_s: float = 20.0, offset=(1.0, -0.5, 5.0)) -> dict[str, Any]:
    """Both vehicles in rigid, uniform translation: a fixed offset, a constant velocity."""
    plan = make_plan(obstacles=False, duration_s=duration_s)
    t = np.array(plan["t"])
    vel = np.array([velocity_ne[0], velocity_ne[1], 0.0])
    asv = np.array([-5.0, -5.0, 0.0]) + t[:, None] * vel
    auv = asv + np.array(offset)
    for name, pos in (("asv", asv), ("auv", auv)):
        plan["vehicles"][name] = {"position": pos.tolist(), "velocity": np.tile(vel, (len(t), 1)).tolist(), "yaw": [0.0] * len(t)}
    plan["waypoints"] = [{"t": 0.0, "asv": asv[0].tolist(), "auv": auv[0].tolist()}, {"t": float(t[-1]), "asv": asv[-1].tolist(), "auv": auv[-1].tolist()}]
    return plan


def test_uniform_translation() -> None:
    plan = _translating((0.3, 0.4))
    m, report = _metrics(plan)
    assert report.ok
    assert m["LASV"] == pytest.approx(0.5 * 20.0, rel=1e-9)
    assert m["LAUV"] == pytest.approx(0.5 * 20.0, rel=1e-9)
    assert m["AVGD"] == pytest.approx(math.sqrt(1.0 + 0.25 + 25.0), rel=1e-9)
    # Constant speeds and a rigidly carried tether: no spread in any speed.
    assert m["STDS"] == pytest.approx(0.0, abs=1e-9)
    assert m["STDU"] == pytest.approx(0.0, abs=1e-9)
    assert m["STDT"] == pytest.approx(0.0, abs=1e-6)
    assert m["NC"] == 0 and m["NT"] == 0
    assert m["DOBS"] is None  # no obstacles
    assert m["DURATION"] == pytest.approx(20.0)


def test_stationary_pair() -> None:
    m, _ = _metrics(_translating((0.0, 0.0)))
    assert m["LASV"] == m["LAUV"] == 0.0
    assert m["STDS"] == m["STDU"] == 0.0
    assert m["STDT"] == pytest.approx(0.0, abs=1e-9)


def test_path_lengths_and_mean_distance_of_the_sample_plan() -> None:
    # The ASV runs straight from (-6, -3) to (6, 2); the AUV follows at a fixed
    # horizontal offset on the same time law while diving from 2 to 7 m: a straight
    # 3-D line as well.
    plan = make_plan(duration_s=30.0)
    m, _ = _metrics(plan)
    assert m["LASV"] == pytest.approx(13.0, rel=1e-6)
    assert m["LAUV"] == pytest.approx(math.sqrt(13.0**2 + 5.0**2), rel=1e-6)
    t = np.array(plan["t"])
    s = 3 * (t / 30.0) ** 2 - 2 * (t / 30.0) ** 3
    depth = 2.0 + 5.0 * s
    expected = np.mean(np.sqrt(AUV_OFFSET_NE @ AUV_OFFSET_NE + depth**2))
    assert m["AVGD"] == pytest.approx(float(expected), rel=1e-9)
    # The vehicles' speed profiles vary (rest to rest), so their spreads do.
    speed = np.linalg.norm(np.array(plan["vehicles"]["asv"]["velocity"]), axis=1)
    assert m["STDS"] == pytest.approx(float(np.std(speed)), rel=1e-9)
    assert m["STDS"] > 0.1 and m["STDU"] > m["STDS"] and m["STDT"] > 0


def test_dobs_is_the_closest_body_or_tether_approach_to_an_obstacle() -> None:
    # One sphere beside the ASV's straight track, on the side away from the AUV and the
    # cable: 3 m from the track to the centre, radius 1, the ASV body radius 0.6.
    plan = make_plan(obstacles=False)
    normal = np.array([-5.0, 12.0]) / 13.0  # perpendicular to the track, away from the AUV
    centre = 0.5 * (ASV_START[:2] + ASV_GOAL[:2]) + 3.0 * normal
    plan["obstacles"] = [{"type": "sphere", "center": [centre[0], centre[1], 0.0], "radius": 1.0}]
    m, report = _metrics(plan)
    assert m["DOBS"] == pytest.approx(3.0 - 1.0 - 0.6, abs=1e-3)
    assert m["NC"] == 0


def test_nc_counts_collision_intervals() -> None:
    # The same sphere 1.2 m from the track: the ASV body clips it once.
    plan = make_plan(obstacles=False)
    normal = np.array([-5.0, 12.0]) / 13.0
    centre = 0.5 * (ASV_START[:2] + ASV_GOAL[:2]) + 1.2 * normal
    plan["obstacles"] = [{"type": "sphere", "center": [centre[0], centre[1], 0.0], "radius": 1.0}]
    m, report = _metrics(plan)
    assert m["NC"] == 1 == report.count({"collision"})
    assert m["DOBS"] == pytest.approx(1.2 - 1.0 - 0.6, abs=1e-3)
    # A second sphere further along: two separate events.
    second = ASV_START[:2] + 0.8 * (ASV_GOAL[:2] - ASV_START[:2]) + 1.2 * normal
    plan["obstacles"].append({"type": "sphere", "center": [second[0], second[1], 0.0], "radius": 1.0})
    m, _ = _metrics(plan)
    assert m["NC"] == 2


def test_nt_counts_overstretch_events() -> None:
    plan = make_plan()
    plan["tether"]["length_m"] = 5.0  # too short once the AUV is deeper than about 5.1 m
    m, _ = _metrics(plan)
    assert m["NT"] == 1 and m["NC"] == 0


def test_metrics_need_a_checked_plan() -> None:
    data = parse_plan(make_plan())
    with pytest.raises(ValueError, match="check_plan"):
        plan_metrics(data, CheckReport())
