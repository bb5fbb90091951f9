"""The plan clock read back from snapshots (hypothesis): linear between snapshots of one
plan while flying, nothing across a replan, a gap or a state that does not fly a plan."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from logs.clock import PlanClock

T0 = 1_765_780_000_000_000_000


@settings(max_examples=80, deadline=None)
@given(
    rate=st.floats(0.2, 5.0),  # plan seconds per wall second (a simulator sped up or slowed)
    n=st.integers(3, 60),
    dt_ms=st.integers(20, 500),
    replan_at=st.integers(1, 59),
    queries=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30),
)
def test_linear_within_a_plan_and_nothing_across(rate, n, dt_ms, replan_at, queries) -> None:
    log = T0 + np.arange(n, dtype=np.int64) * dt_ms * 1_000_000
    wall = (log - T0) / 1e9
    k = min(replan_at, n - 1)
    pid = np.where(np.arange(n) >= k, 1, 0)
    tau = np.where(pid == 1, (wall - wall[k]) * rate, wall * rate)
    mission = 50.0 + wall * rate
    states = np.array(["running"] * n, dtype=object)
    clock = PlanClock.from_states(log, mission, pid, tau, states)
    q = (T0 + np.array(queries) * (log[-1] - T0)).astype(np.int64)
    r = clock.at(q)
    qw = (q - T0) / 1e9
    i = np.searchsorted(log, q, side="right") - 1
    j = np.minimum(i + 1, n - 1)
    expected_valid = np.isin(q, log) | ((i + 1 < n) & (pid[i] == pid[j]))
    assert r.valid.tolist() == expected_valid.tolist()
    ok = r.valid
    expect = np.where(r.plan_id == 1, (qw - wall[k]) * rate, qw * rate)
    np.testing.assert_allclose(r.plan_time_s[ok], expect[ok], atol=1e-6)
    np.testing.assert_allclose(r.mission_s[ok], 50.0 + qw[ok] * rate, atol=1e-6)
    assert np.all(r.plan_id[ok] == pid[i[ok]])


def test_states_that_do_not_fly_and_gaps_are_left_out() -> None:
    log = T0 + np.array([0, 100, 200, 300, 4000, 4100], dtype=np.int64) * 1_000_000
    tau = np.array([0.0, 0.1, 0.2, 0.3, 4.0, 4.1])
    states = np.array(["approach", "running", "running", "paused", "running", "done"], dtype=object)
    clock = PlanClock.from_states(log, 10 + tau, np.zeros(6, np.int64), tau, states)
    q = T0 + np.array([50, 150, 250, 2000, 4050], dtype=np.int64) * 1_000_000
    r = clock.at(q)
    assert r.valid.tolist() == [False, True, True, False, False]  # approach; flying; flying (paused counts); a 3.7 s gap; done
    np.testing.assert_allclose(r.plan_time_s[1:3], [0.15, 0.25])
    assert clock.flying_spans() == [(1, 3)]
