"""What the executor's phases need to know of one vehicle beyond its guidance: its role and its firmware.

Each ``VehicleGuidance`` (``mission.executor.vehicle_guidance``, chosen once per vehicle by
``guidance_for``) carries its vehicle's ``profile``, so that no phase asks which vehicle or which
firmware it is talking to:

- ``Role``: the surface role (a BlueBoat, or a BlueROV2 held at the surface) or the one below.
  The surface vehicle's depth is the surface's, not the plan's to judge, and it turns onto its
  approach leg as a boat does; the vehicle below keeps its plan yaw and is judged in three axes.
- ``SubProfile`` (ArduSub: the ROV, and a BlueROV2 in the surface role) and ``RoverProfile``
  (ArduRover: the BlueBoat): the pilot input, the EKF origin and its registration, the home and
  the GPS fix, the parameter rules, surfacing at a failsafe, and what the vehicle's own failsafes
  do once CoralGuide releases it or goes silent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Protocol

import numpy as np

from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import PILOT_INPUT_PERIOD_S, ArduSubAdapter
from hardware.param_checks import ParamRule, ardurover_rules, ardusub_rules
from hardware.vehicle import ActionResult, VehicleAdapter
from mission.executor.radio import rover_gcs_loss, sub_gcs_loss
from mission.executor.release import boat_after_release, rov_after_release, surface_rov_after_release


@dataclass(frozen=True)
class Role:
    """``surface``: the vehicle flies the surface role (its plan depth is the surface's)."""

    surface: bool

    def flattened(self, ned) -> np.ndarray:
        """``ned`` (a position or difference, or an (n, 3) array of them; plan NED [m]) as this
        role is judged: the surface role's down set to 0, the one below's as it is (a copy)."""
        out = np.array(ned, dtype=float)
        if self.surface:
            out[..., 2] = 0.0
        return out

    def approach_yaw_rad(self, leg_heading_rad: float, end_yaw_rad: float) -> float:
        """The yaw [rad] to fly a straight approach leg with: the surface vehicle turns onto its
        leg (a boat does not crab), the one below keeps the yaw the plan wants at the leg's end."""
        return leg_heading_rad if self.surface else end_yaw_rad

    def depth_range_m(self, max_depth_m: float, margin_m: float) -> tuple[float, float] | None:
        """The depths [m, positive down] a position target may ask for: from ``-margin_m`` to
        ``max_depth_m + margin_m``; None for the surface role (its depth is not judged)."""
        return None if self.surface else (-margin_m, max_depth_m + margin_m)


class VehicleProfile(Protocol):
    """One vehicle's role and its firmware's ways, for the executor's phases."""

    adapter: VehicleAdapter
    role: Role
    needs_origin: bool  # its position is its EKF's local frame: the origin is checked (set if missing), the frame registered
    waits_for_home: bool  # GUIDED is refused until the vehicle has a home
    has_gps: bool  # its position comes from a GPS: the fix is checked before the mission

    def start_pilot_input(self) -> None:
        """Start what keeps the vehicle's pilot-input failsafe quiet (nothing where it has none)."""

    def param_rules(self, *, gcs_system_id: int, plan_speed_m_s: float) -> list[ParamRule]:
        """The parameters this vehicle must have for a mission at ``plan_speed_m_s`` [m/s]."""

    def hold(self, *, surfacing: bool) -> ActionResult:
        """Into its hold mode, or up to the surface when ``surfacing`` and it can dive."""

    def after_release(self, params: Mapping[str, float]) -> str:
        """What the vehicle does once CoralGuide has released it in its hold mode, from its ``params``."""

    def gcs_loss(self, params: Mapping[str, float]) -> str:
        """What the vehicle's own GCS failsafe does when CoralGuide goes silent, from its ``params``."""


class SubProfile:
    """ArduSub: the ROV below, or a BlueROV2 held at the surface (``role.surface``)."""

    needs_origin = True
    waits_for_home = False
    has_gps = False

    def __init__(self, adapter: ArduSubAdapter, role: Role) -> None:
        self.adapter = adapter
        self.role = role

    def start_pilot_input(self) -> None:
        self.adapter.start_pilot_input()

    def param_rules(self, *, gcs_system_id: int, plan_speed_m_s: float) -> list[ParamRule]:
        return ardusub_rules(gcs_system_id=gcs_system_id, pilot_input_period_s=PILOT_INPUT_PERIOD_S, plan_speed_m_s=plan_speed_m_s)

    def hold(self, *, surfacing: bool) -> ActionResult:
        return self.adapter.surface() if surfacing else self.adapter.hold()

    def after_release(self, params: Mapping[str, float]) -> str:
        mode = self.adapter.state().mode_name or "its hold mode"
        return surface_rov_after_release(params, mode) if self.role.surface else rov_after_release(params, mode)

    def gcs_loss(self, params: Mapping[str, float]) -> str:
        return sub_gcs_loss(params)


class RoverProfile:
    """ArduRover: the BlueBoat, always in the surface role."""

    needs_origin = False
    waits_for_home = True  # ArduRover drops GUIDED again while "AHRS: waiting for home"
    has_gps = True

    def __init__(self, adapter: ArduRoverAdapter) -> None:
        self.adapter = adapter
        self.role = Role(surface=True)

    def start_pilot_input(self) -> None:
        pass

    def param_rules(self, *, gcs_system_id: int, plan_speed_m_s: float) -> list[ParamRule]:
        return ardurover_rules(gcs_system_id=gcs_system_id, plan_speed_m_s=plan_speed_m_s)

    def hold(self, *, surfacing: bool) -> ActionResult:
        return self.adapter.hold()

    def after_release(self, params: Mapping[str, float]) -> str:
        return boat_after_release(params, self.adapter.hold_mode)

    def gcs_loss(self, params: Mapping[str, float]) -> str:
        return rover_gcs_loss(params)
