"""The generic A* search against Dijkstra on small graphs, and its failure modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from coralguide.astar import SearchFailed, astar

PROPERTY = settings(max_examples=120, deadline=None, derandomize=True, database=None)


@st.composite
def graphs(draw: st.DrawFn) -> tuple[int, dict[int, list[tuple[int, float]]]]:
    """A random directed graph on n nodes with positive weights."""
    n = draw(st.integers(2, 12))
    edges = draw(
        st.lists(
            st.tuples(st.integers(0, n - 1), st.integers(0, n - 1), st.floats(0.1, 10.0)),
            min_size=0,
            max_size=40,
        )
    )
    adj: dict[int, list[tuple[int, float]]] = {i: [] for i in range(n)}
    for u, v, w in edges:
        if u != v:
            adj[u].append((v, w))
    return n, adj


def _dijkstra(n: int, adj: dict[int, list[tuple[int, float]]]) -> np.ndarray:
    m = np.zeros((n, n))
    for u, out in adj.items():
        for v, w in out:
            m[u, v] = w if m[u, v] == 0 else min(m[u, v], w)
    return dijkstra(csr_matrix(m), directed=True, indices=0)


def _successors(adj: dict[int, list[tuple[int, float]]]):
    return lambda u: [(v, w, (u, v, w)) for v, w in adj[u]]


def _check_path(result, adj, goal: int) -> None:
    assert result.states[0] == 0 and result.states[-1] == goal
    assert len(result.payloads) == len(result.states) - 1
    total = 0.0
    for (u, v, w), a, b in zip(result.payloads, result.states[:-1], result.states[1:]):
        assert (u, v) == (a, b) and (v, w) in adj[u]
        total += w
    assert result.cost == pytest.approx(total)


@PROPERTY
@given(graphs(), st.data())
def test_zero_heuristic_matches_dijkstra(graph, data) -> None:
    n, adj = graph
    goal = data.draw(st.integers(1, n - 1))
    dist = _dijkstra(n, adj)
    if math.isinf(dist[goal]):
        with pytest.raises(SearchFailed) as info:
            astar(0, _successors(adj), lambda s: 0.0, lambda s: s == goal)
        assert "no path exists" in str(info.value)
        return
    result = astar(0, _successors(adj), lambda s: 0.0, lambda s: s == goal)
    assert result.cost == pytest.approx(dist[goal])
    _check_path(result, adj, goal)


@PROPERTY
@given(graphs(), st.data(), st.floats(0.0, 1.0))
def test_consistent_heuristic_keeps_the_optimum(graph, data, scale: float) -> None:
    # A scaled copy of the true distance-to-goal is consistent, so A* stays optimal.
    n, adj = graph
    goal = data.draw(st.integers(1, n - 1))
    m = np.zeros((n, n))  # the reversed graph: distances to the goal
    for u, out in adj.items():
        for v, w in out:
            m[v, u] = w if m[v, u] == 0 else min(m[v, u], w)
    to_goal = dijkstra(csr_matrix(m), directed=True, indices=goal)
    dist = _dijkstra(n, adj)
    if math.isinf(dist[goal]):
        return
    h = lambda s: scale * to_goal[s] if np.isfinite(to_goal[s]) else 1e9  # noqa: E731
    result = astar(0, _successors(adj), h, lambda s: s == goal)
    assert result.cost == pytest.approx(dist[goal])
    _check_path(result, adj, goal)


def test_grid_with_a_wall_and_manhattan_heuristic() -> None:
    # 4-connected 10 x 10 grid, a wall at x = 5 open only at y = 9.
    blocked = {(5, y) for y in range(9)}

    def succ(p):
        x, y = p
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            q = (x + dx, y + dy)
            if 0 <= q[0] < 10 and 0 <= q[1] < 10 and q not in blocked:
                yield q, 1.0, None

    goal = (9, 0)
    result = astar((0, 0), succ, lambda p: abs(p[0] - goal[0]) + abs(p[1] - goal[1]), lambda p: p == goal)
    assert result.cost == 9 + 9 + 9  # up to y = 9, across, back down
    assert len(result.states) == 28
    assert not blocked & set(result.states)
    # The heuristic spares work: fewer expansions than cells reachable.
    assert result.expansions < 100


def test_budget_exhausted_is_a_search_failure_with_the_count() -> None:
    line = lambda k: [(k + 1, 1.0, None)]  # noqa: E731 - an endless chain
    with pytest.raises(SearchFailed) as info:
        astar(0, line, lambda s: 0.0, lambda s: False, max_expansions=50)
    assert info.value.expansions == 50
    assert "budget exhausted" in str(info.value)


def test_unreachable_goal_reports_no_path() -> None:
    adj = {0: [(1, 1.0)], 1: [(0, 1.0)], 2: []}
    with pytest.raises(SearchFailed) as info:
        astar(0, _successors(adj), lambda s: 0.0, lambda s: s == 2)
    assert "no path exists" in str(info.value) and info.value.expansions == 2


def test_states_with_equal_keys_are_merged() -> None:
    # States carry a visit counter that would make every state new; keyed by position,
    # the search still terminates on a cycle and finds the cheap route.
    adj = {0: [(1, 1.0), (2, 5.0)], 1: [(0, 1.0), (2, 1.0)], 2: []}

    def succ(state):
        node, visits = state
        return [((v, visits + 1), w, None) for v, w in adj[node]]

    result = astar((0, 0), succ, lambda s: 0.0, lambda s: s[0] == 2, key=lambda s: s[0])
    assert result.cost == pytest.approx(2.0)
    assert [s[0] for s in result.states] == [0, 1, 2]


def test_finish_hook_ends_the_search_with_its_payload() -> None:
    # A chain 0 -> 1 -> 2 -> ...; from node 3 an analytic "shot" reaches the goal for 0.5.
    chain = lambda k: [(k + 1, 1.0, f"edge {k}")]  # noqa: E731
    shots = []

    def finish(k):
        shots.append(k)
        return (0.5, "shot from 3") if k == 3 else None

    result = astar(0, chain, lambda s: 0.0, lambda s: s == 100, finish=finish)
    assert result.states == [0, 1, 2, 3]
    assert result.payloads == ["edge 0", "edge 1", "edge 2"]
    assert result.finish_payload == "shot from 3"
    assert result.cost == pytest.approx(3.5)
    assert shots == [0, 1, 2, 3]


def test_start_that_is_a_goal() -> None:
    result = astar("a", lambda s: [], lambda s: 0.0, lambda s: s == "a")
    assert result.states == ["a"] and result.payloads == [] and result.cost == 0.0 and result.expansions == 1


def test_deferred_finish_lets_a_cheaper_later_shot_win() -> None:
    # From node 1 a long shot (cost 10) succeeds at once; from node 3 a short one (0.5).
    # Without deferral the first shot ends the search; deferred, the cheaper total wins.
    chain = lambda k: [(k + 1, 1.0, None)] if k < 5 else []  # noqa: E731

    def finish(k):
        return {1: (10.0, "loop from 1"), 3: (0.5, "shot from 3")}.get(k)

    eager = astar(0, chain, lambda s: 0.0, lambda s: False, finish=finish)
    assert eager.finish_payload == "loop from 1" and eager.cost == pytest.approx(11.0)
    deferred = astar(0, chain, lambda s: 0.0, lambda s: False, finish=finish, defer_finish=True)
    assert deferred.finish_payload == "shot from 3" and deferred.cost == pytest.approx(3.5)
    assert deferred.states == [0, 1, 2, 3]


def test_deferred_shot_is_returned_when_the_budget_runs_out() -> None:
    chain = lambda k: [(k + 1, 1.0, None)]  # noqa: E731
    result = astar(0, chain, lambda s: 0.0, lambda s: False, finish=lambda k: (50.0, "far") if k == 1 else None,
                   defer_finish=True, max_expansions=5)
    assert result.finish_payload == "far" and result.cost == pytest.approx(51.0) and result.states == [0, 1]


def test_a_merged_state_is_expanded_only_as_the_arrival_its_parent_records() -> None:
    # Two arrivals at key "B" with different exact states: ("B", 1) first (cost 5, but a
    # heuristic of 0 pops it early), then ("B", 2) by a cheaper route (cost 2). The
    # parent record belongs to ("B", 2); expanding ("B", 1) under it would join a path
    # from one state to moves generated from another (a jump in a Hybrid A* path).
    edges = {"S": [(("B", 1), 5.0), ("A", 1.0)], "A": [(("B", 2), 1.0)], ("B", 1): [("G1", 1.0)], ("B", 2): [("G2", 1.0)]}

    def succ(state):
        return [(nxt, w, state) for nxt, w in edges.get(state, [])]  # payload: the state it came from

    heuristic = {("B", 1): 0.0, ("B", 2): 10.0}
    key = lambda s: s[0] if isinstance(s, tuple) else s  # noqa: E731
    result = astar("S", succ, lambda s: heuristic.get(s, 0.0), lambda s: s in ("G1", "G2"), key=key)
    assert result.states == ["S", "A", ("B", 2), "G2"] and result.cost == pytest.approx(3.0)
    assert result.payloads == result.states[:-1]
