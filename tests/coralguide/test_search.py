"""The first vehicle's search heuristics: the tether-reach and water-column penalties."""

from __future__ import annotations

import numpy as np
import pytest

import coralguide.search as search
from coralguide.scenario import load_scenario
from coralguide.search import TetherReach


def _reach() -> TetherReach:
    scenario = load_scenario("bop")
    corridor = np.array([scenario.auv.start_ned, scenario.auv.goal_ned])
    return TetherReach(corridor, 5.0, world=scenario.world, cable_depths_m=(0.5, 3.0, 5.5, 8.0))


def test_the_water_column_penalty_is_the_same_read_at_once_or_cell_by_cell(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(3)
    points = np.column_stack([rng.uniform(-10, 10, 500), rng.uniform(-10, 10, 500), np.zeros(500)])
    at_once = _reach().penalty(points)
    monkeypatch.setattr(search, "_OVERHEAD_GRID_CELLS", 0)  # as on a large site
    one_by_one = _reach().penalty(points)
    np.testing.assert_allclose(at_once, one_by_one, rtol=0, atol=0)
    # Right over the BOP stack the boat pays; far from it (and from the corridor) only the reach term.
    above = _reach().penalty(np.array([[0.0, 0.0, 0.0]]))[0]
    assert above > 1.0
