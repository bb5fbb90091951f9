"""A lazily evaluated lattice over the world for grid searches.

Nodes are integer triples (i, j, k) at ``origin + (i, j, k) * resolution`` (NED).
The world's clearance at nodes is computed one tile at a time (``tile`` nodes per
side, vectorised) the first time a search touches the tile, and kept. Memory thus
grows with the region a search explores, not with the size of the site: a transit
through a 1 km wind farm touches a corridor of tiles, never the whole farm.
"""

from __future__ import annotations

import math

import numpy as np

from coralguide.world import World

Node = tuple[int, int, int]


class ClearanceLattice:
    """World clearance sampled on a regular lattice, computed tile by tile on demand.

    Args:
        world: the geometry.
        resolution_m: lattice spacing.
        cap_m: clearances above this are stored as ``cap_m`` (searches only care
            about the near field, and the cap lets tiles skip far obstacles).
    """

    def __init__(self, world: World, resolution_m: float, cap_m: float, tile: int = 16) -> None:
        self.world = world
        self.res = float(resolution_m)
        self.cap_m = float(cap_m)
        self.tile = int(tile)
        b = world.bounds
        self.origin = np.array([b.north_m[0], b.east_m[0], 0.0])
        self.shape = (
            int(math.floor((b.north_m[1] - b.north_m[0]) / self.res)) + 1,
            int(math.floor((b.east_m[1] - b.east_m[0]) / self.res)) + 1,
            int(math.floor(b.max_depth_m / self.res)) + 1,
        )
        self._tiles: dict[tuple[int, int, int], np.ndarray] = {}

    @property
    def tiles_computed(self) -> int:
        return len(self._tiles)

    def position(self, node: Node) -> np.ndarray:
        return self.origin + self.res * np.asarray(node, float)

    def positions(self, nodes: np.ndarray) -> np.ndarray:
        return self.origin + self.res * np.asarray(nodes, float)

    def inside(self, node: Node) -> bool:
        return 0 <= node[0] < self.shape[0] and 0 <= node[1] < self.shape[1] and 0 <= node[2] < self.shape[2]

    def _tile(self, key: tuple[int, int, int]) -> np.ndarray:
        t = self.tile
        axes = [np.arange(key[a] * t, key[a] * t + t) for a in range(3)]
        ii, jj, kk = np.meshgrid(*axes, indexing="ij")
        pts = self.origin + self.res * np.stack([ii, jj, kk], axis=-1).astype(float)
        values = np.minimum(self.world.clearance(pts.reshape(-1, 3), cutoff_m=self.cap_m), self.cap_m)
        arr = values.reshape(t, t, t)
        self._tiles[key] = arr
        return arr

    def clearance(self, node: Node) -> float:
        """World clearance [m] at a node (capped at ``cap_m``)."""
        t = self.tile
        key = (node[0] // t, node[1] // t, node[2] // t)
        arr = self._tiles.get(key)
        if arr is None:
            arr = self._tile(key)
        return float(arr[node[0] % t, node[1] % t, node[2] % t])
