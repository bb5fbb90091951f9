"""The BlueROV2's firmware, ArduSub: its modes, targets, hold, and the pilot-input stream.

ArduSub takes SET_POSITION_TARGET_LOCAL_NED in GUIDED with position + velocity (+ yaw)
as a moving target (reference §1.3); this adapter sends the plan frame's setpoints
through the ROV's ``FrameMap`` into its EKF frame. Without a pilot ArduSub disarms
``FS_PILOT_TIMEOUT`` (3 s) after the last MANUAL_CONTROL from the GCS system id (real
hardware; SITL compiles that failsafe out): ``start_pilot_input`` streams neutral sticks
(x 0, y 0, z 500, r 0) on the link at 4 Hz of vehicle time. Hold is POSHOLD while the EKF
has a position, else ALT_HOLD (depth hold).
"""

from __future__ import annotations

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.setpoints import Setpoint, local_ned_target
from hardware.telemetry import VehicleState
from hardware.vehicle import ActionResult, VehicleAdapter

PILOT_INPUT_PERIOD_S = 0.25  # vehicle seconds; well inside FS_PILOT_TIMEOUT (0.1-3 s, default 3)
NEUTRAL_STICKS = (0, 0, 500, 0)  # x forward, y lateral, z throttle (500 = neutral), r yaw


class ArduSubAdapter(VehicleAdapter):
    """A BlueROV2 (or any ArduSub vehicle)."""

    firmware = "ArduSub"
    expected_mav_types = frozenset({mavlink2.MAV_TYPE_SUBMARINE})
    mode_names = {**mavutil.mode_mapping_sub, 20: "MOTOR_DETECT", 21: "SURFTRAK"}
    position_source = "local"

    def firmware_rates_hz(self) -> dict[int, float]:
        return {mavlink2.MAVLINK_MSG_ID_DISTANCE_SENSOR: 2.0, mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2: 2.0}

    def check_type(self, state: VehicleState) -> str | None:
        if state.mav_type in self.expected_mav_types:
            return None
        return f"{self.name}: HEARTBEAT type {state.mav_type} is not an ArduSub submarine (MAV_TYPE_SUBMARINE = 12); is this the ROV's link?"

    def start_pilot_input(self, period_s: float = PILOT_INPUT_PERIOD_S) -> None:
        """Stream neutral MANUAL_CONTROL from the GCS id, so the pilot-input failsafe stays quiet."""
        self.link.remove_periodic("pilot_input")
        self.link.add_periodic("pilot_input", period_s, self._neutral_sticks)

    def _neutral_sticks(self) -> mavlink2.MAVLink_message | None:
        target = self.link.system_id
        if target is None:
            return None
        return mavlink2.MAVLink_manual_control_message(target, *NEUTRAL_STICKS, 0)

    def send_setpoint(self, setpoint: Setpoint) -> bool:
        frame_map, target = self.frame_map, self.link.system_id
        if frame_map is None or target is None or not setpoint.is_finite():
            return False
        return self.link.send(local_ned_target(setpoint, frame_map, target, self.vehicle_time_ms()))

    def hold(self) -> ActionResult:
        ekf = self.state().ekf
        mode = "POSHOLD" if ekf is not None and ekf.has_absolute_position else "ALT_HOLD"
        result = self.set_mode(mode)
        if not result.ok and mode == "POSHOLD":
            return self.set_mode("ALT_HOLD")
        return result

    def surface(self) -> ActionResult:
        """SURFACE mode: climb to the surface at the pilot climb rate."""
        return self.set_mode("SURFACE")
