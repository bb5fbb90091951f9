"""Blue Robotics T200 thruster: normalised command to thrust, with a first-order lag.

The command is ArduPilot's motor output in -1..1 (PWM = 1500 + 400 * output on ArduSub,
1500 + 500 * output on a Rover with 1000-2000 us outputs). Positive output pushes in
the thruster's strong direction (about 5.25 kgf at 16 V), negative in the weak one
(about 4.1 kgf). Thrust is taken as linear in the command past an optional deadband
(the stock ESC deadband is +/-25 us, i.e. 0.0625 of the range; off by default, because
ArduPilot does not compensate it and a sub that cannot make small thrusts limit-cycles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

KGF_N = 9.80665


@dataclass(frozen=True)
class T200Params:
    """One thruster's limits and response."""

    forward_thrust_n: float = 5.25 * KGF_N
    reverse_thrust_n: float = 4.1 * KGF_N
    time_constant_s: float = 0.05
    deadband: float = 0.0
    max_current_a: float = 24.0  # at full command, 16 V

    def thrust_n(self, command: float) -> float:
        """Steady thrust [N] for a normalised command (positive = strong direction)."""
        c = -1.0 if command < -1.0 else 1.0 if command > 1.0 else command
        mag = abs(c)
        if mag <= self.deadband:
            return 0.0
        if self.deadband > 0.0:
            mag = (mag - self.deadband) / (1.0 - self.deadband)
        return mag * self.forward_thrust_n if c > 0.0 else -mag * self.reverse_thrust_n

    def current_a(self, command: float) -> float:
        """Supply current [A] drawn at a normalised command (grows as |c|^1.5)."""
        mag = min(abs(command), 1.0)
        return self.max_current_a * mag * math.sqrt(mag)

    def lag_alpha(self, dt_s: float) -> float:
        """Blend factor of the exact first-order lag for one step of ``dt_s``."""
        if self.time_constant_s <= 0.0:
            return 1.0
        return 1.0 - math.exp(-dt_s / self.time_constant_s)
