"""One guidance interface over the three ways a vehicle is flown along the plan.

The executor holds one ``VehicleGuidance`` per vehicle, chosen once from its adapter and role
(``guidance_for``), and never asks which vehicle it is talking to: each guidance carries its
vehicle's ``profile`` (``mission.executor.vehicle_profile``: its role and its firmware's ways,
for the phases beyond streaming the plan).

- ``RovGuidance``: a BlueROV2 below (ArduSub): the plan as it is, one moving GUIDED target
  (position, velocity feed-forward times the clock's rate, yaw): ``mission.executor.guidance.rov_setpoint``.
- ``BoatGuidance`` through ``BoatGuidancePath``: a BlueBoat (ArduRover): heading and speed with
  position feedback, or streamed positions (``mission.executor.guidance``).
- ``SurfaceRovGuidance``: a BlueROV2 flying the surface role (ArduSub held at the surface), as
  in the seed paper's tank trials: the plan's horizontal position and velocity as a GUIDED
  position + velocity target at ``surface_depth_m`` (a few centimetres down, where its hull
  floats; the plan's surface is down 0) with no vertical velocity, and the yaw along its
  path (the plan's heading for the surface vehicle is its nonholonomic path's), so that it
  moves as a boat does rather than crabbing sideways.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.setpoints import Setpoint
from hardware.vehicle import VehicleAdapter
from mission.events import Kinematics
from mission.executor.guidance import BoatGuidance, BoatGuidanceOptions, rov_setpoint, stationary_setpoint
from mission.executor.plan_track import PlanPoint
from mission.executor.vehicle_profile import Role, RoverProfile, SubProfile, VehicleProfile


class VehicleGuidance(Protocol):
    """How one vehicle is sent the plan at plan time t."""

    profile: VehicleProfile  # the vehicle's role and firmware, for the executor's other phases

    def reset(self) -> None:
        """Forget what the last flying phase built up (integrators, chosen headings)."""

    def lead_plan_s(self, rate: float) -> float:
        """How far ahead (plan seconds, at the clock's ``rate``) the ``lead_point`` of ``send`` should be."""

    def send(self, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float,
             lead_point: PlanPoint | None = None) -> Kinematics:
        """Send the vehicle its target for ``point`` (``dt_s`` vehicle seconds since the last);
        the target sent, in the plan frame (for the snapshots)."""


class RovGuidance:
    """A BlueROV2 below: the plan's moving target as it is."""

    def __init__(self, adapter: ArduSubAdapter) -> None:
        self.adapter = adapter
        self.profile = SubProfile(adapter, Role(surface=False))

    def reset(self) -> None:
        pass

    def lead_plan_s(self, rate: float) -> float:
        return 0.0

    def send(self, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float,
             lead_point: PlanPoint | None = None) -> Kinematics:
        setpoint = rov_setpoint(point, rate)
        self.adapter.send_setpoint(setpoint)
        return Kinematics(setpoint.position_plan_ned, setpoint.velocity_plan_ned, setpoint.yaw_rad)


class BoatGuidancePath:
    """A BlueBoat: ``mission.executor.guidance.BoatGuidance``'s command, sent as heading and speed or as a position."""

    def __init__(self, adapter: ArduRoverAdapter, options: BoatGuidanceOptions = BoatGuidanceOptions()) -> None:
        self.adapter = adapter
        self.guidance = BoatGuidance(options)
        self.profile = RoverProfile(adapter)

    def reset(self) -> None:
        self.guidance.reset()

    def lead_plan_s(self, rate: float) -> float:
        return self.guidance.lead_plan_s(rate)

    def send(self, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float,
             lead_point: PlanPoint | None = None) -> Kinematics:
        command = self.guidance.command(point, rate, estimate, dt_s, lead_point=lead_point)
        if command.position_ned is not None:
            self.adapter.send_setpoint(stationary_setpoint(command.position_ned, None))
            return Kinematics(command.position_ned, command.velocity_ned, None)
        self.adapter.send_heading_speed(command.heading_rad, command.speed_m_s)
        return Kinematics(point.position_ned, command.velocity_ned, command.heading_rad)


@dataclass(frozen=True)
class SurfaceRovOptions:
    """``surface_depth_m``: the depth [m, positive down] a BlueROV2 in the surface role is held
    at: a few centimetres, where its hull floats awash, so that its depth controller keeps
    working (a target above the water would only wind it up)."""

    surface_depth_m: float = 0.05


class SurfaceRovGuidance:
    """A BlueROV2 in the surface role (see the module docstring)."""

    def __init__(self, adapter: ArduSubAdapter, options: SurfaceRovOptions = SurfaceRovOptions()) -> None:
        self.adapter = adapter
        self.options = options
        self.profile = SubProfile(adapter, Role(surface=True))

    def reset(self) -> None:
        pass

    def lead_plan_s(self, rate: float) -> float:
        return 0.0

    def setpoint(self, point: PlanPoint, rate: float) -> Setpoint:
        """The target for ``point``: plan north/east at the surface depth, horizontal velocity
        times the clock's rate, the plan's heading."""
        position = np.array([point.position_ned[0], point.position_ned[1], self.options.surface_depth_m], dtype=float)
        velocity = np.array([point.velocity_ned[0] * rate, point.velocity_ned[1] * rate, 0.0], dtype=float)
        return Setpoint(position, velocity, point.yaw_rad)

    def send(self, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float,
             lead_point: PlanPoint | None = None) -> Kinematics:
        setpoint = self.setpoint(point, rate)
        self.adapter.send_setpoint(setpoint)
        return Kinematics(setpoint.position_plan_ned, setpoint.velocity_plan_ned, setpoint.yaw_rad)


def guidance_for(adapter: VehicleAdapter, *, surface: bool, boat: BoatGuidanceOptions = BoatGuidanceOptions(),
                 surface_rov: SurfaceRovOptions = SurfaceRovOptions()) -> VehicleGuidance:
    """The guidance for ``adapter`` in its role (``surface``: the ASV's)."""
    if isinstance(adapter, ArduRoverAdapter):
        if not surface:
            raise TypeError(f"{adapter.name}: an ArduRover boat cannot fly the underwater role")
        return BoatGuidancePath(adapter, boat)
    if isinstance(adapter, ArduSubAdapter):
        return SurfaceRovGuidance(adapter, surface_rov) if surface else RovGuidance(adapter)
    raise TypeError(f"{adapter.name}: no guidance for a {type(adapter).__name__}; "
                    "the surface role takes an ArduRoverAdapter or an ArduSubAdapter, the underwater role an ArduSubAdapter")
