"""Seeded noise for the simulator, drawn in blocks so that one sample costs a float read.

A sensor reads a handful of noise samples per reading, hundreds of times per simulated
second; ``numpy.random.Generator.normal()`` costs about half a microsecond per call,
while taking the next value of a pre-drawn block costs a tenth of that. Blocks are
drawn from the same generator in order, so the stream is exactly reproducible for a
seed.
"""

from __future__ import annotations

import numpy as np

_BLOCK = 2048


class NormalStream:
    """Standard normal samples from one seeded ``numpy.random.Generator``."""

    __slots__ = ("_rng", "_block", "_index")

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._block: list[float] = []
        self._index = 0

    def next(self) -> float:
        """One N(0, 1) sample."""
        if self._index >= len(self._block):
            self._block = self._rng.standard_normal(_BLOCK).tolist()
            self._index = 0
        value = self._block[self._index]
        self._index += 1
        return value

    def uniform(self) -> float:
        """One U(0, 1) sample (drawn directly; used rarely)."""
        return float(self._rng.random())


def spawn_streams(seed: int, count: int) -> list[NormalStream]:
    """``count`` independent streams derived from one seed (``numpy.random.SeedSequence.spawn``)."""
    children = np.random.SeedSequence(seed).spawn(count)
    return [NormalStream(np.random.default_rng(child)) for child in children]
