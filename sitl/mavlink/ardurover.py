"""ArduRover on a BlueBoat (FRAME_CLASS 2, skid steering, GPS), as seen on MAVLink.

What differs from the common layer (sources: ``Rover/GCS_MAVLink_Rover.cpp``,
``Rover.cpp``, ``mode.cpp``, ``mode_guided.cpp``, ``mode_auto.cpp``, ``failsafe.cpp``,
``AP_Arming_Rover.cpp``):

- HEARTBEAT type SURFACE_BOAT while FRAME_CLASS is 2 (GROUND_ROVER otherwise); boot in
  INITIALISING (16, system_status CALIBRATING) then INITIAL_MODE (MANUAL).
- The GPS has a 3D fix ``gps_fix_s`` after boot; the EKF origin comes from it
  ``gps_origin_delay_s`` later ("EKF3 IMU0 is using GPS"); until then position modes
  fail with "Flight mode change failed", arming with "GPS 1: Bad fix" / "AHRS: waiting
  for home", and SET_GPS_GLOBAL_ORIGIN is refused (EKF3 configured for GPS).
- GUIDED: boats loiter at the entry point; targets per ``targets.rover_local_ned`` /
  ``rover_global_int``; heading/speed and turn-rate targets lapse after 3 s ("target
  not received last 3secs, stopping", then loiter); reaching a position target sends
  MISSION_ITEM_REACHED 0 once.
- GCS failsafe (FS_GCS_ENABLE, default off) then FS_ACTION after FS_TIMEOUT.
- EKF failsafe (ekf_check): armed, two test ratios over FS_EKF_THRESH or no position for
  1 s -> "EKF variance", and in a position mode FS_EKF_ACTION 1 HOLD / 2 report ("EKF
  failsafe"), "EKF failsafe cleared" after. Battery BATT_FS_*_ACT: 1 RTL, 2 Hold,
  3/4 SmartRTL (none here: RTL or Hold), 5 disarm.
- MANUAL_CONTROL y steering, z throttle (both -1000..1000), from the GCS system id.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind, Demand, SensorFrame
from sitl.mavlink import arming as arm
from sitl.mavlink import commands as cmds
from sitl.mavlink import telemetry as tm
from sitl.mavlink import telemetry_builder as tb
from sitl.mavlink.autopilot import SimAutopilot
from sitl.mavlink.failsafes import SEVERITY_INFO, SEVERITY_WARNING, RoverEkfFailsafe, RoverGcsFailsafe
from sitl.mavlink.mission_run import MissionRun
from sitl.mavlink.navigation import Aiding
from sitl.mavlink.modes import (
    CUSTOM_MODE_ENABLED, GUIDED_ENABLED, MANUAL_INPUT_ENABLED, ROVER_AUTO, ROVER_GUIDED, ROVER_HOLD,
    ROVER_INITIALISING, ROVER_LOITER, ROVER_MANUAL, ROVER_MODES, ROVER_RTL, SAFETY_ARMED, ModeSpec,
)  # fmt: skip
from sitl.mavlink.param_defaults import ardurover_params
from sitl.mavlink.params import ParamSpec
from sitl.mavlink.targets import GuidedTarget, rover_global_int, rover_local_ned

MAV_TYPE_GROUND_ROVER = 10
MAV_TYPE_SURFACE_BOAT = 11
FRAME_CLASS_BOAT = 2
GUIDED_TARGET_TIMEOUT_S = 3.0
SEVERITY_NOTICE = 5
INT16_MAX = 32767
_MIS_DONE_MODES = {0: ROVER_HOLD, 1: ROVER_LOITER, 3: ROVER_MANUAL}
ROVER_DOCK = 8
HOME_MINCHANGE_M = 0.5  # Rover defines.h DISTANCE_HOME_MINCHANGE
# Rover's FailsafeAction (BATT_FS_*_ACT) and their priority, most urgent first (Rover.h)
BATT_FS_NONE, BATT_FS_RTL, BATT_FS_HOLD, BATT_FS_SMARTRTL, BATT_FS_SMARTRTL_HOLD, BATT_FS_TERMINATE = 0, 1, 2, 3, 4, 5


def _clamp(value: float) -> float:
    return max(-1.0, min(1.0, value))


class ArduRoverAutopilot(SimAutopilot):
    """BlueBoat on ArduRover. See ``SimAutopilot`` for the constructor and ``update``."""

    FIRMWARE_NAME = "ArduRover"
    VERSION = (4, 5, 7)
    MODES = ROVER_MODES
    BOOT_MODE = ROVER_INITIALISING
    BATTERY_FS_PRIORITIES = (BATT_FS_TERMINATE, BATT_FS_RTL, BATT_FS_SMARTRTL_HOLD, BATT_FS_SMARTRTL, BATT_FS_HOLD, BATT_FS_NONE)
    TELEMETRY_IDS = (
        tb.MSG_SYS_STATUS, tb.MSG_SYSTEM_TIME, tb.MSG_GPS_RAW_INT, tb.MSG_RAW_IMU, tb.MSG_SCALED_IMU2,
        tb.MSG_SCALED_PRESSURE, tb.MSG_ATTITUDE, tb.MSG_LOCAL_POSITION_NED, tb.MSG_GLOBAL_POSITION_INT,
        tb.MSG_MISSION_CURRENT, tb.MSG_VFR_HUD, tb.MSG_POSITION_TARGET_GLOBAL_INT, tb.MSG_POSITION_TARGET_LOCAL_NED,
        tb.MSG_BATTERY_STATUS, tb.MSG_SIMSTATE, tb.MSG_SIM_STATE, tb.MSG_EKF_STATUS_REPORT,
    )  # fmt: skip

    # ------------------------------------------------------------------ identity

    def _param_specs(self, system_id: int) -> list[ParamSpec]:
        return ardurover_params(system_id)

    def is_boat(self) -> bool:
        """FRAME_CLASS is Boat (read live, as Rover::is_boat does)."""
        return self.params.get_int("FRAME_CLASS") == FRAME_CLASS_BOAT

    def mav_type(self) -> int:
        return MAV_TYPE_SURFACE_BOAT if self.is_boat() else MAV_TYPE_GROUND_ROVER

    def base_mode(self) -> int:
        spec = self.MODES[self._mode]
        mode = CUSTOM_MODE_ENABLED
        if spec.manual_input or (self.params.get_int("STICK_MIXING") > 0 and self._mode != ROVER_INITIALISING):
            mode |= MANUAL_INPUT_ENABLED
        if spec.autopilot:
            mode |= GUIDED_ENABLED
        if self._armed and self._mode != ROVER_INITIALISING:
            mode |= SAFETY_ARMED
        return mode

    def system_status(self) -> int:
        if self._gcs_fs.triggered or self._ekf_fs.active or self._battery_fs.level:
            return 5  # CRITICAL
        if self._mode == ROVER_INITIALISING:
            return 2  # CALIBRATING
        if self._mode == ROVER_HOLD:
            return 3  # STANDBY
        return 4  # ACTIVE, even when disarmed

    def _on_boot(self) -> None:
        self._gcs_fs = RoverGcsFailsafe()
        self._ekf_fs = RoverEkfFailsafe()
        self._gps_detected = False
        self._gps_time_valid = False
        self._wp_reached_sent = False

    # ------------------------------------------------------------------ navigation

    def _aiding_start_delay_s(self) -> float:
        return self.options.gps_origin_delay_s

    def _sensor_view(self, sensors: SensorFrame) -> SensorFrame:
        """Until ``gps_fix_s`` after boot the receiver has no fix yet."""
        if sensors.gps is not None and self._uptime_s < self.options.gps_fix_s:
            return replace(sensors, gps=None)
        return sensors

    def _update_navigation(self) -> None:
        now = self._now or 0.0
        nav = self.nav
        if self._mode == ROVER_INITIALISING and self._uptime_s >= self.options.initialising_s:
            initial = self.params.get_int("INITIAL_MODE")
            self._mode = initial if initial in self.MODES and self.MODES[initial].simulated else ROVER_MANUAL
            self._hold_ned = np.asarray(self._state.position_ned, dtype=float).copy()
            self._broadcast(self._heartbeat())
        if not self._gps_detected and self._uptime_s >= self.options.gps_detect_s:
            self._gps_detected = True
            self.send_text(SEVERITY_INFO, "GPS 1: detected as u-blox at 230400 baud")
        gps = self._sensors.gps
        has_fix = gps is not None and gps.fix_type >= 3
        if has_fix:
            self._gps_time_valid = True
        change = nav.aiding.update(now, has_fix, nav.started and nav.aligned)
        if change is Aiding.AIDING:
            self._send_texts(self._boot_seq.each_lane("EKF3 IMU{} is using GPS"))
            if nav.origin is None and gps is not None:
                self._set_origin(GeoPoint(gps.lat_deg, gps.lon_deg, gps.alt_m))
        elif change is Aiding.NONE:
            self._send_texts(self._boot_seq.each_lane("EKF3 IMU{} stopped aiding"))
        self._update_home()

    def _update_home(self) -> None:
        """Rover::update_home: the first position sets home; while disarmed (and unless a
        DO_SET_HOME locked it) home follows the vehicle once it is DISTANCE_HOME_MINCHANGE
        away, each time writing the mission's home item back (step boat.mission.download_empty)."""
        nav = self.nav
        if not nav.position_ok() or nav.ekf is None:
            return
        if nav.home is not None:
            if self._armed or self._home_locked:
                return
            home_ned = nav.ekf.geodetic_to_sim(nav.home)
            if float(np.hypot(*(np.asarray(self._state.position_ned)[:2] - home_ned[:2]))) < HOME_MINCHANGE_M:
                return
        where = nav.location(self._state.position_ned)
        if where is not None:
            self._set_home(where)

    def _accepts_external_origin(self) -> bool:
        return self.params.get_int("EK3_SRC1_POSXY") != 3

    def _unix_time_us(self) -> int:
        if not self._gps_time_valid:
            return 0
        return int((self.options.unix_time_at_zero_s + (self._now or 0.0)) * 1e6)

    def _build_firmware(self, msg_id: int) -> Any:
        if msg_id == tb.MSG_GPS_RAW_INT:
            return tm.gps_raw_int(self._unix_time_us(), self._sensors.gps)
        return None

    def _sensor_masks(self) -> tuple[int, int]:
        present, healthy = super()._sensor_masks()
        gps = self._sensors.gps
        present |= tm.SENSOR_GPS
        healthy |= tm.SENSOR_GPS if gps is not None and gps.fix_type >= 3 else 0
        return present, healthy

    # ------------------------------------------------------------------ modes and arming

    def _mode_refusal(self, spec: ModeSpec) -> list[tuple[int, str]] | None:
        failed = [(SEVERITY_WARNING, "Flight mode change failed")]
        if self._mode == ROVER_INITIALISING or spec.number == ROVER_INITIALISING:
            return []
        if spec.number == ROVER_DOCK:
            return [(SEVERITY_NOTICE, "Dock: target not acquired"), *failed]  # ModeDock::_enter: no precland target
        if not spec.simulated:
            return failed
        # Mode::enter checks the position only when armed ("allow switching to any mode if
        # disarmed. We rely on the arming check"); disarmed, only a mode's own _enter can
        # refuse: LOITER needs a location to stop at (AR_WPNav::get_stopping_location)
        needs_position = self._armed or spec.number == ROVER_LOITER
        if spec.requires_position and needs_position and not self.nav.position_ok():
            return failed
        if spec.number == ROVER_AUTO and len(self.mission.items) <= 1:
            return [(SEVERITY_NOTICE, "No Mission. Can't set AUTO."), *failed]
        if spec.number == ROVER_RTL and self.nav.home is None:
            return failed
        return None

    def _on_mode_entered(self, spec: ModeSpec) -> None:
        self._wp_reached_sent = False
        if spec.number == ROVER_AUTO and self._mission_run.complete:
            self._mission_run = MissionRun()

    def _in_auto(self) -> bool:
        return self._mode == ROVER_AUTO

    def _prearm_failures(self) -> list[tuple[int, str]]:
        ahrs = self._boot_seq.prearm_failure()
        failures: list[tuple[int, str]] = [ahrs] if ahrs is not None else []
        gps = self._sensors.gps
        if gps is None or gps.fix_type < 3:
            failures.append((arm.CHECK_GPS, "GPS 1: Bad fix"))
        elif self.nav.home is None:
            failures.append((arm.CHECK_GPS, "AHRS: waiting for home"))
        spec = self.MODES[self._mode]
        if spec.requires_position and not self.nav.position_ok():
            failures.append((0, "Need Position Estimate"))  # gps_checks report whatever ARMING_CHECK says
        if self.params.get("WP_SPEED") <= 0.0:
            failures.append((arm.CHECK_PARAMETERS, "WP_SPEED too low"))
        return failures

    def _arm_text(self) -> str:
        return "Throttle armed"

    def _disarm_text(self) -> str:
        return "Throttle disarmed"

    def _on_disarmed(self) -> None:
        if self._mode != ROVER_AUTO:
            self._mission_run = MissionRun()  # Rover resets the mission on disarm outside AUTO

    def _speed_limit_m_s(self) -> float | None:
        if self._speed_override_m_s is not None:
            return self._speed_override_m_s
        return max(0.05, self.params.get("WP_SPEED"))

    def _mission_reached_radius_m(self) -> float:
        return max(0.1, self.params.get("WP_RADIUS"))

    def _mission_reached_text(self, seq: int, distance_m: float) -> None:
        self.send_text(SEVERITY_INFO, f"Reached waypoint #{seq} dist {int(round(distance_m))}m")

    def _mission_done(self) -> None:
        self._set_mode(_MIS_DONE_MODES.get(self.params.get_int("MIS_DONE_BEHAVE"), ROVER_HOLD))

    def _target_position_ned(self) -> np.ndarray | None:
        """Rover reports its WP destination and, in a boat's loiter, the loiter point."""
        if self._armed and self._last_demand.kind is ControlKind.HOLD_POSITION:
            return self._hold_ned
        return super()._target_position_ned()

    def _mode_demand(self, spec: ModeSpec) -> Demand:
        demand = super()._mode_demand(spec)
        if spec.number == ROVER_RTL and self.nav.home is not None and self.nav.ekf is not None:
            target = self.nav.ekf.geodetic_to_sim(self.nav.home)
            target[2] = float(self._state.position_ned[2])
            demand.kind, demand.target_position_ned = ControlKind.POSITION, target
        if spec.number in (ROVER_GUIDED, ROVER_LOITER) and not self.is_boat():
            demand.kind = ControlKind.STOP  # rovers stop where boats loiter
        return demand

    # ------------------------------------------------------------------ failsafes

    def _run_failsafes(self) -> None:
        now = self._now or 0.0
        p = self.params
        rc_timeout = p.get("RC_OVERRIDE_TIME")
        if self._manual_time_s is not None and rc_timeout > 0 and now - self._manual_time_s > rc_timeout:
            self._manual = (0.0, 0.0, 0.0, 0.0)
        self._apply(self._gcs_fs.update(
            now, self._gcs_last_seen_s,
            enable=p.get_int("FS_GCS_ENABLE"), gcs_timeout_s=p.get("FS_GCS_TIMEOUT"),
            fs_timeout_s=p.get("FS_TIMEOUT"), fs_action=p.get_int("FS_ACTION"),
            fs_options=p.get_int("FS_OPTIONS"), mode=self._mode, radio_check=p.get_int("FS_THR_ENABLE") != 0,
        ))  # fmt: skip
        if not self._slow_checks_due():
            return
        velocity, position, compass = self._test_ratios()
        self._apply(self._ekf_fs.update(
            now, armed=self._armed, has_origin=self.nav.origin is not None, thresh=p.get("FS_EKF_THRESH"),
            action=p.get_int("FS_EKF_ACTION"), velocity_ratio=velocity, position_ratio=position, compass_ratio=compass,
            position_ok=self.nav.horizontal_ok, mode_requires_position=self.MODES[self._mode].requires_position,
        ))  # fmt: skip
        self._check_battery()

    def _battery_action(self, action: int) -> None:
        """Rover::handle_battery_failsafe: RTL, Hold, SmartRTL (none here: RTL, then Hold), Terminate."""
        if action in (BATT_FS_RTL, BATT_FS_SMARTRTL):
            if not self._set_mode(ROVER_RTL):
                self._set_mode(ROVER_HOLD)
        elif action in (BATT_FS_HOLD, BATT_FS_SMARTRTL_HOLD):
            self._set_mode(ROVER_HOLD)
        elif action == BATT_FS_TERMINATE:
            self._disarm()

    # ------------------------------------------------------------------ pilot input

    def _handle_manual_control(self, msg: Any) -> None:
        """GCS_MAVLINK_Rover::handle_manual_control_axes: y steering, z throttle, -1000..1000."""
        steering = 0.0 if msg.y == INT16_MAX else _clamp(msg.y / 1000.0)
        throttle = 0.0 if msg.z == INT16_MAX else _clamp(msg.z / 1000.0)
        self._manual = (throttle, 0.0, 0.0, steering)

    def _handle_rc_override(self, msg: Any) -> None:
        """RC_CHANNELS_OVERRIDE: ch1 steering, ch3 throttle (PWM 1000..2000)."""

        def axis(raw: int, current: float) -> float:
            if raw == 65535:
                return current
            if raw == 0:
                return 0.0
            return _clamp((raw - 1500) / 500.0)

        throttle, lateral, down, steering = self._manual
        self._manual = (axis(msg.chan3_raw, throttle), lateral, down, axis(msg.chan1_raw, steering))

    # ------------------------------------------------------------------ GUIDED targets

    def _accept_target(self, result: Any) -> None:
        if result.statustext:
            self.send_text(SEVERITY_WARNING, result.statustext)
        if result.target is not None:
            self._guided, self._guided_time_s = result.target, self._now or 0.0
            self._wp_reached_sent = False

    def _handle_target_local(self, msg: Any) -> None:
        if self._mode != ROVER_GUIDED:
            return
        self._accept_target(rover_local_ned(msg, self._pose(), self.nav.ekf, speed_max_m_s=self._speed_limit_m_s() or 2.0))

    def _handle_target_global(self, msg: Any) -> None:
        if self._mode != ROVER_GUIDED:
            return
        self._accept_target(rover_global_int(msg, self._pose(), self.nav.ekf, speed_max_m_s=self._speed_limit_m_s() or 2.0))

    def _update_guidance(self) -> None:
        g = self._guided
        if g is None or self._mode != ROVER_GUIDED:
            return
        now = self._now or 0.0
        if g.times_out and now - self._guided_time_s > GUIDED_TARGET_TIMEOUT_S:
            self.send_text(SEVERITY_WARNING, "target not received last 3secs, stopping")
            self._guided = None
            self._hold_ned = np.asarray(self._state.position_ned, dtype=float).copy()
            return
        if g.kind is ControlKind.POSITION and g.position_ned is not None and not self._wp_reached_sent:
            here, target = self._state.position_ned, g.position_ned
            off_n, off_e = float(here[0]) - float(target[0]), float(here[1]) - float(target[1])  # per step: no arrays
            if float(np.hypot(off_n, off_e)) <= self._mission_reached_radius_m():
                self._wp_reached_sent = True
                self._broadcast(mavlink2.MAVLink_mission_item_reached_message(0))

    # ------------------------------------------------------------------ commands

    def _firmware_command(self, cmd: cmds.Command) -> int | None:
        p = cmd.params
        c = cmd.command
        if c == cmds.CMD_DO_CHANGE_SPEED:
            if p[0] in (2.0, 3.0) or not 0.0 <= p[0] <= 3.0:
                return cmds.DENIED
            if not (math.isfinite(p[1]) and p[1] > 0.0) or not self.MODES[self._mode].autopilot:
                return cmds.FAILED
            self._speed_override_m_s = p[1]
            return cmds.ACCEPTED
        if c == cmds.CMD_DO_REPOSITION:
            return self._do_reposition(cmd)
        if c == cmds.CMD_MISSION_START:
            if p[0] != 0.0 or p[1] != 0.0:
                return cmds.DENIED
            return cmds.ACCEPTED if self._set_mode(ROVER_AUTO) else cmds.FAILED
        if c == cmds.CMD_NAV_RETURN_TO_LAUNCH:
            return cmds.ACCEPTED if self._set_mode(ROVER_RTL) else cmds.FAILED
        return None

    def _do_reposition(self, cmd: cmds.Command) -> int:
        change_mode = math.isfinite(cmd.params[1]) and int(cmd.params[1]) & 1
        if self._mode != ROVER_GUIDED and not change_mode:
            return cmds.DENIED
        location = cmd.location()
        if location is None or (location[0] == 0.0 and location[1] == 0.0):
            return cmds.DENIED
        if self.nav.ekf is None or (self._mode != ROVER_GUIDED and not self._set_mode(ROVER_GUIDED)):
            return cmds.FAILED
        target = self.nav.ekf.geodetic_to_sim(GeoPoint(location[0], location[1], self.nav.ekf.origin.alt_m))
        target[2] = float(self._state.position_ned[2])
        if math.isfinite(cmd.params[0]) and cmd.params[0] > 0.0:
            self._speed_override_m_s = cmd.params[0]
        self._guided = GuidedTarget(ControlKind.POSITION, position_ned=target)
        self._guided_time_s = self._now or 0.0
        self._wp_reached_sent = False
        return cmds.ACCEPTED
