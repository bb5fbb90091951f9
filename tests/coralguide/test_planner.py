"""Planner invariants on randomised paper scenarios, both first vehicles, and the baseline."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from scenario_samples import ringed_goal_table, write_scenario

from coralguide.planfile import MAX_SAMPLE_SPACING_S, parse_plan
from coralguide.planner import PlannerOptions, PlanningError, PlanResult, plan
from coralguide.scenario import Scenario, load_scenario, randomized
from coralguide.verify import check_plan

SCENARIOS = ("open", "bop", "turbine", "bop_turbine")
SEEDS = (0, 1, 2)
CASES = [(name, seed, first) for name, seed, first in itertools.product(SCENARIOS, SEEDS, ("asv", "auv"))]
BUILTIN_CASES = [(name, None, first) for name in SCENARIOS + ("tank",) for first in ("asv", "auv")]
_ROUNDING = 2e-6  # plan files keep 6 decimals per component

_scenarios: dict[tuple[str, int | None], Scenario] = {}
_plans: dict[tuple, PlanResult] = {}


def _scenario(name: str, seed: int | None) -> Scenario:
    key = (name, seed)
    if key not in _scenarios:
        base = load_scenario(name)
        _scenarios[key] = base if seed is None else randomized(base, seed)
    return _scenarios[key]


def _planned(name: str, seed: int | None, first: str, baseline: bool = False) -> tuple[Scenario, PlanResult]:
    """Plan once per case; several tests read the same result."""
    key = (name, seed, first, baseline)
    if key not in _plans:
        _plans[key] = plan(_scenario(name, seed), PlannerOptions(first_vehicle=first, baseline=baseline))
    return _scenario(name, seed), _plans[key]


def _case_id(case: tuple) -> str:
    name, seed, first = case
    return f"{name}-{'builtin' if seed is None else f'seed{seed}'}-{first}"


def _assert_starts_and_goals(scenario: Scenario, result: PlanResult) -> None:
    data = result.data
    for v in ("asv", "auv"):
        task = scenario.task(v)
        np.testing.assert_allclose(data.position[v][0], task.start_ned, atol=1e-6, err_msg=f"{v} start")
        np.testing.assert_allclose(data.position[v][-1], task.goal_ned, atol=1e-6, err_msg=f"{v} goal")


# ----------------------------------------------------------------------------------
# CoralGuide plans


@pytest.mark.parametrize("case", CASES + BUILTIN_CASES, ids=_case_id)
def test_plan_holds_every_constraint(case: tuple) -> None:
    name, seed, first = case
    scenario, result = _planned(name, seed, first)
    data = result.data
    assert result.plan["first_vehicle"] == first
    # Verified by the planner, and again here from the plan dict alone.
    assert result.report.ok
    report = check_plan(parse_plan(json.loads(json.dumps(result.plan))))
    assert report.ok, [str(v) for v in report.violations]
    assert result.metrics["NC"] == 0 and result.metrics["NT"] == 0
    _assert_starts_and_goals(scenario, result)
    assert data.t_s[0] == 0.0 and np.max(np.diff(data.t_s)) <= MAX_SAMPLE_SPACING_S + 1e-9
    np.testing.assert_array_equal(data.position["asv"][:, 2], 0.0)
    np.testing.assert_array_equal(data.velocity["asv"][:, 2], 0.0)
    for v in ("asv", "auv"):
        limit = scenario.task(v).max_speed_m_s
        assert np.linalg.norm(data.velocity[v], axis=1).max() <= limit + _ROUNDING, v
    # Synchronised waypoints from the start to the goal, in time order, both vehicles there.
    assert data.waypoint_t_s[0] == 0.0 and data.waypoint_t_s[-1] == pytest.approx(data.t_s[-1])
    assert np.all(np.diff(data.waypoint_t_s) > 0)
    for v in ("asv", "auv"):
        np.testing.assert_allclose(data.waypoints[v][0], scenario.task(v).start_ned, atol=1e-6)
        np.testing.assert_allclose(data.waypoints[v][-1], scenario.task(v).goal_ned, atol=1e-6)


def test_plans_start_and_end_at_rest_facing_the_start_heading() -> None:
    wrong = []
    for name, seed, first in CASES + BUILTIN_CASES:
        scenario, result = _planned(name, seed, first)
        data = result.data
        for v in ("asv", "auv"):
            for end in (0, -1):
                speed = float(np.linalg.norm(data.velocity[v][end]))
                if speed > 1e-3:
                    wrong.append(f"{_case_id((name, seed, first))}: {v} {'start' if end == 0 else 'goal'} at {speed:.3f} m/s")
            # Headings start where the scenario says (0 north, clockwise).
            if abs(data.yaw[v][0] - scenario.task(v).start_yaw_rad) > 1e-6:
                wrong.append(f"{_case_id((name, seed, first))}: {v} starts at yaw {data.yaw[v][0]:.3f}, not {scenario.task(v).start_yaw_rad:.3f}")
    assert not wrong, wrong


def test_metrics_are_in_the_plan_and_without_a_stopwatch_carry_no_times() -> None:
    _, result = _planned("bop", 0, "asv")
    assert result.plan["metrics"] == result.metrics
    for key in ("LASV", "LAUV", "AVGD", "STDS", "STDU", "STDT", "DOBS", "DURATION"):
        assert isinstance(result.metrics[key], float) and result.metrics[key] >= 0
    assert result.metrics["CASV"] is None and result.metrics["CAUV"] is None
    assert result.plan["planner"]["name"] == "coralguide"


def test_computation_times_come_from_the_injected_stopwatch() -> None:
    ticks = itertools.count()
    result = plan(_scenario("turbine", 1), PlannerOptions(first_vehicle="auv"), stopwatch=lambda: float(next(ticks)))
    m = result.metrics
    for key in ("CASV", "CAUV", "CTRAJ"):
        assert isinstance(m[key], float) and m[key] > 0
    assert m["CTOTAL"] == pytest.approx(m["CASV"] + m["CAUV"] + m["CTRAJ"])


def test_planning_is_deterministic() -> None:
    scenario = _scenario("bop_turbine", 2)
    first = plan(scenario, PlannerOptions(first_vehicle="auv")).plan
    again = plan(scenario, PlannerOptions(first_vehicle="auv")).plan
    assert json.dumps(first, sort_keys=True) == json.dumps(again, sort_keys=True)


def test_first_vehicle_defaults_to_the_scenarios() -> None:
    scenario = load_scenario("open")
    assert plan(scenario).plan["first_vehicle"] == scenario.first_vehicle


def test_bad_first_vehicle_is_refused() -> None:
    with pytest.raises(PlanningError) as info:
        plan(load_scenario("open"), PlannerOptions(first_vehicle="rov"))
    assert info.value.field == "first_vehicle"


@pytest.mark.parametrize("first", ["asv", "auv"])
def test_unreachable_goal_is_refused_naming_the_goal(tmp_path: Path, first: str) -> None:
    # With the boat second the coordinated search runs out of budget first; the
    # planner must still blame the goal, not the tether.
    scenario = load_scenario(str(write_scenario(tmp_path / "ring.toml", ringed_goal_table())))
    with pytest.raises(PlanningError) as info:
        plan(scenario, PlannerOptions(first_vehicle=first))
    err = info.value
    assert err.source == str(tmp_path / "ring.toml")
    assert err.field == "asv.goal_ned" and "unreachable" in err.reason


# ----------------------------------------------------------------------------------
# Baseline


@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_baseline_runs_and_keeps_the_plan_format(case: tuple) -> None:
    name, seed, first = case
    scenario, result = _planned(name, seed, first, baseline=True)
    data = result.data
    assert result.attempts == 1 and result.plan["planner"]["baseline"] is True
    _assert_starts_and_goals(scenario, result)
    assert np.max(np.diff(data.t_s)) <= MAX_SAMPLE_SPACING_S + 1e-9
    np.testing.assert_array_equal(data.position["asv"][:, 2], 0.0)
    for v in ("asv", "auv"):
        assert np.linalg.norm(data.velocity[v], axis=1).max() <= scenario.task(v).max_speed_m_s + _ROUNDING
    # Its check report is kept as it is: the metrics count what the check found.
    assert result.metrics["NC"] == result.report.count({"collision", "seabed", "tether_collision", "tether_seabed"})
    assert result.metrics["NT"] == result.report.count({"tether_length"})


def test_baseline_does_not_synchronise() -> None:
    # Without pairing there are only the two end waypoints, and the pair drifts apart:
    # over the paper scenarios the baseline breaks the contract at least once.
    broken = 0
    for name, seed, first in CASES:
        _, result = _planned(name, seed, first, baseline=True)
        assert len(result.data.waypoint_t_s) == 2
        broken += not result.report.ok
    assert broken > 0
