"""The executor's plan clock, read back from the state stream.

A flown sample is judged against the plan at the plan clock of the moment it was
logged: ``plan_time_s`` of the state stream, interpolated linearly at the sample's log
time between the two snapshots around it, and against the plan of the ``plan_id`` in
force. Samples count only while the executor flies a plan (states ``running``,
``paused``, ``holding``) and when both snapshots around them belong to the same plan
and lie at most ``max_gap_s`` apart; otherwise they are left out.

The mission clock is the snapshots' ``vehicle_time_s`` (the vehicles' time, which a
sped-up simulator runs faster than the wall clock); where the stream has none, the
log time stands in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLYING_STATES = ("running", "paused", "holding")
DEFAULT_MAX_GAP_S = 2.0


@dataclass(frozen=True)
class ClockReading:
    """Per sample: ``valid``, ``plan_id`` (-1 where not valid), ``plan_time_s`` and ``mission_s``."""

    valid: np.ndarray
    plan_id: np.ndarray
    plan_time_s: np.ndarray
    mission_s: np.ndarray


class PlanClock:
    """Plan time, plan id and mission time as functions of log time (see the module)."""

    def __init__(self, log_ns: np.ndarray, plan_id: np.ndarray, plan_time_s: np.ndarray, mission_s: np.ndarray,
                 flying: np.ndarray, *, max_gap_s: float = DEFAULT_MAX_GAP_S) -> None:  # fmt: skip
        ok = np.isfinite(plan_time_s) & (plan_id >= 0)
        self.log_ns = np.asarray(log_ns, np.int64)
        self.plan_id = np.where(ok, plan_id, -1)
        self.plan_time_s = np.asarray(plan_time_s, float)
        self.mission_s = np.asarray(mission_s, float)
        self.flying = np.asarray(flying, bool) & ok
        self.max_gap_ns = int(max_gap_s * 1e9)

    @classmethod
    def from_states(cls, log_ns: np.ndarray, vehicle_time_s: np.ndarray, plan_id: np.ndarray, plan_time_s: np.ndarray,
                    state: np.ndarray, *, max_gap_s: float = DEFAULT_MAX_GAP_S) -> PlanClock:  # fmt: skip
        flying = np.isin(state.astype(str), FLYING_STATES)
        vt = np.asarray(vehicle_time_s, float)
        if np.any(flying) and (not np.all(np.isfinite(vt[flying])) or np.any(np.diff(vt[flying]) < 0)):
            vt = log_ns / 1e9  # no usable vehicle clock: the wall clock stands in
        return cls(log_ns, plan_id, plan_time_s, vt, flying, max_gap_s=max_gap_s)

    @classmethod
    def fixed(cls, start_ns: int, duration_s: float) -> PlanClock:
        """Plan 0 started at ``start_ns`` and ran at rate 1 on the log's clock (a .tlog)."""
        log = np.array([start_ns, start_ns + int(round(duration_s * 1e9))], dtype=np.int64)
        return cls(log, np.zeros(2, np.int64), np.array([0.0, duration_s]), log / 1e9, np.ones(2, bool), max_gap_s=duration_s + 1.0)

    def at(self, t_ns: np.ndarray) -> ClockReading:
        t = np.asarray(t_ns, np.int64)
        n = len(self.log_ns)
        i = np.searchsorted(self.log_ns, t, side="right") - 1
        ic = np.clip(i, 0, max(n - 1, 0))
        jc = np.clip(i + 1, 0, max(n - 1, 0))
        if n == 0:
            empty = np.zeros(len(t), bool)
            return ClockReading(empty, np.full(len(t), -1), np.full(len(t), np.nan), np.full(len(t), np.nan))
        exact = (i >= 0) & (self.log_ns[ic] == t) & self.flying[ic]
        between = (i >= 0) & (i + 1 < n) & self.flying[ic] & self.flying[jc] & (self.plan_id[ic] == self.plan_id[jc]) \
            & (self.log_ns[jc] - self.log_ns[ic] <= self.max_gap_ns)  # fmt: skip
        span = np.maximum(self.log_ns[jc] - self.log_ns[ic], 1)
        f = np.where(exact, 0.0, (t - self.log_ns[ic]) / span)
        tau = self.plan_time_s[ic] + f * (self.plan_time_s[jc] - self.plan_time_s[ic])
        mission = self.mission_s[ic] + f * (self.mission_s[jc] - self.mission_s[ic])
        valid = exact | between
        return ClockReading(valid, np.where(valid, self.plan_id[ic], -1), np.where(valid, tau, np.nan), np.where(valid, mission, np.nan))

    def flying_spans(self) -> list[tuple[int, int]]:
        """Index ranges [a, b] of consecutive flying snapshots of one plan, no gap above the limit."""
        spans: list[tuple[int, int]] = []
        start = None
        for k in range(len(self.log_ns)):
            ok = self.flying[k]
            if ok and start is not None and (self.plan_id[k] != self.plan_id[k - 1] or self.log_ns[k] - self.log_ns[k - 1] > self.max_gap_ns):
                spans.append((start, k - 1))
                start = None
            if ok and start is None:
                start = k
            if not ok and start is not None:
                spans.append((start, k - 1))
                start = None
        if start is not None:
            spans.append((start, len(self.log_ns) - 1))
        return [(a, b) for a, b in spans if b > a]

    def grid(self, step_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
        """Instants every ``step_s`` of mission time over the flying spans: (log_ns, mission_s)."""
        logs, missions = [], []
        for a, b in self.flying_spans():
            m = self.mission_s[a : b + 1]
            if not m[-1] > m[0]:
                continue
            g = np.arange(m[0], m[-1] + 1e-9, step_s)
            logs.append(np.interp(g, m, self.log_ns[a : b + 1].astype(float)).astype(np.int64))
            missions.append(g)
        if not logs:
            return np.zeros(0, np.int64), np.zeros(0)
        return np.concatenate(logs), np.concatenate(missions)
