"""Small plans for the mission unit tests (the planner's own output, cached per module)."""

from functools import lru_cache

from coralguide.planfile import PlanData, parse_plan
from coralguide.planner import PlannerOptions, plan
from coralguide.scenario import load_scenario


@lru_cache(maxsize=None)
def planned(scenario: str = "open", first: str | None = None) -> PlanData:
    result = plan(load_scenario(scenario), PlannerOptions(first_vehicle=first))
    return parse_plan(result.plan, f"{scenario}.json")
