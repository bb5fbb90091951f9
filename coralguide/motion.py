"""How each vehicle may move in a search: motion models shared by every A* here.

``GridMotion`` is the AUV: holonomic in 3-D on a 26-connected lattice.
``ArcMotion`` is the ASV: a Hybrid-A* lattice of forward arcs whose curvature never
exceeds 1 / min_turn_radius, with the heading in the state (a boat turns, it does
not slide sideways).

Both answer ``expand(state)`` with every collision-free move from ``state`` at once
(vectorised), and ``connect(state, goal)`` with a checked final move onto the exact
goal. A move is collision-free at every instant, not only at its end: sampled
points are required to clear the obstacles by the vehicle's margin plus half the
sample spacing, which, because clearance is 1-Lipschitz, covers the whole motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Hashable

import numpy as np

from coralguide import dubins
from coralguide.constraints import VehicleConstraint
from coralguide.grid import ClearanceLattice


@dataclass
class Moves:
    """A batch of moves from one state."""

    states: list[Any]
    ends: np.ndarray  # (m, 3) end positions, NED
    mids: np.ndarray  # (m, 3) mid positions, NED
    lengths: np.ndarray  # (m,) metres
    penalties: np.ndarray  # (m,) dimensionless cost factor >= 0
    geometry: list[np.ndarray]  # per move: (p, 3) points after the start, end included


@dataclass(frozen=True)
class CostWeights:
    """Soft costs that shape paths (all dimensionless multipliers of length).

    ``clearance`` penalises coming within ``influence_m`` of obstacles beyond the hard
    margin (the distance-field heuristic); ``depth_change`` penalises vertical travel
    of the AUV; ``turning`` penalises curvature of the ASV's arcs.
    """

    clearance: float = 2.0
    influence_m: float = 1.0
    depth_change: float = 0.5
    turning: float = 0.1


def clearance_penalty(clearance_m: np.ndarray, required_m: float, weights: CostWeights) -> np.ndarray:
    excess = np.clip(1.0 - (np.asarray(clearance_m) - required_m) / weights.influence_m, 0.0, 1.0)
    return weights.clearance * excess**2


def segment_points(a: np.ndarray, b: np.ndarray, step_m: float) -> np.ndarray:
    """Points from ``a`` (excluded) to ``b`` (included) at most ``step_m`` apart."""
    length = float(np.linalg.norm(b - a))
    count = max(1, int(math.ceil(length / step_m)))
    s = np.linspace(0.0, 1.0, count + 1)[1:, None]
    return a + s * (b - a)


class GridMotion:
    """26-connected lattice moves for the AUV, between ``min_down_m`` and the seabed.

    States are lattice nodes ``(i, j, k)`` or the string ``"start"`` for the exact,
    off-lattice start position.
    """

    def __init__(
        self,
        lattice: ClearanceLattice,
        constraint: VehicleConstraint,
        start_ned: np.ndarray,
        min_down_m: float,
        weights: CostWeights = CostWeights(),
    ) -> None:
        self.lattice = lattice
        self.constraint = constraint
        self.start = np.asarray(start_ned, float)
        self.min_down_m = min_down_m
        self.weights = weights
        self.required = constraint.required_m
        self.sample_step = lattice.res / 2.0
        offsets = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) != (0, 0, 0)]
        self.offsets = np.array(offsets)
        self.offset_len = np.linalg.norm(self.offsets, axis=1) * lattice.res
        self._start_moves: Moves | None = None
        margin = constraint.radius_m
        b = lattice.world.bounds
        lo = np.array([b.north_m[0] + margin, b.east_m[0] + margin, min_down_m])
        hi = np.array([b.north_m[1] - margin, b.east_m[1] - margin, b.max_depth_m])
        # Integer index ranges of the nodes inside the allowed box.
        self._ilo = np.ceil((lo - lattice.origin) / lattice.res - 1e-9).astype(int).tolist()
        self._ihi = np.floor((hi - lattice.origin) / lattice.res + 1e-9).astype(int).tolist()
        self._node_cache: dict[tuple[int, int, int], float | None] = {}
        self._moves_cache: dict[Any, Moves] = {}

    def key(self, state: Any) -> Hashable:
        return state

    def position(self, state: Any) -> np.ndarray:
        return self.start if state == "start" else self.lattice.position(state)

    def _node_ok(self, node: tuple[int, int, int]) -> float | None:
        """The node's clearance if the vehicle may stand there, else None."""
        cached = self._node_cache.get(node, False)
        if cached is not False:
            return cached  # type: ignore[return-value]
        lo, hi = self._ilo, self._ihi
        value: float | None = None
        if lo[0] <= node[0] <= hi[0] and lo[1] <= node[1] <= hi[1] and lo[2] <= node[2] <= hi[2]:
            c = self.lattice.clearance(node)
            value = c if c >= self.required else None
        self._node_cache[node] = value
        return value

    def expand(self, state: Any) -> Moves:
        # The pairing search expands the same follower node once per leader waypoint
        # it is paired with: the moves themselves do not depend on that, so keep them.
        moves = self._moves_cache.get(state)
        if moves is None:
            moves = self._moves_cache[state] = self._expand(state)
        return moves

    def _expand(self, state: Any) -> Moves:
        if state == "start":
            if self._start_moves is None:
                self._start_moves = self._expand_start()
            return self._start_moves
        here = self.position(state)
        c0 = self.lattice.clearance(state)
        states, lengths, clear = [], [], []
        for off, length in zip(self.offsets.tolist(), self.offset_len.tolist()):
            node = (state[0] + off[0], state[1] + off[1], state[2] + off[2])
            c1 = self._node_ok(node)
            # Lipschitz: every point of the edge is clear iff c0 + c1 >= 2 req + length.
            if c1 is None or c0 + c1 < 2.0 * self.required + length:
                continue
            states.append(node)
            lengths.append(length)
            clear.append(c1)
        if not states:
            return _empty_moves()
        ends_arr = self.lattice.positions(np.array(states))
        lengths_arr = np.array(lengths)
        pen = clearance_penalty(np.array(clear), self.required, self.weights)
        pen = pen + self.weights.depth_change * np.abs(ends_arr[:, 2] - here[2]) / lengths_arr
        return Moves(states, ends_arr, 0.5 * (ends_arr + here), lengths_arr, pen, [e[None, :] for e in ends_arr])

    def _expand_start(self) -> Moves:
        lat = self.lattice
        base = np.floor((self.start - lat.origin) / lat.res).astype(int)
        nodes = [
            (int(base[0] + a), int(base[1] + b), int(base[2] + c))
            for a in range(-1, 3) for b in range(-1, 3) for c in range(-1, 3)
        ]  # fmt: skip
        nodes = [n for n in nodes if self._node_ok(n) is not None]
        if not nodes:
            return _empty_moves()
        # Every candidate's straight segment from the exact start, checked in one query.
        segments = [segment_points(self.start, lat.position(n), self.sample_step) for n in nodes]
        flat_ok = self.constraint.ok(np.concatenate(segments), extra_m=self.sample_step / 2)
        cuts = np.cumsum([len(seg) for seg in segments])[:-1]
        keep = [i for i, part in enumerate(np.split(flat_ok, cuts)) if part.all()]
        if not keep:
            return _empty_moves()
        states = [nodes[i] for i in keep]
        geoms = [segments[i] for i in keep]
        ends_arr = np.array([g[-1] for g in geoms])
        lengths = np.linalg.norm(ends_arr - self.start, axis=1)
        pen = clearance_penalty(np.array([lat.clearance(s) for s in states]), self.required, self.weights)
        return Moves(states, ends_arr, 0.5 * (ends_arr + self.start), lengths, pen, geoms)

    def connect(self, state: Any, goal: np.ndarray) -> tuple[float, np.ndarray] | None:
        """Straight final move onto ``goal`` if it is near and clear: (length, points)."""
        here = self.position(state)
        length = float(np.linalg.norm(goal - here))
        if length > 2.0 * self.lattice.res:
            return None
        pts = segment_points(here, goal, self.sample_step)
        if not self.constraint.ok(pts, extra_m=self.sample_step / 2).all():
            return None
        return length, pts


class ArcMotion:
    """Hybrid-A* moves for the ASV on the surface: forward arcs of bounded curvature.

    States are poses ``(north, east, yaw)``; two poses in the same cell with the same
    heading bin are the same search node.
    """

    def __init__(
        self,
        constraint: VehicleConstraint,
        resolution_m: float,
        min_turn_radius_m: float,
        heading_bins: int = 16,
        weights: CostWeights = CostWeights(),
    ) -> None:
        self.constraint = constraint
        self.res = resolution_m
        self.radius = max(min_turn_radius_m, 1e-3)
        self.bins = heading_bins
        self.weights = weights
        self.required = constraint.required_m
        # One step is long enough to leave the cell and to turn by one heading bin at
        # the tightest curvature.
        self.step = max(1.5 * resolution_m, self.radius * 2.0 * math.pi / heading_bins)
        self.sample_step = resolution_m / 2.0
        kmax = 1.0 / self.radius
        self.curvatures = np.array([-kmax, -0.5 * kmax, 0.0, 0.5 * kmax, kmax])
        self._local: list[tuple[np.ndarray, np.ndarray]] = [
            dubins.arc((0.0, 0.0, 0.0), float(k), self.step, self.sample_step) for k in self.curvatures
        ]
        # All arcs' sample points (start excluded) stacked, with where each arc begins:
        # one rotation and one clearance query per expansion instead of one per arc.
        self._stack = np.concatenate([pts[1:] for pts, _ in self._local])
        counts = [len(pts) - 1 for pts, _ in self._local]
        self._starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
        self._ends = np.cumsum(counts) - 1
        self._mids = self._starts + np.array(counts) // 2
        self._turn_yaw = np.array([yaws[-1] for _, yaws in self._local])
        self._turn_pen = weights.turning * np.abs(self.curvatures) * self.radius
        self._moves_cache: dict[Any, Moves] = {}

    def key(self, state: Any) -> Hashable:
        n, e, yaw = state
        b = int(round(yaw / (2 * math.pi) * self.bins)) % self.bins
        return (int(math.floor(n / self.res)), int(math.floor(e / self.res)), b)

    def position(self, state: Any) -> np.ndarray:
        return np.array([state[0], state[1], 0.0])

    def expand(self, state: Any) -> Moves:
        moves = self._moves_cache.get(state)  # see GridMotion.expand
        if moves is None:
            moves = self._moves_cache[state] = self._expand(state)
        return moves

    def _expand(self, state: Any) -> Moves:
        n, e, yaw = state
        cy, sy = math.cos(yaw), math.sin(yaw)
        local = self._stack
        flat = np.empty((len(local), 3))
        flat[:, 0] = n + cy * local[:, 0] - sy * local[:, 1]
        flat[:, 1] = e + sy * local[:, 0] + cy * local[:, 1]
        flat[:, 2] = 0.0
        inside = self.constraint.world.bounds.contains(flat, margin_m=self.constraint.radius_m)
        clear = self.constraint.clearance(flat, cutoff_m=self.required + self.weights.influence_m + 1.0)
        need = self.required + self.sample_step / 2
        good = inside & (clear >= need)
        arc_ok = np.logical_and.reduceat(good, self._starts)
        arc_clear = np.minimum.reduceat(clear, self._starts)
        idx = np.flatnonzero(arc_ok)
        if idx.size == 0:
            return _empty_moves()
        ends = flat[self._ends[idx]]
        states = [(float(p[0]), float(p[1]), float(yaw + dy)) for p, dy in zip(ends.tolist(), self._turn_yaw[idx].tolist())]
        pens = clearance_penalty(arc_clear[idx], self.required, self.weights) + self._turn_pen[idx]
        geoms = [flat[self._starts[i] : self._ends[i] + 1] for i in idx.tolist()]
        return Moves(states, ends, flat[self._mids[idx]], np.full(idx.size, self.step), pens, geoms)

    def connect(self, state: Any, goal: np.ndarray, goal_yaw_rad: float | None = None, reach_m: float | None = None) -> tuple[float, np.ndarray] | None:
        """Dubins (or turn-then-straight) final move onto ``goal`` if clear: (length, points)."""
        here = np.array([state[0], state[1]])
        if reach_m is not None and np.linalg.norm(goal[:2] - here) > reach_m:
            return None
        if goal_yaw_rad is None:
            path = dubins.path_to_point(state, (float(goal[0]), float(goal[1])), self.radius)
        else:
            path = dubins.shortest_path(state, (float(goal[0]), float(goal[1]), goal_yaw_rad), self.radius)
        if path is None:
            return None
        ne, _ = path.sample(self.sample_step)
        pts = np.column_stack([ne[1:], np.zeros(len(ne) - 1)])
        if len(pts) == 0:
            return 0.0, np.array([[goal[0], goal[1], 0.0]])
        if not self.constraint.ok(pts, extra_m=self.sample_step / 2).all():
            return None
        pts[-1] = [goal[0], goal[1], 0.0]
        return path.length_m, pts


def _empty_moves() -> Moves:
    z = np.zeros((0, 3))
    return Moves([], z, z, np.zeros(0), np.zeros(0), [])
