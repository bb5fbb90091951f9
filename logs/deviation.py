"""Deviation of flown samples from the plan (the seed paper's Table II, and more).

Each sample's deviation is ``flown - plan(plan_time)`` with the plan clock of
:mod:`logs.clock`, per axis of the plan frame (north, east, down). Along-track error is
the deviation's component along the planned velocity (positive: ahead of the plan),
cross-track error the length of the rest (3-D); both only where the plan moves
(faster than ``MOVING_M_S``). Figures are in millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from coralguide.planfile import VEHICLES, PlanData
from logs.clock import PlanClock
from logs.rundata import Track

MOVING_M_S = 0.05
MAX_TRUTH_GAP_S = 1.0


class PlanCurves:
    """A plan's positions (cubic Hermite through its samples and velocities) and velocities (linear)."""

    def __init__(self, plan: PlanData) -> None:
        self.plan = plan
        self.t_s = plan.t_s
        self._pos = {v: CubicHermiteSpline(plan.t_s, plan.position[v], plan.velocity[v], axis=0) for v in VEHICLES}

    def position(self, vehicle: str, plan_time_s: np.ndarray) -> np.ndarray:
        return self._pos[vehicle](np.clip(plan_time_s, 0.0, self.t_s[-1]))

    def velocity(self, vehicle: str, plan_time_s: np.ndarray) -> np.ndarray:
        tau = np.clip(plan_time_s, 0.0, self.t_s[-1])
        vel = self.plan.velocity[vehicle]
        return np.column_stack([np.interp(tau, self.t_s, vel[:, a]) for a in range(3)])


@dataclass
class Samples:
    """Flown samples that fall under the plan clock, with their plan position."""

    mission_s: np.ndarray
    plan_id: np.ndarray
    plan_time_s: np.ndarray
    position_ned: np.ndarray
    plan_ned: np.ndarray
    plan_velocity_ned: np.ndarray

    @property
    def deviation_ned(self) -> np.ndarray:
        return self.position_ned - self.plan_ned


def under_plan(track: Track, vehicle: str, clock: PlanClock, curves: dict[int, PlanCurves]) -> Samples:
    reading = clock.at(track.log_ns)
    keep = reading.valid & np.isin(reading.plan_id, list(curves))
    pid, tau = reading.plan_id[keep], reading.plan_time_s[keep]
    plan_p = np.empty((len(tau), 3))
    plan_v = np.empty((len(tau), 3))
    for k, c in curves.items():
        sel = pid == k
        if sel.any():
            plan_p[sel] = c.position(vehicle, tau[sel])
            plan_v[sel] = c.velocity(vehicle, tau[sel])
    return Samples(reading.mission_s[keep], pid, tau, track.position_ned[keep], plan_p, plan_v)


def _mm(x: float) -> float:
    return round(1000.0 * float(x), 1)


def deviation_stats(samples: Samples) -> dict[str, Any] | None:
    """Table II figures of one vehicle (mm), or None without samples."""
    if len(samples.mission_s) == 0:
        return None
    dev = samples.deviation_ned
    norm = np.linalg.norm(dev, axis=1)
    speed = np.linalg.norm(samples.plan_velocity_ned, axis=1)
    moving = speed > MOVING_M_S
    out: dict[str, Any] = {
        "samples": int(len(norm)),
        "mean_abs_mm": [_mm(v) for v in np.mean(np.abs(dev), axis=0)],
        "max_abs_mm": [_mm(v) for v in np.max(np.abs(dev), axis=0)],
        "mean_3d_mm": _mm(norm.mean()),
        "rms_3d_mm": _mm(np.sqrt(np.mean(norm**2))),
        "max_3d_mm": _mm(norm.max()),
        "moving_samples": int(moving.sum()),
    }
    if moving.any():
        direction = samples.plan_velocity_ned[moving] / speed[moving, None]
        along = np.einsum("ij,ij->i", dev[moving], direction)
        cross = np.linalg.norm(dev[moving] - along[:, None] * direction, axis=1)
        out.update({
            "along_mean_mm": _mm(along.mean()), "along_mean_abs_mm": _mm(np.abs(along).mean()), "along_max_abs_mm": _mm(np.abs(along).max()),
            "cross_mean_mm": _mm(cross.mean()), "cross_max_mm": _mm(cross.max()),
        })  # fmt: skip
    return out


def interpolate_track(track: Track, log_ns: np.ndarray, max_gap_s: float = MAX_TRUTH_GAP_S) -> tuple[np.ndarray, np.ndarray]:
    """(positions (M, 3), valid (M,)) of ``track`` at ``log_ns``: linear between samples at
    most ``max_gap_s`` apart (exact samples always valid)."""
    t = track.log_ns
    q = np.asarray(log_ns, np.int64)
    if len(t) == 0:
        return np.full((len(q), 3), np.nan), np.zeros(len(q), bool)
    i = np.clip(np.searchsorted(t, q, side="right") - 1, 0, len(t) - 1)
    j = np.clip(i + 1, 0, len(t) - 1)
    exact = t[i] == q
    inside = (q >= t[0]) & (q <= t[-1]) & (t[j] - t[i] <= int(max_gap_s * 1e9))
    valid = exact | inside
    base = float(t[0])
    pos = np.column_stack([np.interp(q - base, t - base, track.position_ned[:, a]) for a in range(3)])
    return pos, valid


def estimate_vs_truth(estimate: Track, truth: Track, spans_ns: list[tuple[int, int]] | None = None) -> dict[str, Any] | None:
    """Estimate minus ground truth (interpolated at the estimate's times), mm; with ``spans_ns``
    only inside those [start, end] log-time spans (the plan's flight: before a boat's first GPS
    fix its estimate is no position at all), and ``at_start_mm`` the error at the first one's
    start, per axis: the registration the flight began with."""
    truth_p, valid = interpolate_track(truth, estimate.log_ns)
    if spans_ns is not None:
        inside = np.zeros(len(estimate.log_ns), bool)
        for a, b in spans_ns:
            inside |= (estimate.log_ns >= a) & (estimate.log_ns <= b)
        valid &= inside
    if not valid.any():
        return None
    err = estimate.position_ned[valid] - truth_p[valid]
    norm = np.linalg.norm(err, axis=1)
    return {
        "at_start_mm": [_mm(v) for v in err[0]],
        "samples": int(valid.sum()),
        "mean_abs_mm": [_mm(v) for v in np.mean(np.abs(err), axis=0)],
        "max_abs_mm": [_mm(v) for v in np.max(np.abs(err), axis=0)],
        "mean_3d_mm": _mm(norm.mean()),
        "rms_3d_mm": _mm(np.sqrt(np.mean(norm**2))),
        "max_3d_mm": _mm(norm.max()),
    }
