"""What each telemetry message says now, and sending the ones that are due.

``TelemetryMixin`` builds every message the personality streams or answers
REQUEST_MESSAGE with, from the vehicle's state as the autopilot knows it (position and
velocity from its estimate; SIM_STATE / SIMSTATE from the physics' truth), and asks
each channel's scheduler (``streams``) which are due. A message that cannot be built
(a bad physics value) is counted in ``handler_errors`` and skipped, never raised.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind, Truth
from sitl.mavlink import telemetry as tm
from sitl.mavlink.navigation import AIDED_TEST_RATIO
from sitl.mavlink.packing import Outgoing

log = logging.getLogger(__name__)
T = TypeVar("T")

# Message ids the builders know
MSG_HEARTBEAT, MSG_SYS_STATUS, MSG_SYSTEM_TIME = 0, 1, 2
MSG_GPS_RAW_INT, MSG_RAW_IMU, MSG_SCALED_PRESSURE, MSG_ATTITUDE = 24, 27, 29, 30
MSG_LOCAL_POSITION_NED, MSG_GLOBAL_POSITION_INT, MSG_MISSION_CURRENT = 32, 33, 42
MSG_GPS_GLOBAL_ORIGIN, MSG_VFR_HUD, MSG_POSITION_TARGET_LOCAL_NED = 49, 74, 85
MSG_POSITION_TARGET_GLOBAL_INT, MSG_SIM_STATE, MSG_SCALED_IMU2 = 87, 108, 116
MSG_SCALED_PRESSURE2, MSG_BATTERY_STATUS, MSG_AUTOPILOT_VERSION = 137, 147, 148
MSG_SIMSTATE, MSG_EKF_STATUS_REPORT, MSG_HOME_POSITION = 164, 193, 242

# Messages outside any stream: HEARTBEAT at 1 Hz, the others only when requested.
DEFAULT_INTERVALS_S = {
    MSG_HEARTBEAT: 1.0,
    MSG_POSITION_TARGET_LOCAL_NED: 0.0,
    MSG_GPS_GLOBAL_ORIGIN: 0.0,
    MSG_HOME_POSITION: 0.0,
    MSG_AUTOPILOT_VERSION: 0.0,
}

BOARD_PRESSURE_PA = 101325.0  # sealed enclosure / board barometer
# Compass and velocity test ratios while an "ekf-variance" fault is injected (a magnetic
# anomaly, a bad IMU): over every FS_EKF_THRESH choice (0.6 .. 1.0).
FAULT_TEST_RATIO = 1.5


class TelemetryMixin:
    """Outgoing telemetry of ``SimAutopilot`` (see the module docstring)."""

    _shared_values: dict[str, tuple[Any, Any]]  # see _shared

    def _heartbeat(self) -> Outgoing:
        return tm.heartbeat(self.mav_type(), self.base_mode(), self._mode, self.system_status())

    def _send_due(self) -> None:
        built: dict[int, Outgoing | None] = {}
        for channel in self._channels:
            for msg_id in channel.scheduler.due(self._now or 0.0, self._scheduled_ids):
                if msg_id not in built:
                    built[msg_id] = self._build_safely(msg_id)
                msg = built[msg_id]
                if msg is not None:
                    channel.send(msg)

    @functools.cached_property
    def _scheduled_ids(self) -> tuple[int, ...]:
        """What the scheduler may send: the streams, and HOME_POSITION / GPS_GLOBAL_ORIGIN
        when a SET_MESSAGE_INTERVAL asks for them (GCS_MAVLINK sends any message it can
        build at the interval asked; real ArduSub and ArduRover 4.7 send HOME_POSITION at 1 Hz
        on request: step sub.streams.home_position_1hz)."""
        return (MSG_HEARTBEAT, *self.TELEMETRY_IDS, MSG_HOME_POSITION, MSG_GPS_GLOBAL_ORIGIN)

    def _build_safely(self, msg_id: int) -> Outgoing | None:
        try:
            return self._build(msg_id)
        except Exception:  # noqa: BLE001 - a bad physics value must not stop telemetry
            self.handler_errors += 1
            log.exception("%s: building message %d failed", self.FIRMWARE_NAME, msg_id)
            return None

    def _buildable_ids(self) -> set[int]:
        return {MSG_HEARTBEAT, MSG_GPS_GLOBAL_ORIGIN, MSG_HOME_POSITION, MSG_AUTOPILOT_VERSION, *self.TELEMETRY_IDS}

    def _build(self, msg_id: int) -> Outgoing | None:
        """The message ``msg_id`` as the firmware would send it now; None when it sends nothing."""
        truth, sensors, boot_ms = self._state, self._sensors, self.time_boot_ms
        if msg_id == MSG_HEARTBEAT:
            return self._heartbeat()
        if msg_id == MSG_ATTITUDE:
            return tm.attitude(boot_ms, truth)
        if msg_id == MSG_LOCAL_POSITION_NED:
            # GCS_MAVLINK::send_local_position needs AHRS get_relative_position_NED_origin, which
            # EKF3 (getPosNE) refuses while it fuses no position source: an origin alone is not
            # enough (real ArduSub 4.7 sends none until its EKF uses GPS; step sub.boot.data_stream_all_2hz)
            if not self.nav.position_ok():
                return None
            local = self.nav.local_ned(truth.position_ned)
            return None if local is None else tm.local_position_ned(boot_ms, local, truth.velocity_ned)
        if msg_id == MSG_GLOBAL_POSITION_INT:
            where = self.nav.location(truth.position_ned)
            yaw = float(truth.attitude_rpy_rad[2])
            return tm.global_position_int(boot_ms, where, self._alt_msl_m(), self._relative_alt_m(), truth.velocity_ned, yaw)
        if msg_id == MSG_RAW_IMU:
            return tm.raw_imu(int(self._uptime_s * 1e6), self._shared("imu", sensors, tm.imu_fields), sensors.temperature_c)
        if msg_id == MSG_SCALED_IMU2:
            return tm.scaled_imu2(boot_ms, self._shared("imu", sensors, tm.imu_fields), sensors.temperature_c)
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
            velocity, position, compass = self._test_ratios()
            return tm.ekf_status_report(self.nav.status_flags(vertical_ok=True), velocity, position, AIDED_TEST_RATIO, compass)
        if msg_id == MSG_SYSTEM_TIME:
            return tm.system_time(self._unix_time_us(), boot_ms)
        if msg_id in (MSG_SIMSTATE, MSG_SIM_STATE):  # the simulator's truth, not the estimate
            motion, where = self._shared("truth", self._true_state, self._true_motion)
            return tm.simstate(motion, where) if msg_id == MSG_SIMSTATE else tm.sim_state(motion, where)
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

    def _shared(self, key: str, source: Any, compute: Callable[[Any], T]) -> T:
        """``compute(source)``, once per ``source`` (this step's truth or sensor frame, replaced
        every step) for the messages that report the same conversion of it."""
        cached = self._shared_values.get(key)
        if cached is not None and cached[0] is source:
            return cached[1]
        value = compute(source)
        self._shared_values[key] = (source, value)
        return value

    def _true_motion(self, true: Truth) -> tuple[tm.TrueMotion, GeoPoint]:
        return tm.true_motion(true), self._sim_frame.to_geodetic(true.position_ned)

    def _test_ratios(self) -> tuple[float, float, float]:
        """EKF innovation test ratios (velocity, horizontal position, compass), as AP_AHRS
        get_variances gives them to EKF_STATUS_REPORT and the EKF failsafes."""
        ratio = self.estimator.test_ratio()
        if ratio is None:
            ratio = self.nav.aiding.test_ratio(self._now or 0.0)
        compass = AIDED_TEST_RATIO if self.nav.aligned else 0.0
        if self._ekf_fault:
            return max(ratio, FAULT_TEST_RATIO), ratio, FAULT_TEST_RATIO
        return ratio, ratio, compass

    def _build_firmware(self, msg_id: int) -> Outgoing | None:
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
        speed = float(np.hypot(self._state.velocity_ned[0], self._state.velocity_ned[1]))
        return int(round(min(1.0, speed / max(limit, 0.1)) * 100))

    def _sensor_masks(self) -> tuple[int, int]:
        present = (
            tm.SENSOR_GYRO | tm.SENSOR_ACCEL | tm.SENSOR_MAG | tm.SENSOR_ABS_PRESSURE | tm.SENSOR_AHRS
            | tm.SENSOR_BATTERY | tm.SENSOR_MOTOR_OUTPUTS | tm.SENSOR_ANGULAR_RATE_CONTROL
            | tm.SENSOR_ATTITUDE_STABILIZATION | tm.SENSOR_YAW_POSITION | tm.SENSOR_Z_ALTITUDE_CONTROL
            | tm.SENSOR_XY_POSITION_CONTROL
        )  # fmt: skip
        healthy = present | tm.SENSOR_GEOFENCE  # ArduPilot reports the fence healthy while nothing is breached
        if not (self.nav.started and self.nav.aligned):
            healthy &= ~tm.SENSOR_AHRS
        return present, healthy

    def _mission_current(self) -> Outgoing:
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

    def _home_position(self) -> Outgoing | None:
        home = self.nav.home
        if home is None:
            return None
        local = self.nav.local_ned(self.nav.ekf.geodetic_to_sim(home)) if self.nav.ekf else np.zeros(3)
        return tm.home_position(home, local if local is not None else np.zeros(3), int(self._uptime_s * 1e6))

    def _position_target_local(self) -> Outgoing | None:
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

