"""ArduSub on a BlueROV2 (vectored frame, Bar30, DVL through BlueOS), as seen on MAVLink.

What differs from the common layer (sources: ``ArduSub/GCS_MAVLink_Sub.cpp``,
``mode.cpp``, ``mode_guided.cpp``, ``failsafe.cpp``, ``AP_Arming_Sub.cpp``, ``Sub.cpp``):

- HEARTBEAT type SUBMARINE, boot mode MANUAL, base_mode STABILIZE|MANUAL_INPUT|CUSTOM
  (+GUIDED in POSHOLD/GUIDED/AUTO/CIRCLE), system_status CRITICAL on any failsafe.
- Position modes need an EKF origin: without GPS it comes from SET_GPS_GLOBAL_ORIGIN
  (once per boot) or ORIGIN_LAT/LON/ALT at arming; the DVL provides the position.
- Arming without any origin arms the motors but answers FAILED with "PreArm: No world
  position, check ORIGIN_* parameters" (the firmware's order of operations, 4.5+).
- Pilot-input failsafe as on hardware (compiled out of ArduPilot's own SITL): no
  MANUAL_CONTROL / RC override from the GCS system id for FS_PILOT_TIMEOUT -> "Lost
  manual control", neutral sticks, disarm (FS_PILOT_INPUT 2). Stricter than the
  firmware in one point: the failsafe re-arms at arming, so arming with stale pilot
  input disarms within FS_PILOT_TIMEOUT even if the loss began while disarmed.
- GCS failsafe FS_GCS_ENABLE (default 2 disarm) once a GCS heartbeat was seen.
- Leak failsafe FS_LEAK_ENABLE (1 warn "Leak Detected" every 20 s, 2 surface if armed),
  EKF failsafe FS_EKF_ACTION / FS_EKF_THRESH ("EKF bad" after 2 s of a compass or
  velocity test ratio over the threshold; 2 disarms), battery BATT_FS_LOW_ACT /
  BATT_FS_CRT_ACT (1 warn, 2 disarm, 3 surface).
- GUIDED targets per ``targets.sub_local_ned`` / ``sub_global_int``; velocity parts
  lapse after 3 s; ALT_HOLD takes a depth from SET_POSITION_TARGET_GLOBAL_INT.alt.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind, Demand
from sitl.mavlink import arming as arm
from sitl.mavlink import commands as cmds
from sitl.mavlink import telemetry as tm
from sitl.mavlink import telemetry_builder as tb
from sitl.mavlink.autopilot import SimAutopilot
from sitl.mavlink.failsafes import (
    SEVERITY_INFO, SEVERITY_WARNING, LeakFailsafe, PilotInputFailsafe, SubEkfFailsafe, SubGcsFailsafe,
)  # fmt: skip
from sitl.mavlink.frames import valid_lat_lon
from sitl.mavlink.mission_run import MissionRun
from sitl.mavlink.navigation import Aiding
from sitl.mavlink.modes import (
    CUSTOM_MODE_ENABLED, GUIDED_ENABLED, MANUAL_INPUT_ENABLED, SAFETY_ARMED, STABILIZE_ENABLED, SUB_ALT_HOLD,
    SUB_AUTO, SUB_GUIDED, SUB_MANUAL, SUB_MODES, SUB_POSHOLD, SUB_SURFACE, ModeSpec,
)  # fmt: skip
from sitl.mavlink.param_defaults import ardusub_params
from sitl.mavlink.params import ParamSpec
from sitl.mavlink.targets import GuidedTarget, sub_global_int, sub_local_ned

MAV_TYPE_SUBMARINE = 12
GUIDED_VELOCITY_TIMEOUT_S = 3.0  # GUIDED_POSVEL_TIMEOUT_MS
INT16_MAX = 32767
_FRAME_NAMES = {0: "BLUEROV1", 1: "VECTORED", 2: "VECTORED_6DOF", 3: "VECTORED_6DOF_90", 4: "SIMPLEROV_3",
                5: "SIMPLEROV_4", 6: "SIMPLEROV_5", 7: "CUSTOM"}  # fmt: skip
# EK3_SRC1_POSXY sources
SRC_GPS = 3
SRC_EXTNAV = 6
# Sub's BATT_FS_*_ACT (Failsafe_Action) and their priority, most urgent first (Sub.h)
BATT_FS_NONE, BATT_FS_WARN, BATT_FS_DISARM, BATT_FS_SURFACE = 0, 1, 2, 3
SURFACED_HYSTERESIS_M = 0.05  # surface_bottom_detector.cpp: "a 5cm buffer so it doesn't trigger too often"


def _axis(value: int, neutral: int = 0) -> float:
    return 0.0 if value == INT16_MAX else float(value - neutral)


def _clamp(value: float) -> float:
    return max(-1.0, min(1.0, value))


class ArduSubAutopilot(SimAutopilot):
    """BlueROV2 on ArduSub. See ``SimAutopilot`` for the constructor and ``update``."""

    FIRMWARE_NAME = "ArduSub"
    VERSION = (4, 5, 7)
    MODES = SUB_MODES
    BOOT_MODE = SUB_MANUAL
    TELEMETRY_IDS = (
        tb.MSG_SYS_STATUS, tb.MSG_SYSTEM_TIME, tb.MSG_RAW_IMU, tb.MSG_SCALED_IMU2, tb.MSG_SCALED_PRESSURE,
        tb.MSG_SCALED_PRESSURE2, tb.MSG_ATTITUDE, tb.MSG_LOCAL_POSITION_NED, tb.MSG_GLOBAL_POSITION_INT,
        tb.MSG_MISSION_CURRENT, tb.MSG_VFR_HUD, tb.MSG_POSITION_TARGET_GLOBAL_INT, tb.MSG_POSITION_TARGET_LOCAL_NED,
        tb.MSG_BATTERY_STATUS, tb.MSG_SIMSTATE, tb.MSG_SIM_STATE, tb.MSG_EKF_STATUS_REPORT,
    )  # fmt: skip
    CAPABILITIES = SimAutopilot.CAPABILITIES | 2048  # + FLIGHT_TERMINATION
    BATTERY_FS_PRIORITIES = (BATT_FS_DISARM, BATT_FS_SURFACE, BATT_FS_WARN, BATT_FS_NONE)
    _at_surface = False  # ap.at_surface (only updated while armed)
    _guidance_time_s: float | None = None  # when _update_guidance last ran

    # ------------------------------------------------------------------ identity

    def _param_specs(self, system_id: int) -> list[ParamSpec]:
        return ardusub_params(system_id)

    def mav_type(self) -> int:
        return MAV_TYPE_SUBMARINE

    def base_mode(self) -> int:
        mode = STABILIZE_ENABLED | MANUAL_INPUT_ENABLED | CUSTOM_MODE_ENABLED
        if self.MODES[self._mode].autopilot:
            mode |= GUIDED_ENABLED
        if self._armed:
            mode |= SAFETY_ARMED
        return mode

    def system_status(self) -> int:
        if self._pilot_fs.active or self._gcs_fs.active or self._leak_fs.active or self._ekf_fs.active or self._battery_fs.level:
            return 5  # MAV_STATE_CRITICAL
        return 4 if self._armed else 3  # ACTIVE / STANDBY

    def _banner(self) -> list[tuple[int, str]]:
        frame = _FRAME_NAMES.get(self.params.get_int("FRAME_CONFIG"), "UNKNOWN")
        return [*super()._banner(), (SEVERITY_INFO, f"Frame: {frame}")]

    def _on_boot(self) -> None:
        self._pilot_fs = PilotInputFailsafe()
        self._gcs_fs = SubGcsFailsafe(self._boot_s)
        self._leak_fs = LeakFailsafe()
        self._ekf_fs = SubEkfFailsafe(self._boot_s)
        self._depth_target_m: float | None = None
        self._yaw_target_rad: float | None = None

    # ------------------------------------------------------------------ navigation

    def _aiding_start_delay_s(self) -> float:
        return self.options.extnav_delay_s

    def _update_navigation(self) -> None:
        now = self._now or 0.0
        nav = self.nav
        source = self.params.get_int("EK3_SRC1_POSXY")
        sensors = self._sensors
        if source == SRC_EXTNAV:
            fresh = sensors.dvl is not None and sensors.dvl.valid
        elif source == SRC_GPS:
            fresh = sensors.gps is not None and sensors.gps.fix_type >= 3
        else:
            fresh = False
        change = nav.aiding.update(now, fresh, nav.started and nav.aligned)
        if change is Aiding.AIDING:
            what = "external nav data" if source == SRC_EXTNAV else "GPS"
            self._send_texts(self._boot_seq.each_lane("EKF3 IMU{} is using " + what))
        elif change is Aiding.NONE:
            self._send_texts(self._boot_seq.each_lane("EKF3 IMU{} stopped aiding"))
        if source == SRC_GPS and nav.origin is None and nav.horizontal_ok and sensors.gps is not None:
            gps = sensors.gps
            self._set_origin(GeoPoint(gps.lat_deg, gps.lon_deg, gps.alt_m))
        if nav.home is None and nav.position_ok():
            where = nav.location(self._state.position_ned)
            if where is not None:
                self._set_home(where)

    def _accepts_external_origin(self) -> bool:
        return self.params.get_int("EK3_SRC1_POSXY") != SRC_GPS  # EKF3 refuses while configured for GPS

    def _alt_msl_m(self) -> float:
        if self.nav.origin is None:
            return 0.0  # Sub::get_alt_msl without an origin
        return self.nav.origin.alt_m - float(self._state.position_ned[2])

    def _relative_alt_m(self) -> float:
        down = float(self._state.position_ned[2])
        if self.nav.origin is None or self.nav.home is None:
            return -down
        return self._alt_msl_m() - self.nav.home.alt_m

    def _board_pressure_pa(self) -> float:
        return tb.BOARD_PRESSURE_PA

    def _build_firmware(self, msg_id: int) -> Any:
        if msg_id == tb.MSG_SCALED_PRESSURE2:  # the Bar30 is baro instance 1
            return tm.scaled_pressure(self.time_boot_ms, self._sensors.pressure_pa, self._sensors.temperature_c, instance=1)
        return None

    # ------------------------------------------------------------------ modes and arming

    def _mode_refusal(self, spec: ModeSpec) -> list[tuple[int, str]] | None:
        if spec.requires_position and not self.nav.position_ok():
            return [(SEVERITY_WARNING, f"Mode change failed: {spec.name} requires position")]
        if not spec.simulated or (spec.number == SUB_AUTO and len(self.mission.items) < 2):
            return [(SEVERITY_WARNING, f"Flight mode change failed {spec.name}")]
        return None

    def _on_mode_entered(self, spec: ModeSpec) -> None:
        self._depth_target_m = None
        self._yaw_target_rad = None
        if spec.number == SUB_AUTO and self._mission_run.complete:
            self._mission_run = MissionRun()

    def _in_auto(self) -> bool:
        return self._mode == SUB_AUTO

    def _prearm_failures(self) -> list[tuple[int, str]]:
        ahrs = self._boot_seq.prearm_failure()
        return [ahrs] if ahrs is not None else []

    def _on_armed(self) -> None:
        self._pilot_fs.active = False  # see module docstring: the failsafe re-arms at arming

    def _after_arm(self) -> bool:
        """AP_Arming_Sub::arm's tail: ensure_ekf_origin, else 'No world position'."""
        if self.nav.origin is not None:
            return True
        if self.params.get_int("GPS_TYPE") == 0:
            lat, lon = self.params.get("ORIGIN_LAT"), self.params.get("ORIGIN_LON")
            if lat == 0.0 or lon == 0.0:
                self.send_text(SEVERITY_WARNING, "Backup location parameters are missing or zero")
            elif valid_lat_lon(lat, lon):
                self._set_origin(GeoPoint(lat, lon, self.params.get("ORIGIN_ALT")))
                return True
        self.send_text(SEVERITY_WARNING, "Compass performance degraded")
        if self._check_enabled(arm.CHECK_PARAMETERS):
            self._report_check(arm.CHECK_PARAMETERS, "No world position, check ORIGIN_* parameters", prefix="PreArm")
            return False
        return True

    def _speed_limit_m_s(self) -> float | None:
        if self._speed_override_m_s is not None:
            return self._speed_override_m_s
        return max(0.05, self.params.get("WPNAV_SPEED") / 100.0)

    def _mission_reached_radius_m(self) -> float:
        return max(0.05, self.params.get("WPNAV_RADIUS") / 100.0)

    # ------------------------------------------------------------------ failsafes

    def _run_failsafes(self) -> None:
        now = self._now or 0.0
        p = self.params
        rc_timeout = p.get("RC_OVERRIDE_TIME")
        if self._manual_time_s is not None and rc_timeout > 0 and now - self._manual_time_s > rc_timeout:
            self._manual = (0.0, 0.0, 0.0, 0.0)  # overrides lapse to "no input"
        last_input = self._manual_time_s if self._manual_time_s is not None else self._boot_s
        self._apply(self._pilot_fs.update(now, last_input, action=p.get_int("FS_PILOT_INPUT"), timeout_s=p.get("FS_PILOT_TIMEOUT")))
        self._apply(self._gcs_fs.update(
            now, self._gcs_last_seen_s, action=p.get_int("FS_GCS_ENABLE"),
            timeout_s=p.get("FS_GCS_TIMEOUT"), armed=self._armed, gcs_sysid=self._gcs_sysid(),
        ))  # fmt: skip
        if not self._slow_checks_due():
            return
        self._apply(self._leak_fs.update(now, leaking=self._leak, action=p.get_int("FS_LEAK_ENABLE"), armed=self._armed))
        velocity, _position, compass = self._test_ratios()
        self._apply(self._ekf_fs.update(
            now, action=p.get_int("FS_EKF_ACTION"), thresh=p.get("FS_EKF_THRESH"), velocity_ratio=velocity, compass_ratio=compass,
        ))  # fmt: skip
        self._check_battery()

    def _battery_action(self, action: int) -> None:
        """Sub::handle_battery_failsafe: 3 surface, 2 disarm, 1 warn / 0 none (the text is enough)."""
        if action == BATT_FS_SURFACE:
            self._set_mode(SUB_SURFACE)
        elif action == BATT_FS_DISARM:
            self._disarm()

    # ------------------------------------------------------------------ pilot input

    def _gain(self) -> float:
        low, high = self.params.get("JS_GAIN_MIN"), self.params.get("JS_GAIN_MAX")
        return min(max(self.params.get("JS_GAIN_DEFAULT"), low), high)

    def _handle_manual_control(self, msg: Any) -> None:
        """joystick.cpp: x/y/r +-1000 and z 0..1000 (500 neutral), scaled by the pilot gain."""
        gain = self._gain()
        forward = _clamp(_axis(msg.x) / 1000.0 * gain)
        lateral = _clamp(_axis(msg.y) / 1000.0 * gain)
        climb = _clamp((_axis(msg.z, 500) if msg.z != INT16_MAX else 0.0) / 500.0 * gain)
        yaw = _clamp(_axis(msg.r) / 1000.0 * gain)
        self._manual = (forward, lateral, -climb, yaw)

    def _handle_rc_override(self, msg: Any) -> None:
        """RC_CHANNELS_OVERRIDE: ch3 throttle, ch4 yaw, ch5 forward, ch6 lateral (PWM 1100..1900)."""

        def axis(raw: int, current: float, sign: float = 1.0) -> float:
            if raw == 65535:
                return current  # "ignore this channel"
            if raw == 0:
                return 0.0  # released
            return _clamp(sign * (raw - 1500) / 400.0)

        fwd, lat, down, yaw = self._manual
        self._manual = (
            axis(msg.chan5_raw, fwd), axis(msg.chan6_raw, lat), axis(msg.chan3_raw, down, -1.0), axis(msg.chan4_raw, yaw)
        )

    # ------------------------------------------------------------------ GUIDED targets

    def _handle_target_local(self, msg: Any) -> None:
        if self._mode != SUB_GUIDED or not self._armed:
            return  # dropped; disarmed guided controllers are reset every loop
        result = sub_local_ned(msg, self._pose(), self.nav.ekf)
        if result.target is not None:
            self._guided, self._guided_time_s = result.target, self._now or 0.0
            self._target_seq += 1

    def _handle_target_global(self, msg: Any) -> None:
        if self._mode == SUB_ALT_HOLD:
            result = sub_global_int(msg, self._pose(), self.nav.ekf, self.nav.home, alt_hold=True)
            if result.depth_m is not None:
                self._depth_target_m = result.depth_m
            return
        if self._mode != SUB_GUIDED or not self._armed:
            return
        result = sub_global_int(msg, self._pose(), self.nav.ekf, self.nav.home, alt_hold=False)
        if result.target is not None:
            self._guided, self._guided_time_s = result.target, self._now or 0.0
            self._target_seq += 1

    def _update_guidance(self) -> None:
        self._surface_check()
        now = self._now or 0.0
        last, self._guidance_time_s = self._guidance_time_s, now
        g = self._guided
        if g is None or not g.times_out:
            return
        if now - self._guided_time_s > GUIDED_VELOCITY_TIMEOUT_S:
            g.velocity_ned = np.zeros(3)  # velocity zeroed; a posvel target keeps its position
            g.times_out = False
            return
        if g.kind is ControlKind.POSVEL and g.position_ned is not None and g.velocity_ned is not None and last is not None:
            # ModeGuided::guided_posvel_control_run moves the position target on by velocity * dt,
            # and AC_PosControl::input_pos_vel_accel_NE/U_cm, which take it by reference, once
            # more: until the velocity lapses the target runs ahead at twice the velocity sent
            # (real ArduSub 4.7 flies a 2 m, 0.3 m/s target sent once 3.9 m; step sub.guided.local_ned.posvel)
            g.position_ned = np.asarray(g.position_ned, dtype=float) + 2.0 * np.asarray(g.velocity_ned) * (now - last)

    def _surface_check(self) -> None:
        """Sub::update_surface_and_bottom_detector + ModeSurface::run: armed in SURFACE, once the
        depth is above SURFACE_DEPTH (5 cm more once surfaced), the sub holds depth in ALT_HOLD."""
        if not self._armed:
            self._at_surface = False
            return
        surface_m = self.params.get("SURFACE_DEPTH") / 100.0  # cm, negative: "up" from the zero
        up_m = -float(self._state.position_ned[2])
        self._at_surface = up_m > surface_m - (SURFACED_HYSTERESIS_M if self._at_surface else 0.0)
        if self._at_surface and self._mode == SUB_SURFACE:
            self._set_mode(SUB_ALT_HOLD)

    def _mode_demand(self, spec: ModeSpec) -> Demand:
        demand = super()._mode_demand(spec)
        if spec.number == SUB_ALT_HOLD:
            demand.depth_target_m = self._depth_target_m
        return demand

    def _compute_demand(self) -> Demand:
        demand = super()._compute_demand()
        if demand.armed and self._yaw_target_rad is not None and self._mode in (SUB_GUIDED, SUB_AUTO):
            if demand.target_yaw_rad is None and demand.target_yaw_rate_rad_s is None:
                demand.target_yaw_rad = self._yaw_target_rad
        return demand

    # ------------------------------------------------------------------ commands

    def _firmware_command(self, cmd: cmds.Command) -> int | None:
        p = cmd.params
        c = cmd.command
        if c == cmds.CMD_DO_REPOSITION:
            return self._do_reposition(cmd)
        if c == cmds.CMD_CONDITION_YAW:
            if not (0.0 <= p[0] <= 360.0) or p[3] not in (0.0, 1.0):
                return cmds.DENIED
            heading = math.radians(p[0])
            if p[3] == 1.0:
                direction = -1.0 if p[2] < 0 else 1.0
                heading = float(self._state.attitude_rpy_rad[2]) + direction * heading
            self._yaw_target_rad = math.atan2(math.sin(heading), math.cos(heading))
            return cmds.ACCEPTED
        if c == cmds.CMD_DO_CHANGE_SPEED:
            if p[0] in (2.0, 3.0) or not 0.0 <= p[0] <= 3.0:
                return cmds.DENIED  # climb / descent speed
            if not (math.isfinite(p[1]) and p[1] > 0.0):
                return cmds.FAILED
            self._speed_override_m_s = p[1]
            return cmds.ACCEPTED
        if c == cmds.CMD_MISSION_START:
            if p[0] != 0.0 or p[1] != 0.0:
                return cmds.DENIED
            return cmds.ACCEPTED if self._armed and self._set_mode(SUB_AUTO) else cmds.FAILED
        if c == cmds.CMD_NAV_LOITER_UNLIM:
            return cmds.ACCEPTED if self._set_mode(SUB_POSHOLD) else cmds.FAILED
        if c == cmds.CMD_NAV_LAND:
            return cmds.ACCEPTED if self._set_mode(SUB_SURFACE) else cmds.FAILED
        if c == cmds.CMD_DO_FLIGHTTERMINATION:
            if p[0] > 0.5:
                self._disarm()
                return cmds.ACCEPTED
            return cmds.FAILED
        return None

    def _do_reposition(self, cmd: cmds.Command) -> int:
        """MAV_CMD_DO_REPOSITION: DENIED unless GUIDED or the CHANGE_MODE flag is set."""
        change_mode = math.isfinite(cmd.params[1]) and int(cmd.params[1]) & 1
        if self._mode != SUB_GUIDED and not change_mode:
            return cmds.DENIED
        location = cmd.location()
        if location is None or self.nav.ekf is None:
            return cmds.FAILED
        lat, lon, alt = location
        relative = (not cmd.is_int) or cmd.frame in (3, 6)
        base = (self.nav.home.alt_m if self.nav.home else self.nav.ekf.origin.alt_m) if relative else 0.0
        if self._mode != SUB_GUIDED and not self._set_mode(SUB_GUIDED):
            return cmds.FAILED
        target = self.nav.ekf.geodetic_to_sim(GeoPoint(lat, lon, base + alt))
        self._guided = GuidedTarget(ControlKind.POSITION, position_ned=target)
        self._guided_time_s = self._now or 0.0
        self._target_seq += 1
        return cmds.ACCEPTED
