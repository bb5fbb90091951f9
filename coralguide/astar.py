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
) -> SearchResult[S]:
    """Least-cost path from ``start`` to a goal state.

    ``successors(s)`` yields ``(next_state, step_cost, payload)``; the payload (for
    example the sampled geometry of the motion) is returned with the path. States
    with equal ``key`` are merged (the closed set is keyed, as in Hybrid A*).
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
    while frontier:
        _, _, _, cost, state = heapq.heappop(frontier)
        k = key(state)
        if k in closed:
            continue
        closed.add(k)
        expansions += 1
        if is_goal(state):
            return _unwind(parent, k, cost, expansions, None)
        if finish is not None:
            shot = finish(state)
            if shot is not None:
                return _unwind(parent, k, cost + shot[0], expansions, shot[1])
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
