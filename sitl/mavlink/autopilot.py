"""The MAVLink personality of a simulated ArduPilot vehicle: the firmware's command layer.

``SimAutopilot`` is the part ArduSub and ArduRover share (``GCS_Common.cpp``,
``AP_Arming.cpp``, ``GCS_Param.cpp``, the stream scheduler); ``ardusub.ArduSubAutopilot``
and ``ardurover.ArduRoverAutopilot`` add what each firmware does its own way. The
simulator loop calls ``update(now_s)`` once per step with the simulated time; that
polls the endpoints and handles every message, runs the failsafes, hands the vehicle
its ``Demand`` and sends the telemetry that is due. Nothing here reads a clock.

This module keeps the state, the main loop, the message dispatch and the firmware
hooks; each of the firmware's seams is its own module, mixed in: ``commands``
(COMMAND_LONG/INT), ``arming``, ``guidance`` (modes, pilot input, the demand),
``mission_link``, ``param_link`` (parameters, stream rates), ``telemetry_builder``,
``failsafe_actions`` (carrying out failsafes, the battery monitor) and ``link_services``
(signing, TIMESYNC, FTP). Start-up is ``boot``, the estimate's error ``estimator``.

Bad input never raises out of ``update``: malformed bytes are dropped by the
endpoint, unknown messages are ignored, and a handler that fails on a weird message
is counted in ``handler_errors`` (tests assert it stays 0) and skipped.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint
from sitl.interface import Demand, SensorFrame, SimEvent, SimVehicle, Truth
from sitl.mavlink import telemetry as tm
from sitl.mavlink.arming import STATUSTEXT_CHUNK, ArmingMixin
from sitl.mavlink.boot import BootSequence
from sitl.mavlink.channel import AUTOPILOT_COMPONENT_ID, Channel
from sitl.mavlink.commands import Command, CommandMixin
from sitl.mavlink.endpoint import MavlinkEndpoint
from sitl.mavlink.estimator import Estimator, PerfectEstimate
from sitl.mavlink.failsafe_actions import FailsafeMixin
from sitl.mavlink.failsafes import SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING, BatteryFailsafe
from sitl.mavlink.frames import SimFrame, valid_lat_lon
from sitl.mavlink.guidance import GuidanceMixin
from sitl.mavlink.link_services import LinkServicesMixin
from sitl.mavlink.mission_link import MissionMixin
from sitl.mavlink.mission_run import MissionRun
from sitl.mavlink.mission_service import MissionService
from sitl.mavlink.modes import ModeSpec
from sitl.mavlink.navigation import AidingMonitor, Navigation
from sitl.mavlink.options import AutopilotOptions
from sitl.mavlink.packing import Outgoing
from sitl.mavlink.param_defaults import MAX_CHANNELS
from sitl.mavlink.param_link import LinkPacing, ParamLinkMixin
from sitl.mavlink.param_service import ParamService
from sitl.mavlink.params import ParamSpec, ParamStore
from sitl.mavlink.targets import GuidedTarget
from sitl.mavlink.telemetry_builder import DEFAULT_INTERVALS_S, MSG_GPS_GLOBAL_ORIGIN, TelemetryMixin

log = logging.getLogger(__name__)

__all__ = ["AutopilotOptions", "Command", "SimAutopilot"]


def _as_origin(origin: GeoPoint | tuple[float, float, float] | Sequence[float]) -> GeoPoint:
    if isinstance(origin, GeoPoint):
        return origin
    lat, lon, alt = (float(v) for v in origin)
    if not valid_lat_lon(lat, lon) or not math.isfinite(alt):
        raise ValueError(f"origin {origin!r} is not a valid (lat_deg, lon_deg, alt_m)")
    return GeoPoint(lat, lon, alt)


class SimAutopilot(
    CommandMixin, ArmingMixin, GuidanceMixin, MissionMixin, ParamLinkMixin, TelemetryMixin, FailsafeMixin,
    LinkServicesMixin, ABC,
):
    """Common personality of a simulated ArduPilot vehicle.

    Construct one per vehicle with the vehicle it drives, its endpoints (one MAVLink
    channel each, index = position in the list, so ``SR<index>_*`` set its rates), its
    system id, the geodetic origin of the simulator frame and optional parameter
    overrides (names as in ``param_defaults``; unknown names raise ValueError).
    """

    FIRMWARE_NAME = "ArduPilot"
    VERSION: tuple[int, int, int] = (4, 5, 7)
    GIT_HASH = b"c0ra1sim"
    MODES: dict[int, ModeSpec] = {}
    BOOT_MODE = 0
    TELEMETRY_IDS: tuple[int, ...] = ()
    # MISSION_FLOAT, PARAM_FLOAT, MISSION_INT, COMMAND_INT, SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, MAVLINK2
    CAPABILITIES = 1 | 2 | 4 | 8 | 128 | 256 | 8192
    BATTERY_FS_PRIORITIES: tuple[int, ...] = ()  # BATT_FS_*_ACT values, most urgent first

    def __init__(
        self,
        vehicle: SimVehicle,
        endpoints: Sequence[MavlinkEndpoint],
        *,
        system_id: int = 1,
        origin: GeoPoint | tuple[float, float, float],
        params: Mapping[str, float] | None = None,
        options: AutopilotOptions | None = None,
        boot_time_s: float = 0.0,
        estimator: Estimator | None = None,
    ) -> None:
        if not 1 <= int(system_id) <= 255:
            raise ValueError(f"system_id {system_id} is outside 1..255")
        self.vehicle = vehicle
        self.options = options or AutopilotOptions()
        self.estimator: Estimator = estimator or PerfectEstimate()
        self.params = ParamStore(self._param_specs(int(system_id)))
        for name, value in (params or {}).items():
            if name not in self.params:
                raise ValueError(f"unknown parameter {name!r} for {self.FIRMWARE_NAME}")
            if not self.params.set(name, float(value)):
                raise ValueError(f"parameter {name}={value!r} cannot be stored")
        self._sim_frame = SimFrame(_as_origin(origin))
        self._param_service = ParamService(self.params, self._on_param_changed)
        self.mission = MissionService()
        self._mission_channel: Channel | None = None
        if len(endpoints) > MAX_CHANNELS:
            raise ValueError(f"at most {MAX_CHANNELS} endpoints (SR0..SR{MAX_CHANNELS - 1}_* rates)")
        self._channels: list[Channel] = []
        self._links: list[LinkPacing] = []
        for index, endpoint in enumerate(endpoints):
            sysid = self.params.get_int("SYSID_THISMAV") & 0xFF
            self._channels.append(Channel(endpoint, index, sysid, self._rate_getter(index), DEFAULT_INTERVALS_S))
            self._links.append(LinkPacing())
        self.handler_errors = 0
        self.events: list[SimEvent] = []
        self._leak = False  # the leak detector (fault injection); survives a reboot, as water does
        self._ekf_fault = False
        self._handlers: dict[int, Callable[[Channel, Any], None]] = self._message_handlers()
        self._shared_values = {}
        self._boot(float(boot_time_s))

    # ------------------------------------------------------------------ public API

    @property
    def system_id(self) -> int:
        """The MAVLink system id this vehicle sends as (SYSID_THISMAV as of the last boot)."""
        return self._sysid

    @property
    def mode(self) -> int:
        """Current custom_mode number."""
        return self._mode

    @property
    def mode_name(self) -> str:
        """Current mode name as pymavlink's table spells it."""
        return self.MODES[self._mode].name

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def ekf_origin(self) -> GeoPoint | None:
        """The EKF origin (None until set)."""
        return self.nav.origin

    @property
    def home(self) -> GeoPoint | None:
        return self.nav.home

    @property
    def channels(self) -> list[Channel]:
        return list(self._channels)

    def update(self, now_s: float) -> None:
        """One simulator step at simulated time ``now_s``: receive, failsafes, demand, telemetry."""
        now_s = float(now_s)
        if not math.isfinite(now_s):
            raise ValueError("now_s must be finite")
        dt_s = max(0.0, now_s - self._now) if self._now is not None else 0.0
        self._now = now_s
        self._sensors = self._sensor_view(self.vehicle.sensors())
        self._observe()
        self._consumed_mah += max(0.0, float(self._sensors.battery_current_a)) * dt_s / 3.6
        for channel in self._channels:
            for _peer, msg in channel.endpoint.receive():
                if not self._reboot_requested:  # after a reboot command the rest is lost, as on a real reboot
                    self._dispatch(channel, msg)
        if self._reboot_requested:
            self._reboot_requested = False
            self._boot(now_s)
            self._sensors = self._sensor_view(self.vehicle.sensors())
            self._observe()
        self._safe(self._update_boot)
        self._safe(self._update_navigation)
        self._safe(self._run_failsafes)
        self._safe(self._update_guidance)
        self._safe(self._update_mission)
        self._safe(self._prearm_display)
        self.vehicle.set_demand(self.estimator.to_physics(self._demand()))
        self._poll_mission()
        self._send_param_lists(dt_s)
        for channel in self._channels:
            channel.release_texts(now_s)
        self._send_due()
        for channel in self._channels:
            channel.flush()

    def report_event(self, event: SimEvent) -> None:
        """Report a world event (collision, tether snag...) as STATUSTEXT to every channel."""
        self.events.append(event)
        severity = SEVERITY_CRITICAL if event.kind in ("collision", "seabed", "tether_snag") else SEVERITY_WARNING
        self.send_text(severity, event.text)

    def send_text(self, severity: int, text: str) -> None:
        """STATUSTEXT to every channel; texts over 50 characters go in chunks, as ArduPilot does."""
        encoded = text.encode("ascii", errors="replace").decode("ascii")
        if len(encoded) <= STATUSTEXT_CHUNK:
            self._broadcast_text(tm.statustext(severity, encoded))
            return
        self._text_id = self._text_id % 65535 + 1
        chunks = [encoded[i : i + STATUSTEXT_CHUNK] for i in range(0, len(encoded), STATUSTEXT_CHUNK)]
        for seq, chunk in enumerate(chunks):
            self._broadcast_text(tm.statustext(severity, chunk, message_id=self._text_id, chunk_seq=seq))

    def set_leak(self, wet: bool) -> None:
        """The leak detector reads wet (True) or dry; the firmware's leak failsafe acts on it."""
        self._leak = bool(wet)

    def set_ekf_variance_fault(self, on: bool) -> None:
        """Force the EKF's compass and velocity test ratios high (a magnetic anomaly, a bad IMU)."""
        self._ekf_fault = bool(on)

    def close(self) -> None:
        """Send what is queued, then close every endpoint."""
        for channel in self._channels:
            channel.flush()
            channel.endpoint.close()

    # ------------------------------------------------------------------ firmware hooks

    @abstractmethod
    def _param_specs(self, system_id: int) -> list[ParamSpec]:
        """The firmware's parameter table."""

    @abstractmethod
    def mav_type(self) -> int:
        """HEARTBEAT.type."""

    @abstractmethod
    def base_mode(self) -> int:
        """HEARTBEAT.base_mode."""

    @abstractmethod
    def system_status(self) -> int:
        """HEARTBEAT.system_status (MAV_STATE)."""

    @abstractmethod
    def _aiding_start_delay_s(self) -> float:
        """How long the horizontal source must be good before the EKF first uses it."""

    def _sensor_view(self, sensors: SensorFrame) -> SensorFrame:
        """The sensor readings as the firmware's drivers have them (e.g. no GPS fix yet)."""
        return sensors

    @abstractmethod
    def _update_navigation(self) -> None:
        """Advance the EKF bookkeeping (origin, home, position ok) for this step."""

    @abstractmethod
    def _run_failsafes(self) -> None:
        """Check and act on the firmware's failsafes."""

    @abstractmethod
    def _mode_refusal(self, spec: ModeSpec) -> list[tuple[int, str]] | None:
        """Texts explaining why ``spec`` cannot be entered now, or None if it can."""

    @abstractmethod
    def _prearm_failures(self) -> list[tuple[int, str]]:
        """(ARMING_CHECK bit, reason) of every failing pre-arm check."""

    @abstractmethod
    def _handle_target_local(self, msg: Any) -> None: ...

    @abstractmethod
    def _handle_target_global(self, msg: Any) -> None: ...

    @abstractmethod
    def _handle_manual_control(self, msg: Any) -> None: ...

    @abstractmethod
    def _speed_limit_m_s(self) -> float | None:
        """Horizontal speed the controller may command (WPNAV_SPEED / WP_SPEED or a DO_CHANGE_SPEED)."""

    def _handle_rc_override(self, msg: Any) -> None:
        """RC_CHANNELS_OVERRIDE from the GCS (default: ignored)."""

    def _after_arm(self) -> bool:
        """Firmware steps after the motors are armed; False makes the ACK FAILED (vehicle stays armed)."""
        return True

    def _on_armed(self) -> None:
        """Called once the vehicle is armed."""

    def _on_disarmed(self) -> None:
        """Called once the vehicle is disarmed."""

    def _on_mode_entered(self, spec: ModeSpec) -> None:
        """Called after a successful mode change."""

    def _update_guidance(self) -> None:
        """Target timeouts and arrival checks."""

    def _firmware_command(self, cmd: Command) -> int | None:
        """Firmware-specific COMMAND_LONG/INT; None if not handled here."""
        return None

    def _arm_text(self) -> str:
        return "Arming motors"

    def _disarm_text(self) -> str:
        return "Disarming motors"

    def _alt_msl_m(self) -> float:
        """GLOBAL_POSITION_INT.alt / VFR_HUD.alt in metres AMSL."""
        origin = self.nav.origin
        return (origin.alt_m if origin else 0.0) - float(self._state.position_ned[2])

    def _relative_alt_m(self) -> float:
        home = self.nav.home
        return self._alt_msl_m() - (home.alt_m if home else (self.nav.origin.alt_m if self.nav.origin else 0.0))

    def _mission_reached_radius_m(self) -> float:
        return 2.0

    def _mission_done(self) -> None:
        """What the vehicle does once the last mission item is reached."""

    def _mission_allowed_to_run(self) -> bool:
        return self._armed


    # ------------------------------------------------------------------ state

    def _boot(self, now_s: float) -> None:
        """Power-on state (also after MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN); parameters and mission persist."""
        self._boot_s = now_s
        self._now: float | None = now_s
        self._sysid = self.params.get_int("SYSID_THISMAV") & 0xFF  # mavlink_system.sysid is a uint8
        for channel in self._channels:
            channel.set_system_id(self._sysid)
            channel.param_queue.clear()
        self._mode = self.BOOT_MODE
        self._armed = False
        self._home_locked = False  # a DO_SET_HOME locks home until reboot (AP_AHRS::set_home(loc, lock))
        self._boot_seq = BootSequence(self.options)
        self._battery_fs = BatteryFailsafe(self.BATTERY_FS_PRIORITIES)
        aiding = AidingMonitor(self._aiding_start_delay_s(), self.options.dead_reckon_s, self.options.reacquire_s)
        self.nav = Navigation(self._sim_frame, aligned=False, aiding=aiding)
        self._gcs_last_seen_s: float | None = None
        self._manual: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._manual_time_s: float | None = None
        self._guided: GuidedTarget | None = None
        self._target_seq = 0  # GUIDED targets received (see Demand.target_seq)
        self._guided_time_s = now_s
        self._speed_override_m_s: float | None = None
        self._hold_ned: np.ndarray | None = None
        self._mission_run = MissionRun()
        self._last_demand = Demand()
        self._consumed_mah = 0.0
        self._last_prearm_display_s = now_s
        self._reboot_requested = False
        self._text_id = 0
        self._mission_warnings_sent: set[str] = set()  # MissionItemProtocol's once-per-boot warnings
        self._true_state: Truth = self.vehicle.truth()
        self._state: Truth = self._true_state
        self._on_boot()
        self._sensors: SensorFrame = self._sensor_view(self.vehicle.sensors())

    def _on_boot(self) -> None:
        """Firmware-specific power-on state."""

    def _observe(self) -> None:
        """Take the physics' truth and what the estimator believes of it (``_state``)."""
        self._true_state = self.vehicle.truth()
        self.estimator.update(self._now or 0.0, self._true_state, self._sensors, self.nav.aiding.state)
        self._state = self.estimator.estimate(self._true_state)

    def _update_boot(self) -> None:
        """Announce the EKF's start-up stages and hand them to the navigation state."""
        for severity, text in self._boot_seq.update(self._uptime_s):
            self.send_text(severity, text)
        self.nav.started = self._boot_seq.ekf_started
        self.nav.aligned = self._boot_seq.aligned

    def _send_texts(self, texts: list[tuple[int, str]]) -> None:
        for severity, text in texts:
            self.send_text(severity, text)

    @property
    def time_boot_ms(self) -> int:
        return max(0, int(round(((self._now or 0.0) - self._boot_s) * 1000.0)))

    @property
    def _uptime_s(self) -> float:
        return (self._now or 0.0) - self._boot_s


    def _gcs_sysid(self) -> int:
        return self.params.get_int("SYSID_MYGCS")


    def _safe(self, step: Callable[[], None]) -> None:
        try:
            step()
        except Exception:  # noqa: BLE001 - a simulator bug must not stop the world loop
            self.handler_errors += 1
            log.exception("%s: %s failed", self.FIRMWARE_NAME, getattr(step, "__name__", step))

    # ------------------------------------------------------------------ sending

    def _broadcast(self, msg: mavlink2.MAVLink_message | Outgoing) -> None:
        for channel in self._channels:
            channel.send(msg)

    def _broadcast_text(self, msg: mavlink2.MAVLink_message | Outgoing) -> None:
        """STATUSTEXT to every channel, held for a channel that cannot send (GCS statustext queue)."""
        for channel in self._channels:
            channel.send_text(msg, self._now or 0.0)

    def _ack(self, channel: Channel, command: int, result: int, sender: tuple[int, int]) -> None:
        channel.send(mavlink2.MAVLink_command_ack_message(command, result, 0, 0, sender[0] & 0xFF, sender[1] & 0xFF))


    # ------------------------------------------------------------------ receiving

    def _message_handlers(self) -> dict[int, Callable[[Channel, Any], None]]:
        m = mavlink2
        return {
            m.MAVLINK_MSG_ID_HEARTBEAT: self._on_heartbeat,
            m.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode,
            m.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command,
            m.MAVLINK_MSG_ID_COMMAND_INT: self._on_command,
            m.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_param_request_list,
            m.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_param_request_read,
            m.MAVLINK_MSG_ID_PARAM_SET: self._on_param_set,
            m.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: self._on_request_data_stream,
            m.MAVLINK_MSG_ID_MANUAL_CONTROL: self._on_manual_control,
            m.MAVLINK_MSG_ID_RC_CHANNELS_OVERRIDE: self._on_rc_override,
            m.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: lambda _c, msg: self._handle_target_local(msg),
            m.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: lambda _c, msg: self._handle_target_global(msg),
            m.MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN: self._on_set_gps_global_origin,
            m.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            m.MAVLINK_MSG_ID_MISSION_COUNT: self._on_mission,
            m.MAVLINK_MSG_ID_MISSION_ITEM_INT: self._on_mission,
            m.MAVLINK_MSG_ID_MISSION_ITEM: self._on_mission,
            m.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._on_mission,
            m.MAVLINK_MSG_ID_MISSION_REQUEST_INT: self._on_mission,
            m.MAVLINK_MSG_ID_MISSION_REQUEST: self._on_mission,
            m.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: self._on_mission,
            m.MAVLINK_MSG_ID_MISSION_SET_CURRENT: self._on_mission_set_current,
            m.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: self._on_ftp,
            m.MAVLINK_MSG_ID_SETUP_SIGNING: self._on_setup_signing,
        }

    def _dispatch(self, channel: Channel, msg: Any) -> None:
        if msg.get_srcSystem() == self._sysid and msg.get_srcComponent() == AUTOPILOT_COMPONENT_ID:
            return  # our own packets looped back
        target_system = getattr(msg, "target_system", None)
        if target_system not in (None, 0, self._sysid):
            return  # for another system: ArduPilot would route it, not act on it
        target_component = getattr(msg, "target_component", None)
        if target_component not in (None, 0, AUTOPILOT_COMPONENT_ID):
            return
        handler = self._handlers.get(msg.get_msgId())
        if handler is None:
            return
        try:
            handler(channel, msg)
        except Exception:  # noqa: BLE001 - see module docstring
            self.handler_errors += 1
            log.exception("%s: handling %s failed", self.FIRMWARE_NAME, msg.get_type())

    def _on_heartbeat(self, _channel: Channel, msg: Any) -> None:
        if msg.get_srcSystem() == self._gcs_sysid():
            self._gcs_last_seen_s = self._now

    def _set_home(self, home: GeoPoint) -> None:
        self.nav.home = home
        self.mission.home_written = True  # AP_AHRS::set_home -> AP_Mission::write_home_to_storage
        msg = self._home_position()
        if msg is not None:
            self._broadcast(msg)

    def _set_origin(self, origin: GeoPoint) -> bool:
        """Set the EKF origin (once per boot) and tell every channel, as set_ekf_origin does."""
        if not self.nav.set_origin(origin):
            return False
        self.send_text(SEVERITY_INFO, "EKF3 IMU0 origin set")
        msg = self._build_safely(MSG_GPS_GLOBAL_ORIGIN)
        if msg is not None:
            self._broadcast(msg)
        return True

    def _accepts_external_origin(self) -> bool:
        return True

    def _on_set_gps_global_origin(self, _channel: Channel, msg: Any) -> None:
        lat, lon, alt = msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3
        if not valid_lat_lon(lat, lon) or not self._accepts_external_origin():
            return
        self._set_origin(GeoPoint(lat, lon, alt))
