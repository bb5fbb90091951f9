"""The flown trajectories on a common grid: tether, clearances and Table I.

Both vehicles are interpolated onto instants every ``GRID_STEP_S`` of mission time
over the spans the executor flew a plan (:meth:`logs.clock.PlanClock.grid`). There the
tether is rebuilt as a catenary between the attachment points (``coralguide.tether``,
the plan's length and attachments, 64 lumped points as ``coralguide check`` uses), and
the vehicles' bodies and the tether are measured against the obstacles and the seabed
(``coralguide.world``). Work is done in blocks, so memory does not grow with the run.

Table I of the flown trajectories follows the definitions of ``coralguide.metrics``
(see its docstring): LASV/LAUV path length, NC collision intervals (a body or the
tether inside an obstacle or the seabed, counted per kind and vehicle as ``coralguide
check`` does), NT over-stretch intervals, AVGD mean distance, STDS/STDU speed spread,
STDT spread of the tether midpoint's speed, DOBS closest approach to an obstacle,
DURATION the mission time flown. CASV/CAUV (planning times) do not apply.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from coralguide.planfile import VEHICLES, PlanData
from coralguide.tether import catenary_batch
from coralguide.verify import CHECK_TETHER_POINTS
from logs.clock import PlanClock
from logs.deviation import interpolate_track
from logs.rundata import Track

GRID_STEP_S = 0.1
NEAR_TAUT = 0.9
_BLOCK = 2048


@dataclass
class Grid:
    """Both vehicles at common instants (M,): mission time, log time, plan id, span index."""

    mission_s: np.ndarray
    log_ns: np.ndarray
    plan_id: np.ndarray
    span: np.ndarray
    position: dict[str, np.ndarray]
    velocity: dict[str, np.ndarray]


@dataclass
class TetherSeries:
    """Per grid instant: attachment distance, length, ratio, tether midpoint and clearances (m)."""

    distance_m: np.ndarray
    length_m: np.ndarray
    midpoint_ned: np.ndarray
    tether_obstacle_m: np.ndarray
    tether_seabed_m: np.ndarray
    body_obstacle_m: dict[str, np.ndarray]
    body_seabed_m: dict[str, np.ndarray]

    @property
    def ratio(self) -> np.ndarray:
        return self.distance_m / self.length_m


def build_grid(tracks: dict[str, Track], clock: PlanClock, plans: dict[int, PlanData], step_s: float = GRID_STEP_S) -> Grid | None:
    if not all(v in tracks and len(tracks[v]) for v in VEHICLES):
        return None
    log_ns, mission = clock.grid(step_s)
    if len(log_ns) == 0:
        return None
    reading = clock.at(log_ns)
    ok = reading.valid & np.isin(reading.plan_id, list(plans))
    pos, vel = {}, {}
    for v in VEHICLES:
        p, valid = interpolate_track(tracks[v], log_ns)
        ok &= valid
        pos[v] = p
    span = np.concatenate([[0], np.cumsum(np.diff(mission) > step_s * 1.5)]) if len(mission) else np.zeros(0, int)
    for v in VEHICLES:
        track = tracks[v]
        if track.velocity_ned is not None and np.all(np.isfinite(track.velocity_ned)):
            base = float(track.log_ns[0])
            vel[v] = np.column_stack([np.interp(log_ns - base, track.log_ns - base, track.velocity_ned[:, a]) for a in range(3)])
        else:
            vel[v] = np.gradient(pos[v], mission, axis=0) if len(mission) > 1 else np.zeros_like(pos[v])
    keep = np.flatnonzero(ok)
    if keep.size < 2:
        return None
    # Left-out instants split a span, so that nothing is measured across a hole.
    span = span[keep] + np.concatenate([[0], np.cumsum(np.diff(keep) > 1)])
    return Grid(mission[keep], log_ns[keep], reading.plan_id[keep], span, {v: pos[v][keep] for v in VEHICLES}, {v: vel[v][keep] for v in VEHICLES})


def tether_series(grid: Grid, plans: dict[int, PlanData]) -> TetherSeries:
    m = len(grid.mission_s)
    out = TetherSeries(np.empty(m), np.empty(m), np.empty((m, 3)), np.empty(m), np.empty(m),
                       {v: np.empty(m) for v in VEHICLES}, {v: np.empty(m) for v in VEHICLES})  # fmt: skip
    for pid, plan in plans.items():
        sel = np.flatnonzero(grid.plan_id == pid)
        for start in range(0, sel.size, _BLOCK):
            idx = sel[start : start + _BLOCK]
            a = grid.position["asv"][idx] + plan.asv_attach_ned
            b = grid.position["auv"][idx] + plan.auv_attach_ned
            shapes = catenary_batch(a, b, plan.tether_length_m, CHECK_TETHER_POINTS)
            inner = shapes.points[:, 1:-1]
            out.distance_m[idx] = shapes.chord_m
            out.length_m[idx] = plan.tether_length_m
            out.midpoint_ned[idx] = shapes.points[:, CHECK_TETHER_POINTS // 2]
            out.tether_obstacle_m[idx] = plan.world.obstacle_distance(inner).min(axis=1)
            out.tether_seabed_m[idx] = plan.world.seabed.clearance(inner).min(axis=1)
            for v in VEHICLES:
                p = grid.position[v][idx]
                r = plan.limits[v].radius_m
                out.body_obstacle_m[v][idx] = plan.world.obstacle_distance(p) - r
                out.body_seabed_m[v][idx] = plan.world.seabed.clearance(p) - r
    return out


def _intervals(bad: np.ndarray, span: np.ndarray) -> int:
    """Contiguous runs of ``bad`` (a new span starts a new run)."""
    if not bad.any():
        return 0
    starts = bad & np.concatenate([[True], ~bad[:-1] | (np.diff(span) != 0)])
    return int(starts.sum())


def _r(x: float | None, nd: int = 3) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), nd)


def tether_stats(grid: Grid, series: TetherSeries) -> dict[str, Any]:
    dt = np.diff(grid.mission_s)
    same = np.diff(grid.span) == 0
    ratio = series.ratio
    above = (ratio[:-1] > NEAR_TAUT) & same
    finite_obstacles = np.isfinite(series.tether_obstacle_m).any()
    return {
        "distance_mean_m": _r(series.distance_m.mean()), "distance_max_m": _r(series.distance_m.max()),
        "ratio_mean": _r(ratio.mean()), "ratio_max": _r(ratio.max()),
        "slack_min_m": _r((series.length_m - series.distance_m).min()),
        "time_above_90pct_s": _r(float(dt[above].sum()), 2),
        "tether_obstacle_min_m": _r(series.tether_obstacle_m.min()) if finite_obstacles else None,
        "tether_seabed_min_m": _r(series.tether_seabed_m.min()),
        **{f"{v}_obstacle_min_m": (_r(series.body_obstacle_m[v].min()) if finite_obstacles else None) for v in VEHICLES},
        **{f"{v}_seabed_min_m": _r(series.body_seabed_m[v].min()) for v in VEHICLES},
    }  # fmt: skip


def flown_table1(grid: Grid, series: TetherSeries) -> dict[str, Any]:
    same = np.diff(grid.span) == 0
    dt = np.diff(grid.mission_s)
    out: dict[str, Any] = {}
    for v, key in (("asv", "LASV"), ("auv", "LAUV")):
        steps = np.linalg.norm(np.diff(grid.position[v], axis=0), axis=1)
        out[key] = _r(steps[same].sum())
    nc = sum(_intervals(series.body_obstacle_m[v] < 0, grid.span) + _intervals(series.body_seabed_m[v] < 0, grid.span) for v in VEHICLES)
    nc += _intervals(series.tether_obstacle_m < 0, grid.span) + _intervals(series.tether_seabed_m < 0, grid.span)
    out["NC"] = nc
    out["NT"] = _intervals(series.distance_m - series.length_m > 1e-6, grid.span)
    out["AVGD"] = _r(np.linalg.norm(grid.position["asv"] - grid.position["auv"], axis=1).mean())
    out["STDS"] = _r(np.std(np.linalg.norm(grid.velocity["asv"], axis=1)))
    out["STDU"] = _r(np.std(np.linalg.norm(grid.velocity["auv"], axis=1)))
    mid_speed = np.linalg.norm(np.diff(series.midpoint_ned, axis=0), axis=1)[same] / dt[same]
    out["STDT"] = _r(np.std(mid_speed)) if mid_speed.size else None
    obstacles = np.isfinite(series.tether_obstacle_m).any()
    out["DOBS"] = _r(min(series.body_obstacle_m["asv"].min(), series.body_obstacle_m["auv"].min(), series.tether_obstacle_m.min())) if obstacles else None
    out["DURATION"] = _r(float(dt[same].sum()))
    return out
