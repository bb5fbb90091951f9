"""BlueBoat (ArduRover, FRAME_CLASS 2 boat, skid steering): mixer and dynamics.

Two T200s at x = -0.488 m, y = -/+0.295 m (port = ThrottleLeft on servo 1, starboard
= ThrottleRight on servo 3; ArduPilot's Gazebo BlueBoat). The mixer is
``AP_MotorsUGV::output_skid_steering`` with MOT_STR_THR_MIX 0.5: left = throttle +
steering, right = throttle - steering, both scaled back together when |throttle| +
|steering| exceeds 1. The hull stays on the surface (down = 0, level) and has a sway
damping two orders of magnitude above its surge damping, so it moves where it points:
in a turn the sideways velocity dies out within a few tenths of a second.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sitl.physics.body import HullParams, RigidBody
from sitl.physics.thruster import T200Params


@dataclass(frozen=True)
class BoatParams:
    """BlueBoat figures; masses in kg, damping per axis (surge, sway, heave, yaw).

    Surge damping gives about 2.5 m/s at full throttle; yaw damping about 90 deg/s
    turning on the spot at full differential thrust.
    """

    mass_kg: float = 20.0
    added_mass_kg: tuple[float, float] = (2.0, 15.0)
    yaw_inertia_kg_m2: float = 4.0
    added_yaw_inertia_kg_m2: float = 1.5
    linear_damping: tuple[float, float, float, float] = (5.0, 100.0, 0.0, 8.0)
    quadratic_damping: tuple[float, float, float, float] = (14.5, 200.0, 0.0, 6.0)
    thruster_x_m: float = -0.488
    thruster_y_m: float = 0.295
    thruster: T200Params = field(default_factory=T200Params)
    electronics_current_a: float = 1.0

    def hull(self) -> HullParams:
        ax, ay = self.added_mass_kg
        m = self.mass_kg
        return HullParams(
            mass_kg=(m + ax, m + ay, m, self.yaw_inertia_kg_m2 + self.added_yaw_inertia_kg_m2),
            linear_damping=self.linear_damping,
            quadratic_damping=self.quadratic_damping,
        )


def skid_mix(throttle: float, steering: float) -> tuple[float, float]:
    """ArduRover skid-steer mixer: throttle and steering (-1..1, steering positive = turn
    right) -> (left, right) motor outputs (-1..1)."""
    t = max(-1.0, min(1.0, throttle))
    s = max(-1.0, min(1.0, steering))
    saturation = abs(t) + abs(s)
    if saturation > 1.0:
        t /= saturation
        s /= saturation
    return t + s, t - s


class BoatDynamics:
    """A BlueBoat on the surface: two thrusters with lag and the hull dynamics."""

    __slots__ = ("params", "body", "outputs", "thrusts_n", "_alpha", "_alpha_dt")

    def __init__(self, params: BoatParams, north_m: float, east_m: float, yaw_rad: float) -> None:
        self.params = params
        self.body = RigidBody(params.hull(), north_m, east_m, 0.0, yaw_rad, surface_locked=True)
        self.outputs: tuple[float, float] = (0.0, 0.0)
        self.thrusts_n = [0.0, 0.0]
        self._alpha = 1.0
        self._alpha_dt = -1.0

    def set_outputs(self, outputs: tuple[float, float]) -> None:
        """(left, right) motor outputs -1..1, held until the next call."""
        self.outputs = outputs

    def step(self, dt_s: float, external_ned_n: tuple[float, float, float], current_ned_m_s: tuple[float, float, float]) -> None:
        """Integrate one step: thruster lag, thrust and yaw moment, hull dynamics."""
        if dt_s != self._alpha_dt:
            self._alpha = self.params.thruster.lag_alpha(dt_s)
            self._alpha_dt = dt_s
        thr = self.params.thruster
        t = self.thrusts_n
        t[0] += self._alpha * (thr.thrust_n(self.outputs[0]) - t[0])
        t[1] += self._alpha * (thr.thrust_n(self.outputs[1]) - t[1])
        # Port thruster at y = -0.295 pushing forward turns the bow to starboard (yaw +).
        mz = self.params.thruster_y_m * (t[0] - t[1])
        self.body.step(dt_s, (t[0] + t[1], 0.0, 0.0), mz, external_ned_n, current_ned_m_s)

    def supply_current_a(self) -> float:
        """Battery current [A] drawn now."""
        thr = self.params.thruster
        return self.params.electronics_current_a + thr.current_a(self.outputs[0]) + thr.current_a(self.outputs[1])
