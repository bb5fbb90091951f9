"""From the plan at plan time t to what each vehicle is sent.

The ROV (ArduSub) takes the plan as it is: position, velocity feed-forward (times the plan
clock's rate, so a slowed clock slows the vehicle) and yaw, as one moving GUIDED target.

The boat (ArduRover) takes a position *or* a velocity, never both (reference §2.3), and a
position target inside WP_RADIUS counts as reached (the boat then loiters, drifting within
LOIT_RADIUS). Streaming the plan's positions therefore makes it lag and wander. By default
the boat is flown by heading and speed instead: the plan's velocity plus a correction
proportional to the position error (``position_gain_per_s``), turned into a heading near the
plan's and a signed speed along it (ArduRover reverses when vx < 0 with a heading given), so
the executor closes the loop the firmware leaves open. ``mode="position"`` streams the plan's
position ``lead_s`` ahead instead, as a plain ground station would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hardware.setpoints import Setpoint
from mission.events import Kinematics
from mission.plan_track import PlanPoint


def rov_setpoint(point: PlanPoint, rate: float) -> Setpoint:
    """The ROV's moving target: plan position, velocity scaled by the clock rate, plan yaw."""
    return Setpoint(point.position_ned.copy(), point.velocity_ned * rate, point.yaw_rad)


def stationary_setpoint(position_ned: np.ndarray, yaw_rad: float | None) -> Setpoint:
    return Setpoint(np.asarray(position_ned, dtype=float).copy(), np.zeros(3), yaw_rad)


@dataclass(frozen=True)
class BoatCommand:
    """What the boat is sent: a heading [rad] and a signed speed [m/s] (mode velocity), or a
    position (mode position); ``velocity_ned`` is the velocity this asks for."""

    heading_rad: float | None
    speed_m_s: float
    position_ned: np.ndarray | None
    velocity_ned: np.ndarray


@dataclass(frozen=True)
class BoatGuidanceOptions:
    mode: str = "velocity"  # or "position"
    position_gain_per_s: float = 0.8
    integral_gain_per_s2: float = 0.15  # removes the steady offset a cross current leaves
    max_integral_m_s: float = 0.25
    max_correction_m_s: float = 0.4
    max_heading_correction_rad: float = math.radians(50.0)
    min_speed_m_s: float = 0.04
    speed_limit_m_s: float = 1.2
    lead_s: float = 1.0


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class BoatGuidance:
    """Heading-and-speed guidance of the boat along the plan (see the module docstring)."""

    def __init__(self, options: BoatGuidanceOptions = BoatGuidanceOptions()) -> None:
        self.options = options
        self._integral = np.zeros(2)

    def reset(self) -> None:
        self._integral = np.zeros(2)

    def command(self, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float,
                lead_point: PlanPoint | None = None) -> BoatCommand:
        """The boat's command for the plan at this instant; ``dt_s`` vehicle seconds since the last."""
        o = self.options
        if o.mode == "position":
            target = (lead_point or point).position_ned
            return BoatCommand(None, 0.0, np.asarray(target, dtype=float).copy(), point.velocity_ned * rate)
        v_plan = point.velocity_ned[:2] * rate
        correction = np.zeros(2)
        if estimate is not None and estimate.position_ned is not None:
            error = point.position_ned[:2] - estimate.position_ned[:2]
            self._integral += o.integral_gain_per_s2 * error * max(0.0, dt_s)
            size = float(np.linalg.norm(self._integral))
            if size > o.max_integral_m_s:
                self._integral *= o.max_integral_m_s / size
            correction = o.position_gain_per_s * error
            size = float(np.linalg.norm(correction))
            if size > o.max_correction_m_s:
                correction *= o.max_correction_m_s / size
            correction = correction + self._integral
        wanted = v_plan + correction
        plan_speed = float(np.linalg.norm(v_plan))
        reference = math.atan2(v_plan[1], v_plan[0]) if plan_speed > o.min_speed_m_s else point.yaw_rad
        along = float(wanted[0] * math.cos(reference) + wanted[1] * math.sin(reference))
        across = float(-wanted[0] * math.sin(reference) + wanted[1] * math.cos(reference))
        if abs(along) < o.min_speed_m_s and abs(across) < o.min_speed_m_s:
            return BoatCommand(reference, 0.0, None, np.zeros(3))
        direction = 1.0 if along >= 0 else -1.0
        # steer toward the cross-track correction; reversing, the stern leads and the sense flips
        steer = math.atan2(across, max(abs(along), o.min_speed_m_s)) * direction
        steer = max(-o.max_heading_correction_rad, min(o.max_heading_correction_rad, steer))
        speed = min(o.speed_limit_m_s, math.hypot(along, across)) * direction
        return BoatCommand(_wrap(reference + steer), speed, None, np.array([wanted[0], wanted[1], 0.0]))
