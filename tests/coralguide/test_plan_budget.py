"""Plans with an uncertainty budget: unbudgeted plans unchanged, the budget's margins held and
measurably wider in the flown plan, the plan file's record and the checker's verdict, and the
error where no plan exists with the budget."""

from __future__ import annotations

import copy
import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scenario_samples import write_scenario

from coralguide.cli import main
from coralguide.planfile import load_plan, parse_plan, save_plan
from coralguide.planner import PlannerOptions, PlanningError, plan
from coralguide.scenario import load_scenario, parse_scenario
from coralguide.uncertainty import UncertaintyBudget, budget_for_preset
from coralguide.verify import check_plan

PAPER = ("open", "bop", "turbine", "bop_turbine")
_TIMES = ("CASV", "CAUV", "CTRAJ", "CTOTAL")


def _masked(plan_dict: dict) -> str:
    d = copy.deepcopy(plan_dict)
    for key in _TIMES:
        d["metrics"].pop(key, None)
    return json.dumps(d)


def _pillar() -> dict:
    """The ROV's straight run passes a subsea pillar; the boat is well clear of it."""
    return {
        "name": "pillar", "resolution_m": 0.5, "first_vehicle": "auv",
        "bounds": {"north_m": [-7.0, 7.0], "east_m": [-6.0, 6.0]}, "seabed": {"depth_m": 8.0}, "tether": {"length_m": 8.0},
        "obstacles": [{"type": "cylinder", "center": [0.0, 0.2], "radius": 1.0, "down": [2.0, 8.5]}],
        "asv": {"start_ned": [-5.0, -3.0, 0.0], "goal_ned": [5.0, -3.0, 0.0]},
        "auv": {"start_ned": [-5.0, 0.0, 5.0], "goal_ned": [5.0, 0.0, 5.0]},
    }


def _slot(width_m: float) -> dict:
    """Both vehicles and the tether must pass a slot ``width_m`` wide in a wall from the surface to the bed."""
    w = width_m / 2
    return {
        "name": "slot", "resolution_m": 0.5,
        "bounds": {"north_m": [-6.0, 6.0], "east_m": [-6.0, 6.0]}, "seabed": {"depth_m": 8.0}, "tether": {"length_m": 8.0},
        "obstacles": [{"type": "box", "min": [-0.3, -6.5, -1.0], "max": [0.3, -w, 8.5]}, {"type": "box", "min": [-0.3, w, -1.0], "max": [0.3, 6.5, 8.5]}],
        "asv": {"start_ned": [-4.0, 0.0, 0.0], "goal_ned": [4.0, 0.0, 0.0]},
        "auv": {"start_ned": [-4.0, 1.0, 4.0], "goal_ned": [4.0, 1.0, 4.0]},
    }


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("first", ("asv", "auv"))
def test_a_zero_budget_plans_exactly_as_none(name: str, first: str) -> None:
    scenario = load_scenario(name)
    plain = plan(scenario, PlannerOptions(first_vehicle=first)).plan
    assert "uncertainty" not in plain
    for budget in (UncertaintyBudget(), UncertaintyBudget(asv_sigma_h_m=0.5, auv_sigma_h_m=0.3, k=0.0), budget_for_preset("off")):
        assert _masked(plan(scenario, PlannerOptions(first_vehicle=first, uncertainty=budget)).plan) == _masked(plain)
    zero_section = replace(scenario, uncertainty=UncertaintyBudget(source="s [uncertainty]"))
    assert _masked(plan(zero_section, PlannerOptions(first_vehicle=first)).plan) == _masked(plain)


def test_the_budget_widens_the_flown_clearance_and_is_recorded() -> None:
    scenario = parse_scenario(_pillar(), "<pillar>")
    plain = plan(scenario)
    budget = UncertaintyBudget(auv_sigma_h_m=0.3, k=2.0, source="test")
    budgeted = plan(scenario, PlannerOptions(uncertainty=budget))
    ins_plain, ins = plain.report.inspection, budgeted.report.inspection
    assert ins_plain is not None and ins is not None
    before, after = ins_plain.body_obstacle_m["auv"].min(), ins.body_obstacle_m["auv"].min()
    assert after >= budget.clearance_margin_m("auv")  # the truth stays clear while the ROV is only where it believes
    assert after > before + 0.3  # measurably wider: 0.6 m more margin asked
    assert budgeted.report.ok and budgeted.report.budget is not None
    assert min(budgeted.report.budget.clearance_m.values()) >= 0 and budgeted.report.budget.tether_length_m >= 0
    assert budgeted.data.uncertainty is not None and budgeted.data.uncertainty.auv_sigma_h_m == 0.3
    assert budgeted.metrics["LAUV"] > plain.metrics["LAUV"]  # the detour is what the budget costs


def test_scenario_section_is_the_default_budget_and_the_option_overrides_it(tmp_path: Path) -> None:
    table = {**_pillar(), "uncertainty": {"auv_sigma_m": 0.3, "k": 2.0}}
    scenario = parse_scenario(table, str(tmp_path / "p.toml"))
    assert scenario.uncertainty is not None and scenario.uncertainty.auv_sigma_h_m == 0.3
    from_file = plan(scenario)
    assert from_file.data.uncertainty is not None and from_file.data.uncertainty.auv_sigma_h_m == 0.3
    overridden = plan(scenario, PlannerOptions(uncertainty=UncertaintyBudget()))
    assert "uncertainty" not in overridden.plan
    with pytest.raises(Exception, match="uncertainty.auv_sigma"):
        parse_scenario({**_pillar(), "uncertainty": {"auv_sigma": 0.3}}, "p.toml")


def test_check_verifies_the_recorded_budget(tmp_path: Path) -> None:
    scenario = parse_scenario(_pillar(), "<pillar>")
    result = plan(scenario, PlannerOptions(uncertainty=UncertaintyBudget(auv_sigma_h_m=0.3)))
    assert check_plan(parse_plan(result.plan)).ok
    raw = copy.deepcopy(result.plan)
    raw["uncertainty"]["auv"]["sigma_h_m"] = 1.5  # a budget the plan was not made for
    report = check_plan(parse_plan(raw))
    assert {v.kind for v in report.violations} >= {"budget_clearance"}
    assert report.budget is not None and report.budget.clearance_m["auv"] < 0
    del raw["uncertainty"]  # a plan without the field reads and checks as before
    plain = parse_plan(raw)
    assert plain.uncertainty is None and check_plan(plain).budget is None and check_plan(plain).ok
    path = tmp_path / "p.json"
    save_plan(result.plan, path)
    assert load_plan(path).uncertainty == result.data.uncertainty


def test_impossible_budget_at_the_ends_says_by_how_much_and_the_largest_k() -> None:
    scenario = load_scenario("turbine")  # the boat starts and ends 1.44 m from a monopile
    budget = budget_for_preset("realistic")
    with pytest.raises(PlanningError) as info:
        plan(scenario, PlannerOptions(uncertainty=budget))
    err = info.value
    assert err.field == "uncertainty"
    assert "the ASV's start is 1.44 m clear, the budget needs 1.70 m" in err.reason and "0.26 m short" in err.reason
    k_max = float(re.search(r"allow is k=([0-9.]+)", err.reason).group(1))
    assert k_max == pytest.approx((1.44 - 0.30) / 0.7, abs=0.02)
    # Below that k the ends hold (the corridor past the other piles may still be too narrow).
    try:
        plan(scenario, PlannerOptions(uncertainty=budget.with_k(k_max - 0.02)))
    except PlanningError as exc:
        assert "starts and goals allow" not in exc.reason and "corridor" in exc.reason


def test_impossible_budget_in_a_corridor_says_by_how_much_and_the_largest_k() -> None:
    scenario = parse_scenario(_slot(3.0), "<slot>")
    plan(scenario)  # plans without the budget
    budget = UncertaintyBudget(asv_sigma_h_m=0.5, k=2.0)
    with pytest.raises(PlanningError) as info:
        plan(scenario, PlannerOptions(uncertainty=budget))
    reason = info.value.reason
    short = float(re.search(r"the ASV's corridor is ([0-9.]+) m too narrow", reason).group(1))
    assert short == pytest.approx(0.3 + 1.0 - 0.9, abs=0.05)  # clearance + k sigma - the slot's half-width less the body
    k = float(re.search(r"the largest budget that plans is k=([0-9.]+)", reason).group(1))
    assert 0 < k < 2
    assert plan(scenario, PlannerOptions(uncertainty=budget.with_k(k))).report.ok


def test_cli_plan_uncertainty_and_check(tmp_path: Path, capsys) -> None:
    scenario = write_scenario(tmp_path / "pillar.toml", _pillar())
    out = tmp_path / "plan.json"
    assert main(["plan", str(scenario), "--uncertainty", "asv=0.1,auv=0.3,k=2", "-o", str(out)]) == 0
    assert "budget    asv 0.10 m, auv 0.30 m (1-sigma), k=2: margin left" in capsys.readouterr().out
    assert json.loads(out.read_text())["uncertainty"]["source"] == "--uncertainty asv=0.1,auv=0.3,k=2"
    assert main(["check", str(out)]) == 0
    assert "uncertainty budget asv 0.10 m" in capsys.readouterr().out
    raw = json.loads(out.read_text())
    raw["uncertainty"]["auv"]["sigma_h_m"] = 2.0
    out.write_text(json.dumps(raw))
    assert main(["check", str(out)]) == 1
    assert "budget_clearance" in capsys.readouterr().err
    assert main(["plan", str(scenario), "--uncertainty", "auv=x"]) == 2
    assert "--uncertainty 'auv=x'" in capsys.readouterr().err
    assert np.isfinite(load_plan(tmp_path / "plan.json").t_s[-1])


@pytest.mark.parametrize("name", ("bop", "turbine"))
def test_randomized_draws_ends_that_hold_the_budget(name: str) -> None:
    from coralguide.budget_diagnosis import end_limits
    from coralguide.scenario import randomized

    base = load_scenario(name)
    budget = budget_for_preset("realistic")
    for seed in range(3):
        assert randomized(base, seed) == randomized(base, seed, budget=UncertaintyBudget())
        drawn = randomized(base, seed, budget=budget)
        assert all(e.shortfall_m <= 0 for e in end_limits(drawn, 0.95, budget))


def test_a_site_too_small_for_the_budget_fails_after_a_few_draws_saying_by_how_much_and_what_to_do() -> None:
    """The tank at sea (a standalone GPS, k = 2): its cable cannot keep the budget's clearance from
    the floor at any start and goal. A few draws valid but for the budget say so (40 by default:
    the paper scenarios' draws needed at most twelve; here 10, to be quick), instead of 20 000
    draws in half a minute."""
    from coralguide.scenario import ScenarioError, randomized

    budget, tank = budget_for_preset("realistic"), load_scenario("tank")
    with pytest.raises(ScenarioError) as failed:
        randomized(tank, 0, budget=budget, budget_attempts=10)
    text = str(failed.value)
    assert re.search(r"no start and goal of seed 0 hold the uncertainty budget \(asv 0\.70 m, auv 0\.34 m .*\) in 10 draws "
                     r"valid but for it: the closest fell \d+\.\d\d m short \(.+\); plan with a smaller budget \(--uncertainty\)", text), text
    shortfall = float(re.search(r"fell (\d+\.\d\d) m short", text).group(1))
    assert shortfall > 0
    assert randomized(tank, 0, budget=UncertaintyBudget()) == randomized(tank, 0), "a zero budget draws as none"
