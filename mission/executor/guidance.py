"""From the plan at plan time t to what each vehicle is sent.

The ROV (ArduSub) takes the plan as it is: position, velocity feed-forward (times the plan
clock's rate, so a slowed clock slows the vehicle) and yaw, as one moving GUIDED target.

The boat (ArduRover) takes a position *or* a velocity, never both (reference §2.3), and a
position target inside WP_RADIUS counts as reached (the boat then loiters, drifting within
LOIT_RADIUS). Streaming the plan's positions therefore makes it lag and wander. By default
the boat is flown by heading and speed instead: the plan's velocity (``speed_lead_s`` ahead,
for the lag of the firmware's speed loop) plus a correction proportional to the position
error (``position_gain_per_s``), turned into a heading and a signed ground speed along the
bow (ArduRover reverses when vx < 0 with a heading given), so the executor closes the loop
the firmware leaves open. ``mode="position"`` streams the plan's
position ``lead_s`` ahead instead, as a plain ground station would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hardware.setpoints import Setpoint
from mission.events import Kinematics
from mission.executor.plan_track import PlanPoint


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
    max_astern_m_s: float = 0.2  # through the water: slower than this the boat may back up rather than turn round
    astern_hysteresis_rad: float = math.radians(20.0)
    cross_tolerance_m_s: float = 0.02  # a bow whose cross-drift error is below this is not turned
    max_correction_m_s: float = 0.4
    min_speed_m_s: float = 0.04
    speed_limit_m_s: float = 1.2
    lead_s: float = 1.0  # mode position: vehicle seconds ahead of the plan point the target is
    # mode velocity: the plan's velocity this many vehicle seconds ahead is the feed-forward, for
    # the lag of ArduRover's speed loop (else the boat trails the plan as it speeds up and runs
    # past it as the plan comes to rest, where a few centimetres are seconds of arrival)
    speed_lead_s: float = 0.8


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class BoatGuidance:
    """Heading-and-speed guidance of the boat along the plan (see the module docstring).

    The wanted ground velocity is the plan's (times the clock rate) plus a correction toward
    the plan point. A skid-steered boat moves along its bow; ArduRover's speed loop holds the
    ground speed *along* the bow, so what a current adds is its part *across* the bow. That
    part is observed every cycle (the boat's lateral ground velocity) and builds a slow estimate
    of the current; the bow is then laid along the wanted velocity *through the water*
    (wanted - current), so the boat crabs into a cross current instead of being set off by it,
    and waits with its bow into the current. When that velocity is slow (the plan's ground speed
    near the current's, or the boat a little ahead) it backs up rather than turn round, and a
    bow already near enough is not turned at all: a boat swinging its bow through 150 degrees
    for a few centimetres is carried on by the current meanwhile.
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

    def lead_plan_s(self, rate: float) -> float:
        """How far ahead (plan seconds, at the clock's ``rate``) the ``lead_point`` should be."""
        return (self.options.lead_s if self.options.mode == "position" else self.options.speed_lead_s) * rate

    def command(self, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float,
                lead_point: PlanPoint | None = None) -> BoatCommand:
        """The boat's command for the plan at this instant; ``dt_s`` vehicle seconds since the last;
        ``lead_point`` the plan ``lead_plan_s(rate)`` ahead."""
        o = self.options
        if o.mode == "position":
            target = (lead_point or point).position_ned
            return BoatCommand(None, 0.0, np.asarray(target, dtype=float).copy(), point.velocity_ned * rate)
        v_plan = (lead_point or point).velocity_ned[:2] * rate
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
        heading = self._choose_heading(wanted - self._current, point, estimate)
        # ArduRover holds the ground speed along the bow it has now (while it turns, what it can do)
        yaw = estimate.yaw_rad if estimate is not None and estimate.yaw_rad is not None else heading
        speed = float(np.clip(np.dot(wanted, [math.cos(yaw), math.sin(yaw)]), -o.speed_limit_m_s, o.speed_limit_m_s))
        if self._astern:
            speed = max(speed, -o.max_astern_m_s)
        return BoatCommand(_wrap(heading), speed, None, np.array([wanted[0], wanted[1], 0.0]))

    def _choose_heading(self, through_water: np.ndarray, point: PlanPoint, estimate: Kinematics | None) -> float:
        """The bow along the wanted velocity through the water, ahead or astern, whichever is the
        shorter turn (astern only while that is slow): the current's part across the bow is what
        the boat cannot fight, so the bow must lie along it, in either sense. When that velocity is
        small, so is any heading's error: the bow stays where it is rather than swing round."""
        o = self.options
        now = estimate.yaw_rad if estimate is not None and estimate.yaw_rad is not None else self._heading
        size = float(np.linalg.norm(through_water))
        if size <= o.min_speed_m_s:
            self._heading = self._heading if self._heading is not None else (now if now is not None else point.yaw_rad)
            return self._heading
        ahead = math.atan2(through_water[1], through_water[0])
        astern = _wrap(ahead + math.pi)
        if now is None or size > o.max_astern_m_s:
            self._astern = False
        else:
            turn_ahead, turn_astern = abs(_wrap(ahead - now)), abs(_wrap(astern - now))
            margin = o.astern_hysteresis_rad
            self._astern = turn_astern < turn_ahead + margin if self._astern else turn_astern < turn_ahead - margin
        chosen = astern if self._astern else ahead
        if now is not None and self._heading is not None and abs(_wrap(chosen - self._heading)) < math.pi / 2 \
                and size * abs(math.sin(chosen - self._heading)) <= o.cross_tolerance_m_s:
            return self._heading  # near enough: no small turns back and forth
        self._heading = chosen
        return self._heading

