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
    integral_gain_per_s2: float = 0.05  # removes what offset the current estimate leaves
    max_integral_m_s: float = 0.15
    current_time_constant_s: float = 3.0
    max_current_m_s: float = 0.6
    max_intercept_rad: float = math.radians(70.0)
    astern_below_m_s: float = 0.08  # the wanted ground speed along the path below which the boat backs up
    max_correction_m_s: float = 0.4
    min_speed_m_s: float = 0.04
    speed_limit_m_s: float = 1.2
    lead_s: float = 1.0


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class BoatGuidance:
    """Heading-and-speed guidance of the boat along the plan (see the module docstring).

    The wanted ground velocity is the plan's (times the clock rate) plus a correction toward
    the plan point. A skid-steered boat moves along its bow; ArduRover's speed loop holds the
    ground speed *along* the bow, so what a current adds is its part *across* the bow. That
    part is observed every cycle (the boat's lateral ground velocity) and builds a slow estimate
    of the current; the bow is then pointed along the wanted velocity *through the water*
    (wanted - current), so the boat crabs into a cross current instead of being set off by it,
    and waits with its bow into the current. Far behind the bow's side of the plan it reverses.
    """

    def __init__(self, options: BoatGuidanceOptions = BoatGuidanceOptions()) -> None:
        self.options = options
        self._integral = np.zeros(2)
        self._current = np.zeros(2)
        self._heading: float | None = None
        self._astern = False

    @property
    def current_ned_m_s(self) -> np.ndarray:
        """The current this guidance believes in (north, east m/s)."""
        return self._current.copy()

    def reset(self) -> None:
        self._integral = np.zeros(2)
        self._heading = None
        self._astern = False

    def _observe_current(self, estimate: Kinematics, dt_s: float) -> None:
        if estimate.velocity_ned is None or estimate.yaw_rad is None or dt_s <= 0:
            return
        across = np.array([-math.sin(estimate.yaw_rad), math.cos(estimate.yaw_rad)])
        lateral = float(np.dot(np.asarray(estimate.velocity_ned)[:2], across))
        gain = min(1.0, dt_s / self.options.current_time_constant_s)
        self._current += gain * (lateral - float(np.dot(self._current, across))) * across
        size = float(np.linalg.norm(self._current))
        if size > self.options.max_current_m_s:
            self._current *= self.options.max_current_m_s / size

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
            self._observe_current(estimate, dt_s)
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
        current = float(np.linalg.norm(self._current))
        if plan_speed > o.min_speed_m_s:
            reference = math.atan2(v_plan[1], v_plan[0])
        elif current > o.min_speed_m_s:
            reference = math.atan2(-self._current[1], -self._current[0])  # waiting: the bow into the current
        else:
            reference = self._heading if self._heading is not None else point.yaw_rad
        ref = np.array([math.cos(reference), math.sin(reference)])
        ref_across = np.array([-ref[1], ref[0]])
        along = float(np.dot(wanted, ref))
        # ahead or astern is decided over the ground, with some hysteresis, never by the current
        if self._astern:
            self._astern = along < o.min_speed_m_s
        else:
            self._astern = along < -o.astern_below_m_s
        direction = -1.0 if self._astern else 1.0
        # the crab angle: steer for the wanted velocity *through the water*
        through_water = wanted - self._current
        along_w = float(np.dot(through_water, ref)) * direction
        across_w = float(np.dot(through_water, ref_across))
        steer = math.atan2(across_w * direction, max(along_w, o.min_speed_m_s)) if (abs(along_w) + abs(across_w)) > o.min_speed_m_s else 0.0
        steer = max(-o.max_intercept_rad, min(o.max_intercept_rad, steer))
        heading = _wrap(reference + steer)
        bow = np.array([math.cos(heading), math.sin(heading)])
        speed = float(np.clip(np.dot(wanted, bow), -o.speed_limit_m_s, o.speed_limit_m_s))
        self._heading = heading
        return BoatCommand(_wrap(heading), speed, None, np.array([wanted[0], wanted[1], 0.0]))
