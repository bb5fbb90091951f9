"""The BlueBoat's firmware, ArduRover with FRAME_CLASS 2 (boat): modes, targets, hold.

ArduRover in GUIDED takes a position target alone (velocity and yaw are then ignored)
or a velocity alone as heading + speed (reference §2.3). Its EKF origin is its first GPS
fix, wherever the boat was, so this adapter reads its position from GLOBAL_POSITION_INT
and commands it in SET_POSITION_TARGET_GLOBAL_INT, both through the plan's geodetic
origin: no EKF origin is assumed. Hold is HOLD (motors stop; a boat drifts) or, if asked,
LOITER (holds position within LOIT_RADIUS).
"""

from __future__ import annotations

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.frames import GeodeticLike
from hardware.link import MavlinkLink
from hardware.setpoints import Setpoint, global_int_target, heading_speed_target
from hardware.telemetry import VehicleState
from hardware.vehicle import ActionResult, VehicleAdapter


class ArduRoverAdapter(VehicleAdapter):
    """A BlueBoat (or any ArduRover boat)."""

    firmware = "ArduRover"
    expected_mav_types = frozenset({mavlink2.MAV_TYPE_SURFACE_BOAT})
    mode_names = dict(mavutil.mode_mapping_rover)
    position_source = "global"

    def __init__(self, link: MavlinkLink, *, plan_origin: GeodeticLike, name: str | None = None,
                 hold_mode: str = "LOITER", extra_rates_hz: dict[int, float] | None = None) -> None:
        super().__init__(link, plan_origin=plan_origin, name=name, extra_rates_hz=extra_rates_hz)
        if hold_mode not in ("HOLD", "LOITER"):
            raise ValueError("hold_mode must be HOLD (motors stop) or LOITER (keep station)")
        self.hold_mode = hold_mode

    def firmware_rates_hz(self) -> dict[int, float]:
        return {mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0}

    def check_type(self, state: VehicleState) -> str | None:
        if state.mav_type in self.expected_mav_types:
            return None
        if state.mav_type == mavlink2.MAV_TYPE_GROUND_ROVER:
            return f"{self.name}: ArduRover reports a ground rover, not a boat: set FRAME_CLASS to 2 (Boat) and reboot"
        return f"{self.name}: HEARTBEAT type {state.mav_type} is not an ArduRover boat (MAV_TYPE_SURFACE_BOAT = 11); is this the boat's link?"

    def send_setpoint(self, setpoint: Setpoint) -> bool:
        """The position (ArduRover ignores velocity and yaw beside a position)."""
        target = self.link.system_id
        if target is None or not setpoint.is_finite():
            return False
        position_only = Setpoint(np.asarray(setpoint.position_plan_ned, dtype=float))
        return self.link.send(global_int_target(position_only, self.plan_origin, target, self.vehicle_time_ms()))

    def send_heading_speed(self, heading_rad: float, speed_m_s: float) -> bool:
        """Steer to ``heading_rad`` (bow, 0 north, clockwise) at ``speed_m_s`` (negative: astern)."""
        target = self.link.system_id
        if target is None or not (np.isfinite(heading_rad) and np.isfinite(speed_m_s)):
            return False
        return self.link.send(heading_speed_target(heading_rad, speed_m_s, target, self.vehicle_time_ms()))

    def hold(self) -> ActionResult:
        return self.set_mode(self.hold_mode)
