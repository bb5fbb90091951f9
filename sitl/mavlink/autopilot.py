"""The MAVLink personality of a simulated ArduPilot vehicle: the firmware's command layer.

``SimAutopilot`` is the part ArduSub and ArduRover share (``GCS_Common.cpp``,
``AP_Arming.cpp``, ``GCS_Param.cpp``, the stream scheduler); ``ardusub.ArduSubAutopilot``
and ``ardurover.ArduRoverAutopilot`` add what each firmware does its own way. The
simulator loop calls ``update(now_s)`` once per step with the simulated time; that
polls the endpoints and handles every message, runs the failsafes, hands the vehicle
its ``Demand`` and sends the telemetry that is due. Nothing here reads a clock.

Bad input never raises out of ``update``: malformed bytes are dropped by the
endpoint, unknown messages are ignored, and a handler that fails on a weird message
is counted in ``handler_errors`` (tests assert it stays 0) and skipped.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.scenario import Origin
from sitl.interface import ControlKind, Demand, SensorFrame, SimEvent, SimVehicle, Truth
from sitl.mavlink import ftp
from sitl.mavlink import telemetry as tm
from sitl.mavlink.channel import AUTOPILOT_COMPONENT_ID, Channel
from sitl.mavlink.endpoint import MavlinkEndpoint, SigningConfig
from sitl.mavlink.failsafes import SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING
from sitl.mavlink.frames import Geodetic, SimFrame, valid_lat_lon
from sitl.mavlink.mission import NAV_RETURN_TO_LAUNCH, NAV_WAYPOINT, MissionItem, MissionResult
from sitl.mavlink.mission_run import MissionRun, Reached
from sitl.mavlink.mission_service import MissionService
from sitl.mavlink.modes import CUSTOM_MODE_ENABLED, ModeSpec
from sitl.mavlink.navigation import ORIGIN_MAX_DISTANCE_M, Navigation
from sitl.mavlink.param_service import ParamService
from sitl.mavlink.param_defaults import MAX_CHANNELS
from sitl.mavlink.params import ParamSpec, ParamStore
from sitl.mavlink.streams import DATA_STREAM_GROUPS, ALL_STREAM_GROUPS, MESSAGE_GROUPS, StreamGroup, stream_param_name
from sitl.mavlink.targets import GuidedTarget, Pose

log = logging.getLogger(__name__)

# MAV_RESULT and MAV_CMD values, from pymavlink's enums
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = (
    mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED, mavlink2.MAV_RESULT_DENIED,
    mavlink2.MAV_RESULT_UNSUPPORTED, mavlink2.MAV_RESULT_FAILED,
)
CMD_NAV_LOITER_UNLIM = mavlink2.MAV_CMD_NAV_LOITER_UNLIM
CMD_NAV_RETURN_TO_LAUNCH = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
CMD_NAV_LAND = mavlink2.MAV_CMD_NAV_LAND
CMD_CONDITION_YAW = mavlink2.MAV_CMD_CONDITION_YAW
CMD_DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
CMD_DO_CHANGE_SPEED = mavlink2.MAV_CMD_DO_CHANGE_SPEED
CMD_DO_SET_HOME = mavlink2.MAV_CMD_DO_SET_HOME
CMD_DO_FLIGHTTERMINATION = mavlink2.MAV_CMD_DO_FLIGHTTERMINATION
CMD_DO_REPOSITION = mavlink2.MAV_CMD_DO_REPOSITION
CMD_PREFLIGHT_REBOOT_SHUTDOWN = mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
CMD_MISSION_START = mavlink2.MAV_CMD_MISSION_START
CMD_COMPONENT_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
CMD_RUN_PREARM_CHECKS = mavlink2.MAV_CMD_RUN_PREARM_CHECKS
CMD_GET_HOME_POSITION = mavlink2.MAV_CMD_GET_HOME_POSITION
CMD_GET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL
CMD_SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
CMD_REQUEST_MESSAGE = mavlink2.MAV_CMD_REQUEST_MESSAGE
CMD_REQUEST_AUTOPILOT_CAPABILITIES = mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES

FORCE_ARM_MAGIC = 2989
FORCE_DISARM_MAGIC = 21196

# AP_Arming ARMING_CHECK bits (<= 4.6)
CHECK_ALL = 1 << 0
CHECK_GPS = 1 << 3
CHECK_INS = 1 << 4
CHECK_PARAMETERS = 1 << 5

# Message ids the builders know
MSG_HEARTBEAT, MSG_SYS_STATUS, MSG_SYSTEM_TIME = 0, 1, 2
MSG_GPS_RAW_INT, MSG_RAW_IMU, MSG_SCALED_PRESSURE, MSG_ATTITUDE = 24, 27, 29, 30
MSG_LOCAL_POSITION_NED, MSG_GLOBAL_POSITION_INT, MSG_MISSION_CURRENT = 32, 33, 42
MSG_GPS_GLOBAL_ORIGIN, MSG_VFR_HUD, MSG_POSITION_TARGET_LOCAL_NED = 49, 74, 85
MSG_POSITION_TARGET_GLOBAL_INT, MSG_SIM_STATE, MSG_SCALED_IMU2 = 87, 108, 116
MSG_SCALED_PRESSURE2, MSG_BATTERY_STATUS, MSG_AUTOPILOT_VERSION = 137, 147, 148
MSG_SIMSTATE, MSG_EKF_STATUS_REPORT, MSG_HOME_POSITION = 164, 193, 242

# Messages outside any stream: HEARTBEAT at 1 Hz, the others only when requested.
_DEFAULT_INTERVALS_S = {
    MSG_HEARTBEAT: 1.0,
    MSG_POSITION_TARGET_LOCAL_NED: 0.0,
    MSG_GPS_GLOBAL_ORIGIN: 0.0,
    MSG_HOME_POSITION: 0.0,
    MSG_AUTOPILOT_VERSION: 0.0,
}

_PREARM_DISPLAY_PERIOD_S = 30.0
_BOARD_PRESSURE_PA = 101325.0  # sealed enclosure / board barometer
STATUSTEXT_CHUNK = 50


@dataclass(frozen=True)
class AutopilotOptions:
    """Timing of the simulated firmware's start-up (simulation seconds) and link pacing.

    ``ekf_start_s``: boot to "EKF3 started" (before that arming fails "AHRS: EKF3 not
    started"). ``gps_origin_delay_s``: first 3D fix to the EKF using GPS and setting its
    origin (real Rover SITL takes ~40 s; shorten it in tests). ``dvl_dead_reckon_s``:
    how long the Sub EKF keeps an absolute position after DVL bottom lock is lost.
    ``param_rate_hz``: PARAM_VALUE list streaming rate per channel.
    ``unix_time_at_zero_s``: UTC the GPS reports at simulation time 0.
    """

    ekf_start_s: float = 5.0
    gps_origin_delay_s: float = 15.0
    dead_reckon_s: float = 10.0
    param_rate_hz: float = 200.0
    initialising_s: float = 2.0
    unix_time_at_zero_s: float = 1_767_225_600.0  # 2026-01-01T00:00:00Z


@dataclass
class _Command:
    """A COMMAND_LONG or COMMAND_INT, as ArduPilot handles both (params 5/6 kept as given)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None
    is_int: bool
    sender: tuple[int, int]

    def location(self) -> tuple[float, float, float] | None:
        """(lat, lon, alt) from params 5-7 (degrees for COMMAND_LONG, 1e7 ints for COMMAND_INT)."""
        x, y, z = self.params[4], self.params[5], self.params[6]
        if not all(math.isfinite(v) for v in (x, y, z)):
            return None
        lat, lon = (x * 1e-7, y * 1e-7) if self.is_int else (x, y)
        return (lat, lon, z) if valid_lat_lon(lat, lon) else None


def _as_origin(origin: Origin | tuple[float, float, float] | Sequence[float]) -> Origin:
    if isinstance(origin, Origin):
        return origin
    lat, lon, alt = (float(v) for v in origin)
    if not valid_lat_lon(lat, lon) or not math.isfinite(alt):
        raise ValueError(f"origin {origin!r} is not a valid (lat_deg, lon_deg, alt_m)")
    return Origin(lat, lon, alt)


@dataclass
class _Link:
    """Per-channel bookkeeping beyond the Channel: param list pacing."""

    param_credit: float = 0.0


class SimAutopilot(ABC):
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

    def __init__(
        self,
        vehicle: SimVehicle,
        endpoints: Sequence[MavlinkEndpoint],
        *,
        system_id: int = 1,
        origin: Origin | tuple[float, float, float],
        params: Mapping[str, float] | None = None,
        options: AutopilotOptions | None = None,
        boot_time_s: float = 0.0,
    ) -> None:
        if not 1 <= int(system_id) <= 255:
            raise ValueError(f"system_id {system_id} is outside 1..255")
        self.vehicle = vehicle
        self.options = options or AutopilotOptions()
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
        self._links: list[_Link] = []
        for index, endpoint in enumerate(endpoints):
            sysid = self.params.get_int("SYSID_THISMAV") & 0xFF
            self._channels.append(Channel(endpoint, index, sysid, self._rate_getter(index), _DEFAULT_INTERVALS_S))
            self._links.append(_Link())
        self.handler_errors = 0
        self.events: list[SimEvent] = []
        self._handlers: dict[int, Callable[[Channel, Any], None]] = self._message_handlers()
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
    def ekf_origin(self) -> Geodetic | None:
        """The EKF origin (None until set)."""
        return self.nav.origin

    @property
    def home(self) -> Geodetic | None:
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
        self._truth = self.vehicle.truth()
        self._sensors = self.vehicle.sensors()
        self._consumed_mah += max(0.0, float(self._sensors.battery_current_a)) * dt_s / 3.6
        for channel in self._channels:
            for _peer, msg in channel.endpoint.receive():
                if not self._reboot_requested:  # after a reboot command the rest is lost, as on a real reboot
                    self._dispatch(channel, msg)
        if self._reboot_requested:
            self._reboot_requested = False
            self._boot(now_s)
            self._truth = self.vehicle.truth()
            self._sensors = self.vehicle.sensors()
        self._safe(self._update_navigation)
        self._safe(self._run_failsafes)
        self._safe(self._update_guidance)
        self._safe(self._update_mission)
        self._safe(self._prearm_display)
        self.vehicle.set_demand(self._demand())
        self._poll_mission()
        self._send_param_lists(dt_s)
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
            self._broadcast(tm.statustext(severity, encoded))
            return
        self._text_id = self._text_id % 65535 + 1
        chunks = [encoded[i : i + STATUSTEXT_CHUNK] for i in range(0, len(encoded), STATUSTEXT_CHUNK)]
        for seq, chunk in enumerate(chunks):
            self._broadcast(tm.statustext(severity, chunk, message_id=self._text_id, chunk_seq=seq))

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

    def _firmware_command(self, cmd: _Command) -> int | None:
        """Firmware-specific COMMAND_LONG/INT; None if not handled here."""
        return None

    def _arm_text(self) -> str:
        return "Arming motors"

    def _disarm_text(self) -> str:
        return "Disarming motors"

    def _alt_msl_m(self) -> float:
        """GLOBAL_POSITION_INT.alt / VFR_HUD.alt in metres AMSL."""
        origin = self.nav.origin
        return (origin.alt_m if origin else 0.0) - float(self._truth.position_ned[2])

    def _relative_alt_m(self) -> float:
        home = self.nav.home
        return self._alt_msl_m() - (home.alt_m if home else (self.nav.origin.alt_m if self.nav.origin else 0.0))

    def _mission_reached_radius_m(self) -> float:
        return 2.0

    def _mission_done(self) -> None:
        """What the vehicle does once the last mission item is reached."""

    def _mission_allowed_to_run(self) -> bool:
        return self._armed

    def _mode_demand(self, spec: ModeSpec) -> Demand:
        """Demand of the current mode when armed and no GUIDED target applies."""
        return Demand(kind=spec.kind, armed=True, manual=self._manual, speed_limit_m_s=self._speed_limit_m_s())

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
        self.nav = Navigation(self._sim_frame)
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
        self._truth: Truth = self.vehicle.truth()
        self._sensors: SensorFrame = self.vehicle.sensors()
        self._on_boot()

    def _on_boot(self) -> None:
        """Firmware-specific power-on state."""

    @property
    def time_boot_ms(self) -> int:
        return max(0, int(round(((self._now or 0.0) - self._boot_s) * 1000.0)))

    @property
    def _uptime_s(self) -> float:
        return (self._now or 0.0) - self._boot_s

    def _pose(self) -> Pose:
        return Pose(np.asarray(self._truth.position_ned, dtype=float), float(self._truth.attitude_rpy_rad[2]))

    def _gcs_sysid(self) -> int:
        return self.params.get_int("SYSID_MYGCS")

    def _rate_getter(self, index: int) -> Callable[[StreamGroup], float]:
        names = {g: stream_param_name(index, g) for g in StreamGroup}

        def rate(group: StreamGroup) -> float:
            name = names[group]
            return self.params.get(name) if name in self.params else 0.0

        return rate

    def _on_param_changed(self, name: str) -> None:
        """React to a PARAM_SET (most parameters are read live where used; stream rates at once)."""
        if name.startswith("SR"):
            for channel in self._channels:
                channel.scheduler.reset_timing()

    def _safe(self, step: Callable[[], None]) -> None:
        try:
            step()
        except Exception:  # noqa: BLE001 - a simulator bug must not stop the world loop
            self.handler_errors += 1
            log.exception("%s: %s failed", self.FIRMWARE_NAME, getattr(step, "__name__", step))

    # ------------------------------------------------------------------ sending

    def _broadcast(self, msg: mavlink2.MAVLink_message) -> None:
        for channel in self._channels:
            channel.send(msg)

    def _ack(self, channel: Channel, command: int, result: int, sender: tuple[int, int]) -> None:
        channel.send(mavlink2.MAVLink_command_ack_message(command, result, 0, 0, sender[0] & 0xFF, sender[1] & 0xFF))

    def _heartbeat(self) -> mavlink2.MAVLink_message:
        return tm.heartbeat(self.mav_type(), self.base_mode(), self._mode, self.system_status())

    def _send_due(self) -> None:
        built: dict[int, mavlink2.MAVLink_message | None] = {}
        for channel in self._channels:
            for msg_id in channel.scheduler.due(self._now or 0.0, (MSG_HEARTBEAT, *self.TELEMETRY_IDS)):
                if msg_id not in built:
                    built[msg_id] = self._build_safely(msg_id)
                msg = built[msg_id]
                if msg is not None:
                    channel.send(msg)

    def _build_safely(self, msg_id: int) -> mavlink2.MAVLink_message | None:
        try:
            return self._build(msg_id)
        except Exception:  # noqa: BLE001 - a bad physics value must not stop telemetry
            self.handler_errors += 1
            log.exception("%s: building message %d failed", self.FIRMWARE_NAME, msg_id)
            return None

    def _buildable_ids(self) -> set[int]:
        return {MSG_HEARTBEAT, MSG_GPS_GLOBAL_ORIGIN, MSG_HOME_POSITION, MSG_AUTOPILOT_VERSION, *self.TELEMETRY_IDS}

    def _build(self, msg_id: int) -> mavlink2.MAVLink_message | None:
        """The message ``msg_id`` as the firmware would send it now; None when it sends nothing."""
        truth, sensors, boot_ms = self._truth, self._sensors, self.time_boot_ms
        if msg_id == MSG_HEARTBEAT:
            return self._heartbeat()
        if msg_id == MSG_ATTITUDE:
            return tm.attitude(boot_ms, truth)
        if msg_id == MSG_LOCAL_POSITION_NED:
            local = self.nav.local_ned(truth.position_ned)
            return None if local is None else tm.local_position_ned(boot_ms, local, truth.velocity_ned)
        if msg_id == MSG_GLOBAL_POSITION_INT:
            where = self.nav.location(truth.position_ned)
            yaw = float(truth.attitude_rpy_rad[2])
            return tm.global_position_int(boot_ms, where, self._alt_msl_m(), self._relative_alt_m(), truth.velocity_ned, yaw)
        if msg_id == MSG_RAW_IMU:
            return tm.raw_imu(int(self._uptime_s * 1e6), sensors)
        if msg_id == MSG_SCALED_IMU2:
            return tm.scaled_imu2(boot_ms, sensors)
        if msg_id == MSG_SCALED_PRESSURE:
            return tm.scaled_pressure(boot_ms, self._board_pressure_pa(), sensors.temperature_c, instance=0)
        if msg_id == MSG_VFR_HUD:
            return tm.vfr_hud(truth, self._alt_msl_m(), self._throttle_pct())
        if msg_id == MSG_SYS_STATUS:
            present, healthy = self._sensor_masks()
            # GCS.cpp update_sensor_status_flags: the pre-arm bit is always present, enabled
            # unless ARMING_CHECK is 0, healthy when armed or when the checks pass
            # (MAVSDK's health().is_armable reads it).
            present |= tm.SENSOR_PREARM_CHECK
            enabled = present if self.params.get_int("ARMING_CHECK") != 0 else present & ~tm.SENSOR_PREARM_CHECK
            if self._armed or not any(bit == 0 or self._check_enabled(bit) for bit, _ in self._prearm_failures()):
                healthy |= tm.SENSOR_PREARM_CHECK
            return tm.sys_status(present, healthy, sensors, enabled_mask=enabled)
        if msg_id == MSG_BATTERY_STATUS:
            return tm.battery_status(sensors, self._consumed_mah)
        if msg_id == MSG_EKF_STATUS_REPORT:
            return tm.ekf_status_report(self.nav.status_flags(vertical_ok=True), 0.05 if self.nav.horizontal_ok else 1.0)
        if msg_id == MSG_SYSTEM_TIME:
            return tm.system_time(self._unix_time_us(), boot_ms)
        if msg_id in (MSG_SIMSTATE, MSG_SIM_STATE):
            where = self._sim_frame.to_geodetic(truth.position_ned)
            return tm.simstate(truth, where) if msg_id == MSG_SIMSTATE else tm.sim_state(truth, where)
        if msg_id == MSG_MISSION_CURRENT:
            return self._mission_current()
        if msg_id == MSG_GPS_GLOBAL_ORIGIN:
            origin = self.nav.origin
            return None if origin is None else tm.gps_global_origin(origin, int(self._uptime_s * 1e6))
        if msg_id == MSG_HOME_POSITION:
            return self._home_position()
        if msg_id == MSG_AUTOPILOT_VERSION:
            return tm.autopilot_version(self.CAPABILITIES, self.VERSION, self.GIT_HASH)
        if msg_id == MSG_POSITION_TARGET_GLOBAL_INT:
            target = self._target_position_ned()
            where = self.nav.location(target) if target is not None else None
            return None if where is None else tm.position_target_global_int(boot_ms, where)
        if msg_id == MSG_POSITION_TARGET_LOCAL_NED:
            return self._position_target_local()
        return self._build_firmware(msg_id)

    def _build_firmware(self, msg_id: int) -> mavlink2.MAVLink_message | None:
        """Messages only one firmware sends (GPS_RAW_INT, SCALED_PRESSURE2)."""
        return None

    def _board_pressure_pa(self) -> float:
        return float(self._sensors.pressure_pa)

    def _unix_time_us(self) -> int:
        return 0

    def _throttle_pct(self) -> int:
        if not self._armed:
            return 0
        kind = self._current_kind()
        if kind in (ControlKind.MANUAL, ControlKind.STABILIZE, ControlKind.DEPTH_HOLD):
            return int(round(min(1.0, abs(self._manual[0])) * 100))
        limit = self._speed_limit_m_s() or 1.0
        speed = float(np.hypot(self._truth.velocity_ned[0], self._truth.velocity_ned[1]))
        return int(round(min(1.0, speed / max(limit, 0.1)) * 100))

    def _sensor_masks(self) -> tuple[int, int]:
        present = (
            tm.SENSOR_GYRO | tm.SENSOR_ACCEL | tm.SENSOR_MAG | tm.SENSOR_ABS_PRESSURE | tm.SENSOR_AHRS
            | tm.SENSOR_BATTERY | tm.SENSOR_MOTOR_OUTPUTS | tm.SENSOR_ANGULAR_RATE_CONTROL
            | tm.SENSOR_ATTITUDE_STABILIZATION | tm.SENSOR_YAW_POSITION | tm.SENSOR_Z_ALTITUDE_CONTROL
            | tm.SENSOR_XY_POSITION_CONTROL
        )  # fmt: skip
        healthy = present | tm.SENSOR_GEOFENCE  # ArduPilot reports the fence healthy while nothing is breached
        if not self.nav.started:
            healthy &= ~tm.SENSOR_AHRS
        return present, healthy

    def _mission_current(self) -> mavlink2.MAVLink_message:
        total = len(self.mission.items)
        if total <= 1:
            state = 1  # MISSION_STATE_NO_MISSION
        elif self._mission_run.complete:
            state = 5
        elif self._in_auto() and self._mission_run.started:
            state = 3
        else:
            state = 2
        return tm.mission_current(self._mission_run.seq if total > 1 else 0, total, state)

    def _home_position(self) -> mavlink2.MAVLink_message | None:
        home = self.nav.home
        if home is None:
            return None
        local = self.nav.local_ned(self.nav.ekf.geodetic_to_sim(home)) if self.nav.ekf else np.zeros(3)
        return tm.home_position(home, local if local is not None else np.zeros(3), int(self._uptime_s * 1e6))

    def _position_target_local(self) -> mavlink2.MAVLink_message | None:
        if self.nav.ekf is None:
            return None
        demand = self._last_demand
        mask = 0b111 << 6  # accelerations never used
        position = demand.target_position_ned
        velocity = demand.target_velocity_ned
        if position is None and demand.kind is ControlKind.HOLD_POSITION and self._hold_ned is not None:
            position = self._hold_ned
        if position is None:
            mask |= 0b111
        if velocity is None:
            mask |= 0b111 << 3
        if demand.target_yaw_rad is None:
            mask |= 1 << 10
        if demand.target_yaw_rate_rad_s is None:
            mask |= 1 << 11
        local = self.nav.local_ned(position) if position is not None else np.zeros(3)
        return tm.position_target_local_ned(
            self.time_boot_ms, mask, local if local is not None else np.zeros(3),
            velocity if velocity is not None else np.zeros(3),
            demand.target_yaw_rad or 0.0, demand.target_yaw_rate_rad_s or 0.0,
        )  # fmt: skip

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

    def _on_setup_signing(self, _channel: Channel, msg: Any) -> None:
        """GCS_Signing.cpp handle_setup_signing: the key takes effect at once on every link.

        An all-zero key turns signing off. While a key is set, unsigned packets are
        dropped except RADIO_STATUS (accept_unsigned_callback), and everything sent is
        signed (link id = channel index).
        """
        key = bytes(bytearray(msg.secret_key))[:32]
        if len(key) != 32:
            return
        enabled = any(key)
        config = SigningConfig(
            secret_key=key if enabled else None,
            initial_timestamp=int(msg.initial_timestamp),
            accept_unsigned=(lambda _mav, msg_id: msg_id == mavlink2.MAVLINK_MSG_ID_RADIO_STATUS) if enabled else None,
        )
        for channel in self._channels:
            channel.endpoint.set_signing(config)
            if enabled:
                channel.enable_signing(key, int(msg.initial_timestamp))
            else:
                channel.disable_signing()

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
        self._hold_ned = np.asarray(self._truth.position_ned, dtype=float).copy()
        self._on_mode_entered(spec)
        self._broadcast(self._heartbeat())
        return True

    def _in_auto(self) -> bool:
        return False

    def _on_command(self, channel: Channel, msg: Any) -> None:
        is_int = msg.get_msgId() == mavlink2.MAVLINK_MSG_ID_COMMAND_INT
        params = (
            msg.param1, msg.param2, msg.param3, msg.param4,
            float(msg.x) if is_int else msg.param5, float(msg.y) if is_int else msg.param6,
            msg.z if is_int else msg.param7,
        )  # fmt: skip
        cmd = _Command(int(msg.command), tuple(float(p) for p in params), getattr(msg, "frame", None), is_int,
                       (msg.get_srcSystem(), msg.get_srcComponent()))  # fmt: skip
        result = self._command(cmd, channel)
        self._ack(channel, cmd.command, result, cmd.sender)
        if self._reboot_pending:
            self._reboot_pending = False
            self._reboot_requested = True

    _reboot_pending = False

    def _command(self, cmd: _Command, channel: Channel) -> int:
        """Execute one command and return its MAV_RESULT."""
        p = cmd.params
        c = cmd.command
        if c == CMD_DO_SET_MODE:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])):
                return DENIED
            return self._set_mode_common(int(p[0]) & 0xFF, int(p[1]) & 0xFFFFFFFF)
        if c == CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0], p[1])
        if c == CMD_SET_MESSAGE_INTERVAL:
            return self._set_message_interval(channel, p[0], p[1])
        if c == CMD_GET_MESSAGE_INTERVAL:
            return self._get_message_interval(channel, p[0])
        if c == CMD_REQUEST_MESSAGE:
            return self._request_message(channel, p[0])
        if c == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            channel.send(tm.autopilot_version(self.CAPABILITIES, self.VERSION, self.GIT_HASH))
            return ACCEPTED
        if c == CMD_GET_HOME_POSITION:
            msg = self._home_position()
            if msg is None:
                return FAILED
            channel.send(msg)
            return ACCEPTED
        if c == CMD_DO_SET_HOME:
            return self._do_set_home(cmd)
        if c == CMD_RUN_PREARM_CHECKS:
            if self._armed:
                return DENIED
            for bit, text in self._prearm_failures():
                self._report_check(bit, text, prefix="PreArm")
            return ACCEPTED
        if c == CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            if not math.isfinite(p[0]):
                return DENIED
            if int(p[0]) not in (1, 3):
                return UNSUPPORTED
            if self._armed:
                return FAILED
            self._reboot_pending = True
            return ACCEPTED
        result = self._firmware_command(cmd)
        return UNSUPPORTED if result is None else result

    def _arm_disarm(self, action: float, magic: float) -> int:
        """GCS_MAVLINK::handle_command_component_arm_disarm."""
        if action == 1.0:
            if self._armed:
                return ACCEPTED
            return ACCEPTED if self._arm(force=magic == FORCE_ARM_MAGIC) else FAILED
        if action == 0.0:
            if not self._armed:
                return ACCEPTED
            self._disarm()
            return ACCEPTED
        return UNSUPPORTED

    def _check_enabled(self, bit: int) -> bool:
        checks = self.params.get_int("ARMING_CHECK")
        return bool(checks & CHECK_ALL) or bool(checks & bit)

    def _report_check(self, bit: int, text: str, *, prefix: str) -> None:
        severity = SEVERITY_CRITICAL if (bit == 0 or self._check_enabled(bit)) else 7  # DEBUG when disabled
        # AP_Arming::check_failed formats into a 50-character buffer: long reasons are cut, not chunked
        self.send_text(severity, f"{prefix}: {text}"[:STATUSTEXT_CHUNK])

    def _arm(self, *, force: bool) -> bool:
        """AP_Arming::arm plus the firmware's own steps."""
        if not force:
            failures = [(bit, text) for bit, text in self._prearm_failures() if bit == 0 or self._check_enabled(bit)]
            if failures:
                for bit, text in failures:
                    self._report_check(bit, text, prefix="Arm")
                return False
        self._armed = True
        self.send_text(SEVERITY_INFO, self._arm_text())
        if not force and self.params.get_int("ARMING_CHECK") == 0:
            self.send_text(SEVERITY_WARNING, "Warning: Arming Checks Disabled")
        where = self.nav.location(self._truth.position_ned) if self.nav.position_ok() else None
        if self.nav.home is not None and where is not None:
            self._set_home(where)  # home is re-taken at arming (it is not locked)
        self._on_armed()
        return self._after_arm()

    def _disarm(self) -> None:
        if not self._armed:
            return
        self._armed = False
        self.send_text(SEVERITY_INFO, self._disarm_text())
        self._guided = None
        self._on_disarmed()

    def _prearm_display(self) -> None:
        """AP_Arming::update: show failing pre-arm checks every 30 s while disarmed."""
        now = self._now or 0.0
        if self._armed or now - self._last_prearm_display_s < _PREARM_DISPLAY_PERIOD_S:
            return
        self._last_prearm_display_s = now
        for bit, text in self._prearm_failures():
            if bit == 0 or self._check_enabled(bit):
                self._report_check(bit, text, prefix="PreArm")

    def _set_message_interval(self, channel: Channel, msg_id_f: float, interval_f: float) -> int:
        """GCS_MAVLINK::set_message_interval: 0 default, -1 stop, < 1 ms -> 1 ms, > 60 s -> 60 s."""
        if not (math.isfinite(msg_id_f) and math.isfinite(interval_f)) or not 0 <= msg_id_f < 2**24:
            return FAILED
        msg_id, interval_us = int(msg_id_f), int(interval_f)
        if not channel.scheduler.known(msg_id):
            return FAILED
        if interval_us == 0:
            if msg_id not in MESSAGE_GROUPS and _DEFAULT_INTERVALS_S.get(msg_id, 0.0) <= 0.0:
                return FAILED  # no default rate to go back to
            channel.scheduler.set_interval(msg_id, 0)
        elif interval_us == -1:
            channel.scheduler.set_interval(msg_id, -1)
        else:
            channel.scheduler.set_interval(msg_id, min(max(interval_us, 1000), 60_000_000))
        return ACCEPTED

    def _get_message_interval(self, channel: Channel, msg_id_f: float) -> int:
        if not math.isfinite(msg_id_f) or not 0 <= msg_id_f < 2**16:
            return FAILED
        msg_id = int(msg_id_f)
        if not channel.scheduler.known(msg_id):
            channel.send(mavlink2.MAVLink_message_interval_message(msg_id, 0))
            return FAILED
        interval = channel.scheduler.interval_s(msg_id)
        interval_us = -1 if interval is None else int(round(interval * 1e6))
        channel.send(mavlink2.MAVLink_message_interval_message(msg_id, interval_us))
        return ACCEPTED

    def _request_message(self, channel: Channel, msg_id_f: float) -> int:
        """MAV_CMD_REQUEST_MESSAGE: one copy now (ACCEPTED even if there is nothing to send yet)."""
        if not math.isfinite(msg_id_f) or not 0 <= msg_id_f < 2**24:
            return FAILED
        msg_id = int(msg_id_f)
        if msg_id not in self._buildable_ids() and not channel.scheduler.known(msg_id):
            return FAILED
        msg = self._build_safely(msg_id)
        if msg is not None:
            channel.send(msg)
        return ACCEPTED

    def _do_set_home(self, cmd: _Command) -> int:
        if cmd.params[0] == 1.0:
            where = self.nav.location(self._truth.position_ned) if self.nav.position_ok() else None
            if where is None:
                return FAILED
            self._set_home(where)
            return ACCEPTED
        location = cmd.location()
        if location is None or self.nav.ekf is None:
            return FAILED
        home = Geodetic(*location)
        if np.hypot(*self.nav.ekf.geodetic_to_sim(home)[:2] - self.nav.ekf.to_sim(np.zeros(3))[:2]) > ORIGIN_MAX_DISTANCE_M:
            return FAILED
        self._set_home(home)
        return ACCEPTED

    def _set_home(self, home: Geodetic) -> None:
        self.nav.home = home
        msg = self._home_position()
        if msg is not None:
            self._broadcast(msg)

    def _set_origin(self, origin: Geodetic) -> bool:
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
        self._set_origin(Geodetic(lat, lon, alt))

    def _on_timesync(self, channel: Channel, msg: Any) -> None:
        if msg.tc1 != 0:
            return  # a reply to someone's request, not a request
        now_ns = int(round(self._uptime_s * 1e9))
        channel.send(mavlink2.MAVLink_timesync_message(now_ns, int(msg.ts1)))

    def _on_ftp(self, channel: Channel, msg: Any) -> None:
        if msg.target_network != 0:
            return
        payload = ftp.reply_payload(msg.payload)
        if payload is not None:
            sender = (msg.get_srcSystem(), msg.get_srcComponent())
            channel.send(mavlink2.MAVLink_file_transfer_protocol_message(0, sender[0], sender[1], payload))

    def _on_param_request_list(self, channel: Channel, _msg: Any) -> None:
        for severity, text in self._banner():
            self.send_text(severity, text)
        channel.param_queue.clear()
        channel.param_queue.extend(self._param_service.list_indices())

    def _banner(self) -> list[tuple[int, str]]:
        major, minor, patch = self.VERSION
        return [(SEVERITY_INFO, f"{self.FIRMWARE_NAME} V{major}.{minor}.{patch} ({self.GIT_HASH.decode()})")]

    def _on_param_request_read(self, channel: Channel, msg: Any) -> None:
        reply = self._param_service.handle_request_read(msg)
        if reply is not None:
            channel.send(reply)

    def _on_param_set(self, _channel: Channel, msg: Any) -> None:
        reply = self._param_service.handle_set(msg)
        if reply is not None:
            self._broadcast(reply)

    def _send_param_lists(self, dt_s: float) -> None:
        rate = self.options.param_rate_hz
        for channel, link in zip(self._channels, self._links):
            if not channel.param_queue:
                link.param_credit = 0.0
                continue
            link.param_credit = min(link.param_credit + rate * dt_s, 50.0)
            count = max(1, int(link.param_credit))
            link.param_credit -= count
            for _ in range(min(count, len(channel.param_queue))):
                msg = self._param_service.message_at(channel.param_queue.popleft())
                if msg is not None:
                    channel.send(msg)

    def _on_request_data_stream(self, channel: Channel, msg: Any) -> None:
        """REQUEST_DATA_STREAM sets this channel's SR<n>_* rates (ALL leaves PARAMS alone)."""
        if msg.start_stop == 0:
            rate = 0
        elif msg.start_stop == 1:
            rate = int(msg.req_message_rate)
        else:
            return
        if msg.req_stream_id == 0:
            groups: Iterable[StreamGroup] = ALL_STREAM_GROUPS
        elif msg.req_stream_id in DATA_STREAM_GROUPS:
            groups = (DATA_STREAM_GROUPS[msg.req_stream_id],)
        else:
            return
        for group in groups:
            name = stream_param_name(channel.index, group)
            if name in self.params:
                self.params.set(name, rate)
        channel.scheduler.reset_timing()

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

    # ------------------------------------------------------------------ mission

    def _home_item(self) -> MissionItem | None:
        home = self.nav.home
        if home is None:
            return None
        lat_e7, lon_e7 = int(round(home.lat_deg * 1e7)), int(round(home.lon_deg * 1e7))
        return MissionItem(0, 0, NAV_WAYPOINT, x=lat_e7, y=lon_e7, z=home.alt_m)

    def _on_mission(self, channel: Channel, msg: Any) -> None:
        name = msg.get_type()
        if name in ("MISSION_ITEM", "MISSION_ITEM_INT") and int(getattr(msg, "mission_type", 0) or 0) == 0 and msg.current in (2, 3):
            channel.send(self._guided_request(msg))
            return
        if msg.get_type() == "MISSION_REQUEST":
            self.send_text(SEVERITY_WARNING, "got MISSION_REQUEST; use MISSION_REQUEST_INT!")
        if msg.get_type() == "MISSION_COUNT":
            self._mission_channel = channel
        for reply in self.mission.handle(msg, self._now or 0.0, self._home_item()):
            channel.send(reply)
        if self.mission.changed:
            self.mission.changed = False
            self._mission_run = MissionRun()

    def _guided_request(self, msg: Any) -> mavlink2.MAVLink_message:
        """GCS_MAVLINK::handle_mission_item with current 2 (fly here, the old "guided"
        of Mission Planner and MAVProxy) or 3 (change altitude: acknowledged, ignored).

        A fly-here waypoint is handled as DO_REPOSITION without the mode-change flag,
        so it needs the vehicle in GUIDED, as both firmwares' handle_guided_request do.
        """
        result = MissionResult.ACCEPTED
        if msg.current == 2:
            is_int = msg.get_type() == "MISSION_ITEM_INT"
            params = (-1.0, 0.0, 0.0, math.nan, float(msg.x), float(msg.y), float(msg.z))
            cmd = _Command(CMD_DO_REPOSITION, params, int(msg.frame), is_int, (msg.get_srcSystem(), msg.get_srcComponent()))
            ok = int(msg.command) == NAV_WAYPOINT and self._firmware_command(cmd) == ACCEPTED
            result = MissionResult.ACCEPTED if ok else MissionResult.ERROR
        return mavlink2.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), int(result), 0)

    def _on_mission_set_current(self, _channel: Channel, msg: Any) -> None:
        if 0 < msg.seq < len(self.mission.items):
            self._mission_run = MissionRun(seq=int(msg.seq), started=self._mission_run.started)
            self._broadcast(self._mission_current())

    def _poll_mission(self) -> None:
        replies = self.mission.poll(self._now or 0.0)
        if replies and self._mission_channel is not None:
            for reply in replies:
                self._mission_channel.send(reply)

    def _mission_item_ned(self, item: MissionItem) -> np.ndarray | None:
        """Simulator-frame target of a NAV item (altitude frames per MAV_FRAME), None if unusable."""
        if self.nav.ekf is None:
            return None
        lat, lon = item.x * 1e-7, item.y * 1e-7
        if item.command == NAV_RETURN_TO_LAUNCH or (item.x == 0 and item.y == 0):
            home = self.nav.home
            if home is None:
                return None
            lat, lon = home.lat_deg, home.lon_deg
        if not valid_lat_lon(lat, lon) or not math.isfinite(item.z):
            return None
        if item.frame in (3, 6):  # relative to home
            alt = (self.nav.home.alt_m if self.nav.home else self.nav.ekf.origin.alt_m) + item.z
        else:
            alt = item.z
        return self.nav.ekf.geodetic_to_sim(Geodetic(lat, lon, alt))

    def _update_mission(self) -> None:
        """AUTO: follow the mission (see ``mission_run``); report arrivals, end as the firmware does."""
        run = self._mission_run
        if not self._in_auto():
            run.target_ned = None
            return
        if not self._mission_allowed_to_run():
            return
        events = run.advance(
            self.mission.items, self._now or 0.0, self._truth.position_ned,
            radius_m=self._mission_reached_radius_m(), item_ned=self._mission_item_ned,
        )  # fmt: skip
        for event in events:
            if isinstance(event, Reached):
                self._broadcast(mavlink2.MAVLink_mission_item_reached_message(event.seq))
                self._mission_reached_text(event.seq, event.distance_m)
            else:
                self._mission_done()

    def _mission_reached_text(self, seq: int, distance_m: float) -> None:
        self.send_text(SEVERITY_INFO, f"Reached command #{seq}")

    # ------------------------------------------------------------------ demand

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
