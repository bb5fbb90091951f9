"""Step 1 of Algorithm 1: A* for the first vehicle, with CoralGuide's heuristics.

The cost of a move is its length times ``1 + penalties``: a distance-field term that
keeps clearance from obstacles, a depth-change term for the AUV, a turning term for
the ASV, and a tether-reach term that keeps the first vehicle within the tether's
horizontal reach of the corridor the second vehicle must travel (its start-goal
segment). The heuristic is the straight-line distance to the goal, inflated by
``heuristic_weight`` (weighted A*, bounded suboptimality ``heuristic_weight``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coralguide.astar import SearchFailed, astar
from coralguide.motion import ArcMotion, GridMotion, Moves
from coralguide.world import World


_SHOT_PENALTY_LIMIT = 0.05
_SHOT_EVERY = 6
_OVERHEAD_CELL_M = 0.25
_OVERHEAD_GRID_CELLS = 40_000  # sites up to 50 m x 50 m read every cell at once


@dataclass(frozen=True)
class TetherReach:
    """Soft limits that keep the first vehicle's path easy for the tether.

    ``corridor`` is the second vehicle's start and goal (2, 3); ``reach_m`` the
    horizontal distance the tether can span at the working depth: the first vehicle
    pays for straying beyond ``free_fraction`` of it from the corridor. When the
    first vehicle is the boat, ``world`` and ``cable_depths_m`` add a second term:
    the cable hangs below the boat through those depths, so passing right over a
    subsea structure (a BOP stack) forces the tether against it and the second
    vehicle into a narrow pairing; the boat pays for obstacles within
    ``overhead_radius_m`` of the water column below it.
    """

    corridor: np.ndarray
    reach_m: float
    weight: float = 4.0
    free_fraction: float = 0.6
    world: World | None = None
    cable_depths_m: tuple[float, ...] = ()
    overhead_weight: float = 2.0
    overhead_radius_m: float = 2.0
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def penalty(self, points: np.ndarray) -> np.ndarray:
        a = self.corridor[0, :2]
        b = self.corridor[1, :2]
        ab = b - a
        denom = float(ab @ ab)
        p = np.atleast_2d(points)[:, :2]
        t = np.zeros(len(p)) if denom < 1e-12 else np.clip(((p - a) @ ab) / denom, 0.0, 1.0)
        dist = np.linalg.norm(p - (a + t[:, None] * ab), axis=1)
        excess = np.maximum(dist / self.reach_m - self.free_fraction, 0.0)
        pen = self.weight * excess**2
        if self.world is not None and self.world.obstacles and self.cable_depths_m:
            pen = pen + self._overhead(p)
        return pen

    def _overhead(self, ne: np.ndarray) -> np.ndarray:
        """Water-column penalty, read on a 25 cm grid and cached (a soft cost needs no more)."""
        cells = np.rint(ne / _OVERHEAD_CELL_M).astype(np.int64)
        grid = self._grid()
        if grid is not None:
            lo, values = grid
            idx = cells - lo
            if np.all((idx >= 0) & (idx < np.array(values.shape))):
                return values[idx[:, 0], idx[:, 1]]
        keys = list(map(tuple, cells.tolist()))
        cache = self._cache
        missing = [i for i, k in enumerate(keys) if k not in cache]
        if missing:
            values = self._column_penalty(cells[missing])
            for i, v in zip(missing, values.tolist()):
                cache[keys[i]] = v
        return np.array([cache[k] for k in keys])

    def _column_penalty(self, cells: np.ndarray) -> np.ndarray:
        """The penalty of the water column below each 25 cm cell's centre."""
        centres = cells * _OVERHEAD_CELL_M
        depths = np.asarray(self.cable_depths_m)
        column = np.concatenate([np.repeat(centres, len(depths), axis=0), np.tile(depths, len(centres))[:, None]], axis=1)
        near = self.world.obstacle_distance(column, cutoff_m=self.overhead_radius_m).reshape(len(centres), len(depths)).min(axis=1)
        return self.overhead_weight * np.maximum(1.0 - near / self.overhead_radius_m, 0.0) ** 2

    def _grid(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lowest cell, every cell's penalty) over a small site, read in one query on
        first use (cheaper than the searches' many small ones); None on a large site."""
        if "grid" not in self._cache:
            b = self.world.bounds
            lo = np.floor(np.array([b.north_m[0], b.east_m[0]]) / _OVERHEAD_CELL_M).astype(np.int64) - 1
            hi = np.ceil(np.array([b.north_m[1], b.east_m[1]]) / _OVERHEAD_CELL_M).astype(np.int64) + 1
            shape = hi - lo + 1
            grid = None
            if int(np.prod(shape)) <= _OVERHEAD_GRID_CELLS:
                ii, jj = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
                cells = np.column_stack([ii.ravel(), jj.ravel()]) + lo
                grid = (lo, self._column_penalty(cells).reshape(tuple(shape)))
            self._cache["grid"] = grid
        return self._cache["grid"]


@dataclass
class PathResult:
    """A vehicle's searched path: dense points from start to goal and search effort."""

    points: np.ndarray  # (P, 3) NED, start first, goal last, spacing <= half the resolution
    nodes: np.ndarray  # (Q, 3) the search states' positions (the A* waypoints), start and goal included
    expansions: int


def _successors(motion: GridMotion | ArcMotion, reach: TetherReach | None):
    def successors(state):
        moves: Moves = motion.expand(state)
        if not moves.states:
            return []
        pen = moves.penalties
        if reach is not None:
            pen = pen + reach.penalty(moves.ends)
        costs = moves.lengths * (1.0 + pen)
        return list(zip(moves.states, costs.tolist(), moves.geometry))

    return successors


def search_path(
    motion: GridMotion | ArcMotion,
    start_state,
    goal_ned: np.ndarray,
    *,
    goal_yaw_rad: float | None = None,
    reach: TetherReach | None = None,
    heuristic_weight: float = 1.5,
    max_expansions: int = 200_000,
) -> PathResult:
    """A* from ``start_state`` to the exact ``goal_ned`` with the motion model's moves.

    Raises ``SearchFailed`` when the goal cannot be reached.
    """
    goal = np.asarray(goal_ned, float)
    start_pos = motion.position(start_state)
    if isinstance(motion, ArcMotion):
        shot_reach = 20.0 * motion.step

        tries = [0]

        def finish(state):
            # As Hybrid A* does, try the analytic shot only every few expansions unless
            # the goal is near: a rejected shot costs as much as several expansions.
            tries[0] += 1
            near = float(np.linalg.norm(motion.position(state)[:2] - goal[:2])) <= 4.0 * motion.step
            if not near and tries[0] % _SHOT_EVERY != 1:
                return None
            shot = motion.connect(state, goal, goal_yaw_rad, reach_m=shot_reach)
            # A long analytic shot skips the move costs: accept it only where those
            # soft limits do not object (so it cannot cut straight over a BOP).
            if shot is not None and reach is not None:
                # Penalties at the shot's own ends are unavoidable (a goal above a BOP).
                pen = reach.penalty(np.concatenate([shot[1][::4], [motion.position(state), goal]]))
                if float(pen[:-2].max(initial=0.0)) > float(pen[-2:].max()) + _SHOT_PENALTY_LIMIT:
                    return None
            return shot
    else:

        def finish(state):
            return motion.connect(state, goal)

    def heuristic(state) -> float:
        return heuristic_weight * float(np.linalg.norm(motion.position(state) - goal))

    result = astar(
        start_state,
        _successors(motion, reach),
        heuristic,
        is_goal=lambda s: False,
        key=motion.key,
        finish=finish,
        max_expansions=max_expansions,
    )
    pieces = [start_pos[None, :]] + list(result.payloads)
    pieces.append(result.finish_payload)
    points = np.concatenate(pieces)
    nodes = np.array([motion.position(s) for s in result.states] + [goal])
    # Drop repeated points (a zero-length final connection).
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    return PathResult(points=points[keep], nodes=nodes, expansions=result.expansions)


def resample_polyline(points: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``spacing_m`` (or slightly less) along a polyline, both ends kept.

    Returns the points and their arc-length positions.
    """
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])
    count = max(1, int(math.ceil(total / spacing_m)))
    s = np.linspace(0.0, total, count + 1)
    out = np.column_stack([np.interp(s, cum, points[:, a]) for a in range(points.shape[1])])
    return out, s


__all__ = ["PathResult", "SearchFailed", "TetherReach", "resample_polyline", "search_path"]
