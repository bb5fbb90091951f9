"""A seeded sweep of randomised plans over every scenario and both first vehicles.

Each plan is measured from its positions alone, by code independent of the checker:
speed (distance per step over its duration), total acceleration (second divided
difference of three consecutive positions: along and across the path together), the
boat's turning radius (the circle through positions 0.15 m of travel apart), and the
velocity column against the positions (its mean over each step against the step's
distance over its duration). 5 scenarios x 2 first vehicles x 20 seeds = 200 plans.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from coralguide.planner import PlannerOptions, PlanResult, plan
from coralguide.scenario import builtin_names, load_scenario, randomized

SEEDS = range(100, 120)
SCENARIOS = builtin_names()
_scenarios: dict = {}


def _scenario(name: str, seed: int):
    """Randomised once for both first vehicles (drawing the tank's takes a while)."""
    if (name, seed) not in _scenarios:
        _scenarios[(name, seed)] = randomized(load_scenario(name), seed)
    return _scenarios[(name, seed)]
ROUNDING = 1e-6 / 0.01  # 6 decimals in the plan file, over a 0.1 s step squared: m/s^2


def _limits_from_positions(result: PlanResult) -> list[str]:
    data = result.data
    t = data.t_s
    dt = np.diff(t)
    wrong = []
    for v in ("asv", "auv"):
        lim = data.limits[v]
        p, vel = data.position[v], data.velocity[v]
        step = np.diff(p, axis=0) / dt[:, None]
        speed = np.linalg.norm(step, axis=1)
        if speed.max() > lim.max_speed_m_s + 1e-5:
            wrong.append(f"{v} speed {speed.max():.4f} > {lim.max_speed_m_s}")
        accel = np.linalg.norm(2.0 * (step[1:] - step[:-1]) / (dt[:-1] + dt[1:])[:, None], axis=1)
        if accel.max() > lim.max_accel_m_s2 + 4 * ROUNDING:
            i = int(np.argmax(accel))
            wrong.append(f"{v} acceleration {accel.max():.4f} > {lim.max_accel_m_s2} at t={t[i + 1]:.1f}")
        mismatch = np.linalg.norm(0.5 * (vel[1:] + vel[:-1]) - step, axis=1)
        if mismatch.max() > 0.01:
            wrong.append(f"{v} velocity column off by {mismatch.max():.4f} m/s")
        if lim.min_turn_radius_m > 0:
            ne = p[:, :2]
            s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ne, axis=0), axis=1))])
            i = np.arange(len(s))
            a = np.searchsorted(s, s - 0.15, side="right") - 1
            b = np.searchsorted(s, s + 0.15, side="left")
            ok = (a >= 0) & (b < len(s))
            x, y, z = ne[a[ok]], ne[i[ok]], ne[b[ok]]
            cross = np.abs((y - x)[:, 0] * (z - x)[:, 1] - (y - x)[:, 1] * (z - x)[:, 0])
            sides = np.linalg.norm(y - x, axis=1) * np.linalg.norm(z - y, axis=1) * np.linalg.norm(z - x, axis=1)
            radius = sides / np.maximum(2.0 * cross, 1e-300)
            if radius.size and radius.min() < lim.min_turn_radius_m * 0.99:
                wrong.append(f"{v} turning radius {radius.min():.3f} < {lim.min_turn_radius_m}")
    return wrong


@pytest.mark.parametrize("name,first", list(itertools.product(SCENARIOS, ("asv", "auv"))))
def test_randomised_plans_keep_every_limit_measured_from_their_positions(name: str, first: str) -> None:
    wrong = []
    for seed in SEEDS:
        scenario = _scenario(name, seed)
        result = plan(scenario, PlannerOptions(first_vehicle=first))
        assert result.report.ok, f"{name} {first} seed {seed}: {result.report.violations[:2]}"
        wrong += [f"{name} {first} seed {seed}: {w}" for w in _limits_from_positions(result)]
        for v in ("asv", "auv"):
            task = scenario.task(v)
            np.testing.assert_allclose(result.data.position[v][[0, -1]], [task.start_ned, task.goal_ned], atol=1e-6)
            np.testing.assert_allclose(result.data.velocity[v][[0, -1]], 0.0, atol=1e-6)
    assert not wrong, wrong
