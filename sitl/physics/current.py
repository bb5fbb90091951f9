"""Water current: uniform in space, constant or slowly varying in time (NED, m/s).

Every model answers ``velocity_ned(time_s)`` for simulated time; the varying ones are
seeded and depend only on the time asked, never on how often or in which order it is
asked, so a run is reproducible whatever the caller's rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

Vector3 = tuple[float, float, float]


class CurrentModel(Protocol):
    """Anything that gives the water velocity at a simulated time."""

    def velocity_ned(self, time_s: float) -> Vector3:
        """Water velocity (north, east, down) [m/s] at ``time_s``."""
        ...


@dataclass(frozen=True)
class UniformCurrent:
    """A constant current; the default (all zero) is still water."""

    north_m_s: float = 0.0
    east_m_s: float = 0.0
    down_m_s: float = 0.0

    def velocity_ned(self, time_s: float) -> Vector3:
        return (self.north_m_s, self.east_m_s, self.down_m_s)


class SinusoidalCurrent:
    """A mean current plus a sinusoid per horizontal axis (a tidal-like swing).

    Each axis gets ``amplitude_m_s * sin(2 pi t / period_s + phase)``, with the two phases
    drawn from ``seed``; the vertical component stays at its mean.
    """

    def __init__(self, mean_ned_m_s: Vector3, amplitude_m_s: float, period_s: float, seed: int = 0) -> None:
        if period_s <= 0:
            raise ValueError("period_s must be positive")
        self.mean_ned_m_s = tuple(float(v) for v in mean_ned_m_s)
        self.amplitude_m_s = float(amplitude_m_s)
        self.period_s = float(period_s)
        phases = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, 2)
        self._phase_n, self._phase_e = float(phases[0]), float(phases[1])

    def velocity_ned(self, time_s: float) -> Vector3:
        w = 2.0 * math.pi * time_s / self.period_s
        mn, me, md = self.mean_ned_m_s
        a = self.amplitude_m_s
        return (mn + a * math.sin(w + self._phase_n), me + a * math.sin(w + self._phase_e), md)


class OrnsteinUhlenbeckCurrent:
    """A mean current plus a mean-reverting random deviation per horizontal axis.

    The deviation is an Ornstein-Uhlenbeck process with stationary standard deviation
    ``std_m_s`` and correlation time ``correlation_time_s``, sampled exactly on a grid
    of ``sample_s`` (drawn lazily, in order, from ``seed``) and linearly interpolated.
    """

    def __init__(
        self,
        mean_ned_m_s: Vector3,
        std_m_s: float,
        correlation_time_s: float,
        seed: int = 0,
        sample_s: float = 1.0,
    ) -> None:
        if correlation_time_s <= 0 or sample_s <= 0:
            raise ValueError("correlation_time_s and sample_s must be positive")
        self.mean_ned_m_s = tuple(float(v) for v in mean_ned_m_s)
        self.std_m_s = float(std_m_s)
        self.sample_s = float(sample_s)
        self._phi = math.exp(-sample_s / correlation_time_s)
        self._kick = self.std_m_s * math.sqrt(1.0 - self._phi**2)
        self._rng = np.random.default_rng(seed)
        self._n = [0.0]
        self._e = [0.0]

    def _extend(self, index: int) -> None:
        while len(self._n) <= index:
            z = self._rng.standard_normal(2)
            self._n.append(self._phi * self._n[-1] + self._kick * float(z[0]))
            self._e.append(self._phi * self._e[-1] + self._kick * float(z[1]))

    def velocity_ned(self, time_s: float) -> Vector3:
        x = max(time_s, 0.0) / self.sample_s
        k = int(x)
        self._extend(k + 1)
        f = x - k
        mn, me, md = self.mean_ned_m_s
        return (
            mn + self._n[k] + f * (self._n[k + 1] - self._n[k]),
            me + self._e[k] + f * (self._e[k + 1] - self._e[k]),
            md,
        )
