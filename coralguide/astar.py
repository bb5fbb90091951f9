"""A generic A* search over hashable states, used by every planner search here.

The caller supplies the successor function (with step costs), an admissible
heuristic and a goal test; optionally a ``finish`` hook that tries to connect a
state to the goal analytically (Hybrid A*'s Dubins shot), which ends the search
as soon as it succeeds for the state being expanded.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass
from typing import Any, Callable, Generic, Hashable, Iterable, TypeVar

S = TypeVar("S")


class SearchFailed(RuntimeError):
    """No path: the goal is unreachable under the constraints, or the budget ran out."""

    def __init__(self, message: str, expansions: int) -> None:
        super().__init__(message)
        self.expansions = expansions


@dataclass
class SearchResult(Generic[S]):
    """States from start to goal, the edge payloads between them, and search statistics."""

    states: list[S]
    payloads: list[Any]
    cost: float
    expansions: int
    finish_payload: Any = None


def astar(
    start: S,
    successors: Callable[[S], Iterable[tuple[S, float, Any]]],
    heuristic: Callable[[S], float],
    is_goal: Callable[[S], bool],
    key: Callable[[S], Hashable] = lambda s: s,  # type: ignore[assignment,return-value]
    finish: Callable[[S], tuple[float, Any] | None] | None = None,
    max_expansions: int = 200_000,
    defer_finish: bool = False,
) -> SearchResult[S]:
    """Least-cost path from ``start`` to a goal state.

    ``successors(s)`` yields ``(next_state, step_cost, payload)``; the payload (for
    example the sampled geometry of the motion) is returned with the path. States
    with equal ``key`` are merged (the closed set is keyed, as in Hybrid A*).
    ``defer_finish``: successful shots compete in the frontier at their total cost
    instead of ending the search at once.
    """
    counter = itertools.count()
    start_key = key(start)
    g: dict[Hashable, float] = {start_key: 0.0}
    parent: dict[Hashable, tuple[Hashable | None, S, Any]] = {start_key: (None, start, None)}
    # Ties in f go to the deeper state (larger g): on lattices many paths tie, and
    # preferring depth avoids expanding the whole band of equal-cost alternatives.
    frontier: list[tuple[float, float, int, float, S]] = [(heuristic(start), 0.0, next(counter), 0.0, start)]
    closed: set[Hashable] = set()
    expansions = 0
    exhausted = False
    # Deferred shots: the connection's end as a frontier entry of its true total cost.
    shots: dict[int, tuple[Hashable, Any]] = {}
    while frontier:
        _, _, tag, cost, state = heapq.heappop(frontier)
        if tag in shots:
            k_from, payload = shots[tag]
            return _unwind(parent, k_from, cost, expansions, payload)
        k = key(state)
        if k in closed or cost > g[k]:
            # Closed, or superseded by a cheaper arrival at the same key: the recorded
            # parent belongs to that one, so this (other, merged) state is never expanded.
            continue
        closed.add(k)
        expansions += 1
        if is_goal(state):
            return _unwind(parent, k, cost, expansions, None)
        if finish is not None:
            shot = finish(state)
            if shot is not None:
                if not defer_finish:
                    return _unwind(parent, k, cost + shot[0], expansions, shot[1])
                tag = next(counter)
                shots[tag] = (k, shot[1])
                total = cost + shot[0]
                heapq.heappush(frontier, (total, -total, tag, total, state))
        if expansions >= max_expansions:
            exhausted = True  # this state's successors were never generated
            break
        for nxt, step, payload in successors(state):
            nk = key(nxt)
            if nk in closed:
                continue
            ng = cost + step
            if ng < g.get(nk, float("inf")):
                g[nk] = ng
                parent[nk] = (k, nxt, payload)
                heapq.heappush(frontier, (ng + heuristic(nxt), -ng, next(counter), ng, nxt))
    if shots:
        # Out of budget with shots waiting: the cheapest of them is the answer.
        entry = min((e for e in frontier if e[2] in shots), key=lambda e: e[3])
        k_from, payload = shots[entry[2]]
        return _unwind(parent, k_from, entry[3], expansions, payload)
    reason = "search budget exhausted" if exhausted else "no path exists"
    raise SearchFailed(f"{reason} after {expansions} expansions", expansions)


def _unwind(parent: dict, k: Hashable, cost: float, expansions: int, finish_payload: Any) -> SearchResult:
    states: list = []
    payloads: list = []
    while k is not None:
        pk, state, payload = parent[k]
        states.append(state)
        payloads.append(payload)
        k = pk
    states.reverse()
    payloads.reverse()
    return SearchResult(states=states, payloads=payloads[1:], cost=cost, expansions=expansions, finish_payload=finish_payload)
