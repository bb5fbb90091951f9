"""Why no plan exists with an uncertainty budget, and by how much.

Used by ``coralguide.planner.plan`` for a plan with a budget. Two cheap, honest measures:

- ``end_limits``: what the budget asks of the task's fixed ends, which no search can move,
  before any search: each start and goal keeps radius + clearance + k sigma clear, each start
  and goal pair's budgeted chord (``UncertaintyBudget.budgeted_chord_m``, with the planner's
  largest reserve) stays within the tether and its cable keeps its margins. Each gives the
  largest k it allows (the clearances in closed form, being linear in k; the chord and the
  cable by bisection, which costs microseconds), so an end that cannot hold the budget is
  refused at once, with by how many metres;
- ``search_reason``: where the ends allow the budget but the searches find no corridor, how
  far the plan without the budget falls short of it (its tightest clearance of each vehicle
  against radius + clearance + k sigma, its chords and cable against the budget, read by the
  checker), and the largest k that plans, by a bisection of [0, k] in ``BISECTION_TRIES``
  plans; the error thus costs a few plans' time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from coralguide.uncertainty import UncertaintyBudget
from coralguide.vehicles import VEHICLES
from coralguide.verify import check_plan

if TYPE_CHECKING:  # the planner imports this module lazily; no cycle at run time
    from coralguide.planner import PlannerOptions, PlanningError, PlanResult
    from coralguide.scenario import Scenario

Planner = Callable[["Scenario", "PlannerOptions"], "PlanResult | None"]

BISECTION_TRIES = 3
_CABLE_BISECTIONS = 12


@dataclass(frozen=True)
class EndLimit:
    """One fixed end's requirement: ``shortfall_m`` > 0 when the budget breaks it; ``k_max`` the
    largest k it allows (inf: any)."""

    what: str
    shortfall_m: float
    k_max: float


def end_limits(scenario: Scenario, max_chord_ratio: float, budget: UncertaintyBudget) -> list[EndLimit]:
    """The budget's requirement at every start and goal, with the largest k each allows;
    ``max_chord_ratio``: the planner's largest share of the tether (``PlannerOptions.tether_max_chord_ratio``)."""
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
    limit = max_chord_ratio * t.length_m
    tc = replace(scenario.tether_constraint(), max_chord_ratio=max_chord_ratio)
    for key in ("start_ned", "goal_ned"):
        asv = np.asarray(getattr(scenario.asv, key), float)[None, :]
        auv = np.asarray(getattr(scenario.auv, key), float)[None, :]
        chord = (auv + np.asarray(t.auv_attach_ned)) - (asv + np.asarray(t.asv_attach_ned))
        reserve = t.length_m - limit
        covered = float(budget.budgeted_chord_m(chord, reserve_m=reserve)[0])
        # The budgeted chord grows with k: the largest k within the length, by bisection.
        def fits(k: float) -> bool:
            return bool(budget.with_k(k).budgeted_chord_m(chord, reserve_m=reserve)[0] <= t.length_m)

        k_max = np.inf if fits(budget.k) else 0.0
        if not fits(budget.k) and fits(0.0):
            lo, hi = 0.0, budget.k
            for _ in range(_CABLE_BISECTIONS):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if fits(mid) else (lo, mid)
            k_max = lo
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


def ends_reason(scenario: Scenario, options: PlannerOptions, budget: UncertaintyBudget) -> str | None:
    """Why the ends cannot hold the budget, by how much and the largest k they allow; None if they can."""
    limits = end_limits(scenario, options.tether_max_chord_ratio, budget)
    broken = [e for e in limits if e.shortfall_m > 0]
    if not broken:
        return None
    k_max = min(e.k_max for e in limits)
    parts = "; ".join(f"{e.what}: {e.shortfall_m:.2f} m short" for e in broken)
    return (f"{_head(budget)}: {parts}; the largest budget the starts and goals allow is k={k_max:.2f} "
            f"(these sigmas) - lower k or the sigmas, or move the starts and goals")


def largest_k(scenario: Scenario, options: PlannerOptions, budget: UncertaintyBudget,
              plans: Planner, tries: int = BISECTION_TRIES) -> tuple[float, float, list[float]]:
    """(lo, hi, tried): k = lo plans (0: not shown to), k = hi does not; by bisection of [0, k]."""
    lo, hi, tried = 0.0, budget.k, []
    for _ in range(tries):
        mid = 0.5 * (lo + hi)
        tried.append(mid)
        if plans(scenario, replace(options, uncertainty=budget.with_k(mid))) is not None:
            lo = mid
        else:
            hi = mid
    return lo, hi, tried


def plain_shortfalls(scenario: Scenario, plain: PlanResult, budget: UncertaintyBudget) -> list[str]:
    """How far the plan made without the budget falls short of it, in the planner's terms."""
    data = replace(plain.data, uncertainty=budget)
    report = check_plan(data)
    ins, margins = report.inspection, report.budget
    assert ins is not None and margins is not None
    out = []
    for v in VEHICLES:
        body = np.minimum(ins.body_obstacle_m[v], ins.body_seabed_m[v])
        i = int(np.argmin(body))
        need = scenario.task(v).clearance_m + budget.clearance_margin_m(v)
        if body[i] < need:
            where = np.round(ins.position[v][i], 1).tolist()
            out.append(f"the {v.upper()}'s corridor is {need - float(body[i]):.2f} m too narrow (without the budget it passes "
                       f"{float(body[i]):.2f} m clear at {where} NED, t={float(ins.t_s[i]):.1f} s; the budget needs {need:.2f} m)")
    if margins.tether_length_m < 0:
        out.append(f"the tether is {-margins.tether_length_m:.2f} m short of covering the budget's chord")
    if margins.tether_clearance_m < 0:
        out.append(f"the cable comes {-margins.tether_clearance_m:.2f} m closer to the structure than its budget")
    return out


def search_reason(scenario: Scenario, options: PlannerOptions, budget: UncertaintyBudget, error: PlanningError,
                  plans: Planner) -> str | None:
    """Why the searches found no plan with the budget (the ends allow it), by how much, and the
    largest k that plans; None when the scenario does not plan without the budget either
    (``error`` is then the reason, not the budget)."""
    plain = plans(scenario, replace(options, uncertainty=budget.with_k(0.0)))
    if plain is None:
        return None
    short = plain_shortfalls(scenario, plain, budget)
    lo, hi, tried = largest_k(scenario, options, budget, plans)
    if lo > 0.0:
        margins = ", ".join(f"{v} {budget.with_k(lo).clearance_margin_m(v):.2f} m" for v in VEHICLES)
        largest = f"the largest budget that plans is k={lo:.2g} (k={hi:.2g} does not; clearance margins {margins})"
    else:
        largest = f"no k from {min(tried):.2g} up plans (tried {', '.join(f'{k:.2g}' for k in tried)}); only a smaller budget does"
    because = "; ".join(short) if short else f"the searches find no corridor with the widened margins ({error.field}: {error.reason})"
    return f"{_head(budget)}: {because}; {largest} - lower k or the sigmas, or widen the passage"


def _head(budget: UncertaintyBudget) -> str:
    where = f" ({budget.source})" if budget.source else ""
    return f"no plan exists with the uncertainty budget {budget.describe()}{where}"
