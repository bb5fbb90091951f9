"""Modes, pilot input and the ``Demand`` handed to the vehicle's controller each step.

``GuidanceMixin`` changes mode as ``Sub::set_mode`` / ``Rover::set_mode`` do (refusal
texts from the firmware's ``_mode_refusal``, an immediate HEARTBEAT on success), takes
MANUAL_CONTROL and RC overrides from the GCS system id only, and turns mode, GUIDED
target, mission target and sticks into the ``Demand`` of this step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.interface import ControlKind, Demand
from sitl.mavlink.channel import Channel
from sitl.mavlink.commands import ACCEPTED, DENIED, FAILED
from sitl.mavlink.failsafes import SEVERITY_WARNING
from sitl.mavlink.modes import CUSTOM_MODE_ENABLED, ModeSpec
from sitl.mavlink.targets import Pose


class GuidanceMixin:
    """Mode and demand handling of ``SimAutopilot`` (see the module docstring)."""

    def _on_set_mode(self, channel: Channel, msg: Any) -> None:
        result = self._set_mode_common(int(msg.base_mode), int(msg.custom_mode))
        self._ack(channel, mavlink2.MAVLINK_MSG_ID_SET_MODE, result, (msg.get_srcSystem(), msg.get_srcComponent()))

    def _set_mode_common(self, base_mode: int, custom_mode: int) -> int:
        """GCS_MAVLINK::_set_mode_common: custom modes only; the safety-switch form is accepted and ignored."""
        if base_mode & CUSTOM_MODE_ENABLED:
            return ACCEPTED if self._set_mode(custom_mode) else FAILED
        if base_mode == 128 and custom_mode in (0, 1):
            return ACCEPTED  # MAV_MODE_FLAG_DECODE_POSITION_SAFETY: no safety switch on these vehicles
        return DENIED

    def _set_mode(self, number: int) -> bool:
        """Change mode as the firmware does (texts on refusal, an immediate HEARTBEAT on success)."""
        if number == self._mode:
            return True
        spec = self.MODES.get(number)
        if spec is None:
            self.send_text(SEVERITY_WARNING, f"No such mode {number & 0xFF}")
            return False
        refusal = self._mode_refusal(spec)
        if refusal is not None:
            for severity, text in refusal:
                self.send_text(severity, text)
            return False
        self._mode = number
        self._guided = None
        self._speed_override_m_s = None
        self._hold_ned = np.asarray(self._state.position_ned, dtype=float).copy()
        self._on_mode_entered(spec)
        self._broadcast(self._heartbeat())
        return True

    def _in_auto(self) -> bool:
        return False

    def _on_manual_control(self, _channel: Channel, msg: Any) -> None:
        if msg.get_srcSystem() != self._gcs_sysid() or msg.target != self._sysid:
            return  # only accept control from our GCS, aimed at us
        self._gcs_last_seen_s = self._now  # a MANUAL_CONTROL counts as a GCS heartbeat
        self._manual_time_s = self._now
        self._handle_manual_control(msg)

    def _on_rc_override(self, _channel: Channel, msg: Any) -> None:
        if msg.get_srcSystem() != self._gcs_sysid():
            return
        self._manual_time_s = self._now
        self._handle_rc_override(msg)

    def _pose(self) -> Pose:
        return Pose(np.asarray(self._state.position_ned, dtype=float), float(self._state.attitude_rpy_rad[2]))

    def _mode_demand(self, spec: ModeSpec) -> Demand:
        """Demand of the current mode when armed and no GUIDED target applies."""
        return Demand(kind=spec.kind, armed=True, manual=self._manual, speed_limit_m_s=self._speed_limit_m_s())

    def _current_kind(self) -> ControlKind:
        return self._last_demand.kind

    def _target_position_ned(self) -> np.ndarray | None:
        """The destination POSITION_TARGET_GLOBAL_INT reports (WP-style targets only, as ArduSub does)."""
        demand = self._last_demand
        return demand.target_position_ned if demand.kind is ControlKind.POSITION else None

    def _demand(self) -> Demand:
        demand = self._compute_demand()
        self._last_demand = demand
        return demand

    def _compute_demand(self) -> Demand:
        if not self._armed:
            return Demand(kind=ControlKind.IDLE, armed=False)
        spec = self.MODES[self._mode]
        speed = self._speed_limit_m_s()
        if self._in_auto():
            target = self._mission_run.target_ned
            if target is None:
                return Demand(kind=ControlKind.HOLD_POSITION, armed=True, speed_limit_m_s=speed)
            return Demand(kind=ControlKind.POSITION, armed=True, target_position_ned=target.copy(), speed_limit_m_s=speed)
        if self._guided is not None:
            g = self._guided
            return Demand(
                kind=g.kind, armed=True,
                target_position_ned=None if g.position_ned is None else np.asarray(g.position_ned, dtype=float).copy(),
                target_velocity_ned=None if g.velocity_ned is None else np.asarray(g.velocity_ned, dtype=float).copy(),
                target_yaw_rad=g.yaw_rad, target_yaw_rate_rad_s=g.yaw_rate_rad_s,
                manual=self._manual, speed_limit_m_s=speed, target_seq=self._target_seq,
            )  # fmt: skip
        return self._mode_demand(spec)

