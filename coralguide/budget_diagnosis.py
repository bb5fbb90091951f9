"""Why no plan exists with an uncertainty budget, and by how much.

Used by ``coralguide.planner.plan`` for a plan with a budget. Two cheap, honest measures:

- ``end_limits``: what the budget asks of the task's fixed ends, which no search can move,
  before any search: each start and goal keeps radius + clearance + k sigma clear, each start
  and goal pair's budgeted chord (``UncertaintyBudget.budgeted_chord_m``, with the planner's
  largest reserve) stays within the tether and its cable keeps its margins. Each gives the
  largest k it allows in closed form (the margins are linear in k; the cable's by bisection
  of its clearance, which costs microseconds), so an end that cannot hold the budget is
  refused at once, with by how many metres;
- ``largest_k``: where the ends allow the budget but the searches find no corridor, the
  largest k that plans, by a bisection of [0, k] in ``BISECTION_TRIES`` plans.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Callable

import math

import numpy as np

from coralguide.uncertainty import UncertaintyBudget
from coralguide.vehicles import VEHICLES

if TYPE_CHECKING:  # the planner imports this module lazily; no cycle at run time
    from coralguide.planner import PlannerOptions, PlanningError
    from coralguide.scenario import Scenario

BISECTION_TRIES = 3
_CABLE_BISECTIONS = 12


@dataclass(frozen=True)
class EndLimit:
    """One fixed end's requirement: ``shortfall_m`` > 0 when the budget breaks it; ``k_max`` the
    largest k it allows (inf: any)."""

    what: str
    shortfall_m: float
    k_max: float


def end_limits(scenario: "Scenario", options: "PlannerOptions", budget: UncertaintyBudget) -> list[EndLimit]:
    """The budget's requirement at every start and goal, with the largest k each allows."""
    out: list[EndLimit] = []
    world = scenario.world
    unit = budget.with_k(1.0)
    for v in VEHICLES:
        task = scenario.task(v)
        need = task.clearance_m + budget.clearance_margin_m(v)
        per_k = unit.clearance_margin_m(v)
        for key in ("start_ned", "goal_ned"):
            clear = float(world.clearance(np.asarray(getattr(task, key), float)[None, :])[0]) - task.radius_m
            k_max = (clear - task.clearance_m) / per_k if per_k > 0 else np.inf
            out.append(EndLimit(f"the {v.upper()}'s {key[:-4]} is {clear:.2f} m clear, the budget needs {need:.2f} m "
                                f"(clearance {task.clearance_m:.2f} + k sigma {budget.clearance_margin_m(v):.2f})", need - clear, max(k_max, 0.0)))
    t = scenario.tether
    limit = options.tether_max_chord_ratio * t.length_m
    tc = replace(scenario.tether_constraint(), max_chord_ratio=options.tether_max_chord_ratio)
    for key in ("start_ned", "goal_ned"):
        asv = np.asarray(getattr(scenario.asv, key), float)[None, :]
        auv = np.asarray(getattr(scenario.auv, key), float)[None, :]
        chord = (auv + np.asarray(t.auv_attach_ned)) - (asv + np.asarray(t.asv_attach_ned))
        reserve = t.length_m - limit
        covered = float(budget.budgeted_chord_m(chord, reserve_m=reserve)[0])
        # budgeted chord = bare + sqrt((k along)^2 + reserve^2), bare = c + across^2 / 2c.
        bare = float(budget.with_k(0.0).budgeted_chord_m(chord)[0])
        along = float(unit.budgeted_chord_m(chord)[0]) - bare
        left = t.length_m - bare
        if left < reserve:
            k_max = 0.0
        else:
            k_max = math.sqrt(left**2 - reserve**2) / along if along > 0 else np.inf
        out.append(EndLimit(f"at the {key[:-4]} the tether's ends are {float(np.linalg.norm(chord)):.2f} m apart and the budget with "
                            f"the planner's {reserve:.2f} m reserve needs {covered:.2f} m of its {t.length_m:g} m", covered - t.length_m, max(k_max, 0.0)))

        def cable_short(k: float) -> float:
            with_k = replace(tc, budget=budget.with_k(k))
            return with_k.clearance_m - float(with_k.clearance(asv, auv)[0])

        short = cable_short(budget.k)
        k_cable = np.inf
        if short > 0:
            lo, hi = 0.0, budget.k
            for _ in range(_CABLE_BISECTIONS):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if cable_short(mid) <= 0 else (lo, mid)
            k_cable = lo
        out.append(EndLimit(f"at the {key[:-4]} the cable comes closer to an obstacle or the seabed than its budget", short, k_cable))
    return out


def ends_reason(scenario: "Scenario", options: "PlannerOptions", budget: UncertaintyBudget) -> str | None:
    """Why the ends cannot hold the budget, by how much and the largest k they allow; None if they can."""
    limits = end_limits(scenario, options, budget)
    broken = [e for e in limits if e.shortfall_m > 0]
    if not broken:
        return None
    k_max = min(e.k_max for e in limits)
    parts = "; ".join(f"{e.what}: {e.shortfall_m:.2f} m short" for e in broken)
    return (f"{_head(budget)}: {parts}; the largest budget the starts and goals allow is k={k_max:.2f} "
            f"(these sigmas) - lower k or the sigmas, or move the starts and goals")


def largest_k(scenario: "Scenario", options: "PlannerOptions", budget: UncertaintyBudget,
              plans: Callable[["Scenario", "PlannerOptions"], bool], tries: int = BISECTION_TRIES) -> tuple[float, float, list[float]]:
    """(lo, hi, tried): k = lo plans (0: not shown to), k = hi does not; by bisection of [0, k]."""
    lo, hi, tried = 0.0, budget.k, []
    for _ in range(tries):
        mid = 0.5 * (lo + hi)
        tried.append(mid)
        if plans(scenario, replace(options, uncertainty=budget.with_k(mid))):
            lo = mid
        else:
            hi = mid
    return lo, hi, tried


def search_reason(scenario: "Scenario", options: "PlannerOptions", budget: UncertaintyBudget, error: "PlanningError",
                  plans: Callable[["Scenario", "PlannerOptions"], bool]) -> str | None:
    """Why the searches found no plan with the budget (the ends allow it), and the largest k that
    plans; None when the scenario does not plan without the budget either (``error`` is then the
    reason, not the budget)."""
    lo, hi, tried = largest_k(scenario, options, budget, plans)
    if lo > 0.0:
        margins = ", ".join(f"{v} {budget.with_k(lo).clearance_margin_m(v):.2f} m" for v in VEHICLES)
        largest = f"the largest budget that plans is k={lo:.2g} (k={hi:.2g} does not; clearance margins {margins})"
    elif plans(scenario, replace(options, uncertainty=budget.with_k(0.0))):
        largest = f"no k from {min(tried):.2g} up plans (tried {', '.join(f'{k:.2g}' for k in tried)}); only a smaller budget does"
    else:
        return None
    return (f"{_head(budget)}: the corridor is too narrow for the widened margins ({error.field}: {error.reason}); "
            f"{largest} - lower k or the sigmas")


def _head(budget: UncertaintyBudget) -> str:
    where = f" ({budget.source})" if budget.source else ""
    return f"no plan exists with the uncertainty budget {budget.describe()}{where}"
