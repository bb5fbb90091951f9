"""The setpoint envelope: an independent guard in front of each link that refuses any target
outside the plan's bounds plus a margin, faster than the vehicle's speed limit, or too far from
where the vehicle says it is, whatever produced it (the guidance, the approach, a replan, a bug
upstream, or telemetry that lies).

``SetpointEnvelope`` is the rule, in the plan frame: a position target must lie within the plan's
bounds grown by ``margin_m`` (north, east; depth from ``-margin_m`` to the deepest bound plus
``margin_m``; the surface vehicle's depth is not judged: its ``Role``), within ``max_lead_m`` of
the vehicle's reported position (horizontally for the surface vehicle); a velocity (or the
boat's signed speed) at most
``speed_factor`` times the plan's speed limit of that vehicle; every number finite.

``SetpointGuard`` applies it to every message a link is about to send (``MavlinkLink.add_send_guard``):
SET_POSITION_TARGET_LOCAL_NED (through the vehicle's frame map), SET_POSITION_TARGET_GLOBAL_INT
(through the plan's origin), MANUAL_CONTROL (neutral sticks only: CoralGuide never flies by
sticks), DO_CHANGE_SPEED (within the limit); RC overrides, attitude targets and body/offset frames,
which CoralGuide never sends, are refused outright. Refusals are counted per reason and reported:
the first at once, then at most one summary per ``report_period_s``. ``trigger()`` becomes a
failsafe (the executor holds) when a vehicle's targets have all been refused for ``hold_after_s``
of its time: it is then getting none.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint, geodetic_to_plan
from coralguide.planfile import PlanData
from hardware.frames import FrameMap
from hardware.setpoints import POS_IGNORE, VEL_IGNORE
from hardware.vehicle import VehicleAdapter
from mission.executor.failsafes import Action, Trigger
from mission.executor.vehicle_profile import Role

_NEUTRAL_STICKS = (0, 0, 500, 0)
_REFUSED_OUTRIGHT = {
    "RC_CHANNELS_OVERRIDE": "RC overrides (CoralGuide never sends them)",
    "SET_ATTITUDE_TARGET": "attitude targets (CoralGuide never sends them)",
    "SET_ACTUATOR_CONTROL_TARGET": "actuator targets (CoralGuide never sends them)",
}
_TARGET_TYPES = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT")


@dataclass(frozen=True)
class EnvelopeOptions:
    """How far a target may go: beyond the plan's bounds [m], above the plan's speed limit (a
    factor: the boat's guidance adds a correction to the plan's speed), from the vehicle [m]."""

    margin_m: float = 1.0
    speed_factor: float = 1.6
    max_lead_m: float = 6.0
    hold_after_s: float = 1.0  # vehicle seconds of nothing but refusals -> the envelope failsafe
    report_period_s: float = 1.0  # wall


@dataclass(frozen=True)
class SetpointEnvelope:
    """The envelope of one vehicle, plan frame (see the module docstring)."""

    vehicle: str
    north_m: tuple[float, float]
    east_m: tuple[float, float]
    depth_m: tuple[float, float] | None  # None: not judged (the surface role)
    max_speed_m_s: float
    max_lead_m: float

    @classmethod
    def of_plan(cls, plan: PlanData, vehicle: str, options: EnvelopeOptions = EnvelopeOptions(), *, role: Role) -> "SetpointEnvelope":
        """The envelope of ``vehicle`` in its ``role`` (the surface role's depth is not judged)."""
        b, m = plan.world.bounds, options.margin_m
        return cls(vehicle, (b.north_m[0] - m, b.north_m[1] + m), (b.east_m[0] - m, b.east_m[1] + m), role.depth_range_m(b.max_depth_m, m),
                   options.speed_factor * plan.limits[vehicle].max_speed_m_s, options.max_lead_m)

    def refusal(self, position_ned=None, velocity_ned=None, speed_m_s: float | None = None, estimate_ned=None) -> str | None:
        """Why this target must not be sent, or None. ``speed_m_s``: a signed speed (the boat's)."""
        if speed_m_s is not None:
            if not math.isfinite(speed_m_s):
                return "speed is not a number"
            if abs(speed_m_s) > self.max_speed_m_s + 1e-9:
                return f"speed {abs(speed_m_s):.2f} m/s above the limit {self.max_speed_m_s:.2f} m/s"
        if velocity_ned is not None:
            v = np.asarray(velocity_ned, dtype=float)
            if not np.all(np.isfinite(v)):
                return "velocity is not a number"
            speed = float(np.linalg.norm(v[:2] if self.depth_m is None else v))
            if speed > self.max_speed_m_s + 1e-9:
                return f"velocity {speed:.2f} m/s above the limit {self.max_speed_m_s:.2f} m/s"
        if position_ned is None:
            return None
        p = np.asarray(position_ned, dtype=float)
        if not np.all(np.isfinite(p)):
            return "position is not a number"
        n, e, d = (float(x) for x in p)
        if not (self.north_m[0] <= n <= self.north_m[1] and self.east_m[0] <= e <= self.east_m[1]):
            return f"position ({n:.1f}, {e:.1f}) outside the plan's bounds + margin"
        if self.depth_m is not None and not self.depth_m[0] <= d <= self.depth_m[1]:
            return f"depth {d:.1f} m outside the plan's bounds + margin ({self.depth_m[0]:.1f}..{self.depth_m[1]:.1f} m)"
        if estimate_ned is None:
            return "no position of the vehicle to judge the target by"
        est = np.asarray(estimate_ned, dtype=float)
        if not np.all(np.isfinite(est)):
            return "the vehicle's position is not a number"
        gap = p - est
        lead = float(np.linalg.norm(gap[:2] if self.depth_m is None else gap))
        if lead > self.max_lead_m + 1e-9:
            return f"target {lead:.1f} m from the vehicle (at most {self.max_lead_m:g} m)"
        return None


_KINDS = (("not a number", "non_finite"), ("bounds", "bounds"), ("out of range", "bounds"), ("above the limit", "speed"),
          ("from the vehicle", "lead"), ("no position", "no_position"), ("no frame map", "no_position"), ("frame", "frame"),
          ("sticks", "sticks"), ("never sends", "never_sent"))


def _kind(why: str) -> str:
    """The reason's kind, for the counts: bounds, speed, lead, non_finite, no_position, frame, sticks, never_sent."""
    return next((kind for words, kind in _KINDS if words in why), "other")


def _vehicle_position(adapter: VehicleAdapter) -> np.ndarray | None:
    position = adapter.state().position_plan_ned
    return None if position is None else np.asarray(position, dtype=float)


class SetpointGuard:
    """The envelope applied to one link's outgoing messages (a ``MavlinkLink`` send guard)."""

    def __init__(self, envelope: SetpointEnvelope, *, frame_map: Callable[[], FrameMap | None], plan_origin: GeoPoint,
                 estimate: Callable[[], np.ndarray | None], clock_s: Callable[[], float | None],
                 report: Callable[[str, dict], None] | None = None, options: EnvelopeOptions = EnvelopeOptions(),
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.envelope = envelope
        self.options = options
        self._frame_map = frame_map
        self._origin = plan_origin
        self._estimate = estimate
        self._clock_s = clock_s
        self._report = report
        self._wall = wall_clock
        self._lock = threading.Lock()
        self.refused: Counter[str] = Counter()  # by reason (the first words of it)
        self.accepted = 0
        self._unreported = 0
        self._next_report_wall = 0.0
        self._refusing_since_s: float | None = None
        self._fired = False

    @property
    def refusals(self) -> int:
        return sum(self.refused.values())

    def __call__(self, msg: mavlink2.MAVLink_message) -> str | None:
        msg_type = msg.get_type()
        if msg_type in _REFUSED_OUTRIGHT:
            return self._refuse(_REFUSED_OUTRIGHT[msg_type], msg_type, target=False)
        if msg_type == "MANUAL_CONTROL":
            sticks = (msg.x, msg.y, msg.z, msg.r)
            return None if sticks == _NEUTRAL_STICKS else self._refuse(f"sticks {sticks} (only neutral ones are sent)", msg_type, target=False)
        if msg_type == "COMMAND_LONG" and msg.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            why = self.envelope.refusal(speed_m_s=float(msg.param2))
            return None if why is None else self._refuse(why, msg_type, target=False)
        if msg_type not in _TARGET_TYPES:
            return None
        why = self._judge_target(msg, msg_type)
        if why is not None:
            return self._refuse(why, msg_type, target=True)
        with self._lock:
            self.accepted += 1
            self._refusing_since_s = None
            self._fired = False
        return None

    def _judge_target(self, msg: mavlink2.MAVLink_message, msg_type: str) -> str | None:
        mask = int(msg.type_mask)
        uses_position = (mask & POS_IGNORE) != POS_IGNORE
        uses_velocity = (mask & VEL_IGNORE) != VEL_IGNORE
        velocity = np.array([msg.vx, msg.vy, msg.vz], dtype=float) if uses_velocity else None
        position = None
        if uses_position:
            if msg_type == "SET_POSITION_TARGET_LOCAL_NED":
                if msg.coordinate_frame != mavlink2.MAV_FRAME_LOCAL_NED:
                    return f"frame {msg.coordinate_frame} (CoralGuide sends MAV_FRAME_LOCAL_NED only)"
                frame_map = self._frame_map()
                if frame_map is None:
                    return "no frame map of the vehicle yet"
                position = frame_map.to_plan([msg.x, msg.y, msg.z])
            else:
                if msg.coordinate_frame not in (mavlink2.MAV_FRAME_GLOBAL_INT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
                    return f"frame {msg.coordinate_frame} (CoralGuide sends global targets in GLOBAL_INT frames only)"
                if not (abs(msg.lat_int) <= 90 * 10**7 and abs(msg.lon_int) <= 180 * 10**7 and math.isfinite(msg.alt)):
                    return "latitude or longitude out of range"
                position = geodetic_to_plan(GeoPoint(msg.lat_int * 1e-7, msg.lon_int * 1e-7, float(msg.alt)), self._origin)
                if msg.coordinate_frame == mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
                    position[2] = -float(msg.alt)  # above home, which is at the surface
        elif msg_type == "SET_POSITION_TARGET_LOCAL_NED" and msg.coordinate_frame != mavlink2.MAV_FRAME_LOCAL_NED:
            return f"frame {msg.coordinate_frame} (CoralGuide sends MAV_FRAME_LOCAL_NED only)"
        speed = None
        if uses_velocity and self.envelope.depth_m is None and not uses_position:
            speed, velocity = float(math.hypot(msg.vx, msg.vy)), np.array([msg.vx, msg.vy, 0.0], dtype=float)
        estimate = self._estimate() if position is not None else None
        return self.envelope.refusal(position, velocity, speed, estimate)

    def _refuse(self, why: str, msg_type: str, *, target: bool) -> str:
        now_s = self._clock_s()
        with self._lock:
            self.refused[_kind(why)] += 1
            self._unreported += 1
            if target and self._refusing_since_s is None:
                self._refusing_since_s = now_s
            wall = self._wall()
            due = wall >= self._next_report_wall
            if due:
                self._next_report_wall = wall + self.options.report_period_s
                count, self._unreported = self._unreported, 0
        if due and self._report is not None:
            self._report(f"{self.envelope.vehicle}: {msg_type} refused by the setpoint envelope: {why}"
                         + (f" ({count} refused since the last report)" if count > 1 else ""),
                         {"reason": why, "message": msg_type, "refused": count, "refused_total": self.refusals})
        return why

    def trigger(self) -> Trigger | None:
        """The envelope failsafe, once per run of refusals lasting ``hold_after_s`` of vehicle time."""
        now_s = self._clock_s()
        with self._lock:
            since = self._refusing_since_s
            if self._fired or since is None or now_s is None or now_s - since < self.options.hold_after_s:
                return None
            self._fired = True
        v = self.envelope.vehicle
        return Trigger("envelope", v, f"every target for {v} refused by the setpoint envelope for {now_s - since:.1f} s", Action.HOLD)


class EnvelopeGuards:
    """One ``SetpointGuard`` per vehicle, installed on their links."""

    def __init__(self, guards: Mapping[str, SetpointGuard]) -> None:
        self.guards = dict(guards)

    @classmethod
    def install(cls, adapters: Mapping[str, VehicleAdapter], plan: PlanData, options: EnvelopeOptions = EnvelopeOptions(), *,
                roles: Mapping[str, Role], report: Callable[[str, str, dict], None] | None = None) -> "EnvelopeGuards":
        """Guard every adapter's link with the plan's envelope for the vehicle's role (``roles``);
        ``report(vehicle, text, data)`` on refusals."""
        guards = {}
        for vehicle, adapter in adapters.items():
            guard = SetpointGuard(
                SetpointEnvelope.of_plan(plan, vehicle, options, role=roles[vehicle]), frame_map=lambda a=adapter: a.frame_map, plan_origin=plan.origin,
                estimate=lambda a=adapter: _vehicle_position(a), clock_s=lambda a=adapter: a.link.clock.last_vehicle_s,
                report=(lambda text, data, v=vehicle: report(v, text, data)) if report is not None else None, options=options,
                wall_clock=adapter.link.wall_clock,
            )
            adapter.link.add_send_guard(guard)
            guards[vehicle] = guard
        return cls(guards)

    def trigger(self) -> Trigger | None:
        for guard in self.guards.values():
            found = guard.trigger()
            if found is not None:
                return found
        return None

    def counts(self) -> dict[str, dict[str, int]]:
        """Refusals per vehicle and reason (and ``accepted``)."""
        return {v: {**g.refused, "accepted": g.accepted} for v, g in self.guards.items()}
