"""A 4S lithium battery: state of charge from the current drawn, voltage sagging under load.

Open-circuit voltage is linear in the state of charge between ``empty_v`` and
``full_v``; the terminal voltage drops by ``internal_resistance_ohm`` times the current.
A failing pack (``drain_factor`` > 1: a weak cell, a leak across the terminals) loses
charge that many times faster than the current drawn says; ``set_charge`` sets the
state of charge outright (a fault injected at a given level).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BatteryParams:
    """Pack figures (Blue Robotics 4S Li-ion 18 Ah by default)."""

    capacity_ah: float = 18.0
    full_v: float = 16.8
    empty_v: float = 13.2
    internal_resistance_ohm: float = 0.02
    initial_charge: float = 1.0  # 0..1


class Battery:
    """Charge bookkeeping; ``draw`` is called every physics step with the current [A]."""

    __slots__ = ("params", "charge", "current_a", "consumed_ah", "drain_factor")

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self.charge = min(max(params.initial_charge, 0.0), 1.0)
        self.current_a = 0.0
        self.consumed_ah = 0.0
        self.drain_factor = 1.0

    def draw(self, current_a: float, dt_s: float) -> None:
        """Take ``current_a`` for ``dt_s`` seconds."""
        self.current_a = current_a
        used = current_a * dt_s / 3600.0
        self.consumed_ah += used
        self.charge = max(0.0, self.charge - self.drain_factor * used / self.params.capacity_ah)

    def set_charge(self, fraction: float) -> None:
        """Set the state of charge (0..1)."""
        self.charge = min(max(float(fraction), 0.0), 1.0)

    @property
    def voltage_v(self) -> float:
        p = self.params
        return p.empty_v + (p.full_v - p.empty_v) * self.charge - p.internal_resistance_ohm * self.current_a

    @property
    def remaining_pct(self) -> int:
        return int(round(100.0 * self.charge))
