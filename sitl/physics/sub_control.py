"""ArduSub-shaped onboard controller for the BlueROV2: ``Demand`` -> normalised demands.

Structure (AC_PosControl + AC_AttitudeControl_Sub, Sub defaults):

- targets are shaped kinematically (speed WPNAV_SPEED, accel WPNAV_ACCEL; vertical
  WPNAV_SPEED_UP/DN and accel) into a command position/velocity/acceleration;
- horizontal: position error -> sqrt controller (PSC_POSXY_P 1.0) -> + velocity
  feed-forward -> velocity PID (PSC_VELXY P 1.0, I 0.5, filter 5 Hz) -> + acceleration
  feed-forward -> limited by ANGLE_MAX 45 deg -> "lean angles" atan(a/g) -> forward and
  lateral demand = lean / ANGLE_MAX (ArduSub's translate_pos_control_rp);
- vertical: sqrt controller (PSC_POSZ_P 3.0) -> velocity P (PSC_VELZ_P 8.0) ->
  acceleration PID (PSC_ACCZ P 0.5, I 0.1, IMAX 100) -> throttle;
- yaw: heading target (held, slewed at AUTO_YAW_SLEW 60 deg/s, or integrated from a
  rate) -> angle P 6.0 via the sqrt controller (ATC_ACCEL_Y_MAX 1100 deg/s/s) -> rate
  PID (ATC_RAT_YAW P 0.18, I 0.018, IMAX 0.222) -> yaw demand;
- roll: levelled in every mode but MANUAL (angle P ATC_ANG_RLL_P 6.0 -> rate P
  ATC_RAT_RLL_P 0.135 -> the roll demand of motors 5 and 6, ``roll_output``); pitch is
  left to the hull's restoring moment, as the vectored frame cannot command it.

Modes (``ControlKind``): IDLE and STOP motors off; MANUAL sticks straight to the mixer;
STABILIZE sticks with heading hold; DEPTH_HOLD (ALT_HOLD) sticks horizontally, depth
from the pilot's climb rate or ``depth_target_m``; SURFACE climbs at PILOT_SPEED_UP;
HOLD_POSITION (POSHOLD, GUIDED idle) holds the entry position, sticks re-centre it;
POSITION, VELOCITY, POSVEL are GUIDED's position, velocity and position+velocity targets.

The controller sees the true state (no EKF): tracking errors come from the dynamics,
the limits and the gains, as on a well-tuned vehicle with a good DVL/EKF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.interface import ControlKind, Demand
from sitl.physics.body import RigidBody
from sitl.physics.shaping import Pid, Shaper, clamp, limit_2d, sqrt_controller, sqrt_controller_2d, wrap_pi

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class SubControlParams:
    """ArduSub parameters used by the controller, in SI units (names give the ArduSub origin)."""

    wpnav_speed_m_s: float = 1.0  # WPNAV_SPEED (BlueROV2-sane; ArduSub ships 5 m/s)
    wpnav_accel_m_s2: float = 1.0  # WPNAV_ACCEL
    wpnav_jerk_m_s3: float = 1.0  # WPNAV_JERK: a new leg's acceleration builds up at this rate
    wpnav_speed_up_m_s: float = 0.5  # WPNAV_SPEED_UP
    wpnav_speed_down_m_s: float = 0.5  # WPNAV_SPEED_DN
    wpnav_accel_z_m_s2: float = 1.0  # WPNAV_ACCEL_Z / PILOT_ACCEL_Z
    pilot_speed_up_m_s: float = 0.5  # PILOT_SPEED_UP
    pilot_speed_down_m_s: float = 0.5  # PILOT_SPEED_DN
    pilot_throttle_deadzone: float = 0.1  # THR_DZ, as a fraction of the stick
    pilot_yaw_rate_max_rad_s: float = math.radians(4.5 * 45.0)  # ACRO_YAW_P * full stick
    pos_xy_p: float = 1.0  # PSC_POSXY_P
    vel_xy_p: float = 6.0  # PSC_VELXY_P (ArduSub 4.7 default, as real SITL reports it)
    vel_xy_i: float = 0.5  # PSC_VELXY_I
    vel_xy_d: float = 0.0  # PSC_VELXY_D
    vel_xy_imax_m_s2: float = 10.0  # PSC_VELXY_IMAX
    vel_xy_filt_hz: float = 5.0  # PSC_VELXY_FLTE
    leash_m: float = 2.0  # largest position error the controller acts on
    pos_z_p: float = 3.0  # PSC_POSZ_P
    vel_z_p: float = 8.0  # PSC_VELZ_P
    accel_z_p: float = 0.5  # PSC_ACCZ_P
    accel_z_i: float = 0.1  # PSC_ACCZ_I
    accel_z_imax_m_s2: float = 1.0  # PSC_ACCZ_IMAX 100 (cm/s/s -> throttle 0.1)
    accel_z_filt_hz: float = 20.0  # PSC_ACCZ_FLTE
    angle_max_rad: float = math.radians(45.0)  # ANGLE_MAX
    yaw_angle_p: float = 6.0  # ATC_ANG_YAW_P (Sub)
    yaw_accel_max_rad_s2: float = math.radians(1100.0)  # ATC_ACCEL_Y_MAX (Sub)
    yaw_rate_p: float = 0.18  # ATC_RAT_YAW_P
    yaw_rate_i: float = 0.018  # ATC_RAT_YAW_I
    yaw_rate_imax: float = 0.222  # ATC_RAT_YAW_IMAX
    yaw_rate_filt_hz: float = 5.0  # ATC_RAT_YAW_FLTE
    auto_yaw_slew_rad_s: float = math.radians(60.0)  # AUTO_YAW_SLEW_RATE
    yaw_leash_rad: float = math.radians(30.0)  # max heading error while following a rate
    roll_angle_p: float = 6.0  # ATC_ANG_RLL_P
    roll_rate_p: float = 0.135  # ATC_RAT_RLL_P
    surface_depth_m: float = 0.1  # SURFACE_DEPTH -10 cm
    shaping_pos_gain: float = 1.0
    shaping_vel_gain: float = 4.0
    reached_radius_m: float = 0.3


class SubController:
    """Turns each ``Demand`` into (forward, lateral, vertical_down, yaw) demands in -1..1."""

    def __init__(self, params: SubControlParams | None = None) -> None:
        self.p = params or SubControlParams()
        p = self.p
        self.xy = Shaper(p.shaping_pos_gain, p.shaping_vel_gain)
        self.z = Shaper(p.shaping_pos_gain, p.shaping_vel_gain)
        self.vel_n = Pid(p.vel_xy_p, p.vel_xy_i, p.vel_xy_d, imax=p.vel_xy_imax_m_s2, filt_hz=p.vel_xy_filt_hz)
        self.vel_e = Pid(p.vel_xy_p, p.vel_xy_i, p.vel_xy_d, imax=p.vel_xy_imax_m_s2, filt_hz=p.vel_xy_filt_hz)
        self.acc_z = Pid(p.accel_z_p, p.accel_z_i, imax=p.accel_z_imax_m_s2, filt_hz=p.accel_z_filt_hz)
        self.yaw_rate = Pid(p.yaw_rate_p, p.yaw_rate_i, imax=p.yaw_rate_imax, filt_hz=p.yaw_rate_filt_hz)
        self._kind: ControlKind | None = None
        self._armed = False
        self._hold = (0.0, 0.0, 0.0)
        self._yaw_cmd = 0.0
        self._yaw_ff = 0.0
        self._xy_active = False
        self._target: tuple[float, float, float] | None = None
        self._target_seq = -1
        self._leg_s = 0.0

    # ------------------------------------------------------------------ public

    @property
    def position_target_ned(self) -> tuple[float, float, float] | None:
        """The shaped position command the controller is flying to, if any (NED m)."""
        if not self._xy_active:
            return None
        return (self.xy.pos_n, self.xy.pos_e, self.z.pos_n)

    def target_reached(self, body: RigidBody) -> bool:
        """True in POSITION once the vehicle is within ``reached_radius_m`` of the target."""
        if self._kind is not ControlKind.POSITION or self._target is None:
            return False
        tn, te, td = self._target
        return math.dist((tn, te, td), (body.north_m, body.east_m, body.down_m)) <= self.p.reached_radius_m

    def roll_output(self, demand: Demand, body: RigidBody) -> float:
        """Roll demand (-1..1, positive right side down) that levels the hull; 0 in MANUAL or disarmed."""
        kind = demand.kind
        if not demand.armed or kind in (ControlKind.IDLE, ControlKind.STOP, ControlKind.MANUAL):
            return 0.0
        p = self.p
        rate_target = -p.roll_angle_p * body.roll_rad
        return clamp(p.roll_rate_p * (rate_target - body.roll_rate_rad_s), -1.0, 1.0)

    def update(self, demand: Demand, body: RigidBody, dt_s: float) -> tuple[float, float, float, float]:
        """One controller step at the physics rate."""
        kind = demand.kind
        if not demand.armed or kind is ControlKind.IDLE or kind is ControlKind.STOP:
            self._kind = None
            self._armed = False
            self._xy_active = False
            return 0.0, 0.0, 0.0, 0.0
        if kind is not self._kind or not self._armed:
            self._enter(kind, body)
        m_fwd, m_lat, m_vert, m_yaw = demand.manual
        if kind is ControlKind.MANUAL:
            self._xy_active = False
            return clamp(m_fwd, -1, 1), clamp(m_lat, -1, 1), clamp(m_vert, -1, 1), clamp(m_yaw, -1, 1)

        yaw_out = self._yaw_step(demand, body, dt_s)
        if kind is ControlKind.STABILIZE:
            self._xy_active = False
            return clamp(m_fwd, -1, 1), clamp(m_lat, -1, 1), clamp(m_vert, -1, 1), yaw_out
        if kind in (ControlKind.DEPTH_HOLD, ControlKind.SURFACE):
            self._xy_active = False
            if kind is ControlKind.SURFACE:
                if body.down_m <= self.p.surface_depth_m:
                    self._z_to(0.0, 0.0, dt_s)
                else:
                    self._z_climb(-min(self.p.wpnav_speed_up_m_s, self.p.pilot_speed_up_m_s), dt_s)
            else:
                self._z_pilot(m_vert, demand.depth_target_m, dt_s)
            vert = self._z_control(body, dt_s)
            return clamp(m_fwd, -1, 1), clamp(m_lat, -1, 1), vert, yaw_out

        speed = demand.speed_limit_m_s if demand.speed_limit_m_s is not None else self.p.wpnav_speed_m_s
        accel = self.p.wpnav_accel_m_s2
        self._xy_active = True
        if kind is ControlKind.HOLD_POSITION:
            # ModePoshold::run: sticks beyond 10 % re-centre the hold on the vehicle and add
            # to the controller's output; depth as in ALT_HOLD (control_depth).
            pilot_xy = abs(m_fwd) > 0.1 or abs(m_lat) > 0.1
            if pilot_xy:
                self._hold = (body.north_m, body.east_m, self._hold[2])
                self.xy.reset(body.north_m, body.east_m, 0.0, 0.0)
            hn, he, _ = self._hold
            self.xy.step_2d(hn, he, 0.0, 0.0, speed, accel, dt_s)
            self._z_pilot(m_vert, demand.depth_target_m, dt_s)
            fwd, lat = self._xy_control(body, dt_s)
            if pilot_xy:
                fwd, lat = clamp(fwd + m_fwd, -1.0, 1.0), clamp(lat + m_lat, -1.0, 1.0)
            return fwd, lat, self._z_control(body, dt_s), yaw_out
        if kind is ControlKind.VELOCITY:
            tv = demand.target_velocity_ned
            tvn, tve, tvd = (float(tv[0]), float(tv[1]), float(tv[2])) if tv is not None else (0.0, 0.0, 0.0)
            tvn, tve = limit_2d(tvn, tve, speed)
            self._xy_velocity(tvn, tve, body)
            self._z_climb(tvd, dt_s)
        else:  # POSITION or POSVEL
            if kind is ControlKind.POSITION and demand.target_seq != self._target_seq:
                # ModeGuided::set_destination -> a new WPNav S-curve leg from the vehicle,
                # starting at rest with its acceleration ramped by the jerk limit. Re-sent
                # several times a second, position-only targets thus make ArduSub crawl.
                self.xy.reset(body.north_m, body.east_m, 0.0, 0.0)
                self.z.reset(body.down_m, 0.0, 0.0, 0.0)
                self._leg_s = 0.0
            self._target_seq = demand.target_seq
            if kind is ControlKind.POSITION:
                self._leg_s += dt_s
                accel = min(accel, self.p.wpnav_jerk_m_s3 * self._leg_s)
            tp = demand.target_position_ned
            if tp is None:
                tn, te, td = self._hold
            else:
                tn, te, td = float(tp[0]), float(tp[1]), float(tp[2])
            tvn = tve = tvd = 0.0
            if kind is ControlKind.POSVEL and demand.target_velocity_ned is not None:
                tv = demand.target_velocity_ned
                tvn, tve, tvd = float(tv[0]), float(tv[1]), float(tv[2])
            self._target = (tn, te, td)
            self.xy.step_2d(tn, te, tvn, tve, max(speed, math.hypot(tvn, tve)), accel, dt_s)
            self._z_to(td, tvd, dt_s)
        fwd, lat = self._xy_control(body, dt_s)
        vert = self._z_control(body, dt_s)
        return fwd, lat, vert, yaw_out

    # ------------------------------------------------------------------ internals

    def _enter(self, kind: ControlKind, body: RigidBody) -> None:
        """Mode entry: targets start at the vehicle's state, integrators cleared."""
        self._kind = kind
        self._armed = True
        self.xy.reset(body.north_m, body.east_m, body.vn, body.ve)
        self.z.reset(body.down_m, 0.0, body.vd, 0.0)
        self._hold = (body.north_m, body.east_m, body.down_m)
        self._target = None
        self._target_seq = -1
        self._yaw_cmd = body.yaw_rad
        self._yaw_ff = 0.0
        for pid in (self.vel_n, self.vel_e, self.acc_z, self.yaw_rate):
            pid.reset()

    def _xy_velocity(self, tvn: float, tve: float, body: RigidBody) -> None:
        """Velocity-only command as ArduSub's ModeGuided::guided_vel_control_run flies it:
        AC_PosControl::set_vel_desired_NEU_cms (the velocity as sent, no acceleration shaping
        or feed-forward) and stop_pos_NE_stabilisation (the position target follows the
        vehicle: no position loop), so only the velocity PID closes the error and the vehicle
        lags the commanded path (real ArduSub 4.7, SITL and JSON physics: 8 s at 0.3 m/s make
        1.6-1.9 m; differential step sub.guided.local_ned.vel_streamed)."""
        s = self.xy
        s.vel_n, s.vel_e = tvn, tve
        s.acc_n = s.acc_e = 0.0
        s.pos_n, s.pos_e = body.north_m, body.east_m

    def _xy_control(self, body: RigidBody, dt_s: float) -> tuple[float, float]:
        """AC_PosControl::update_xy_controller + translate_pos_control_rp on the command."""
        p = self.p
        s = self.xy
        en, ee = limit_2d(s.pos_n - body.north_m, s.pos_e - body.east_m, p.leash_m)
        s.pos_n, s.pos_e = body.north_m + en, body.east_m + ee
        cn, ce = sqrt_controller_2d(en, ee, p.pos_xy_p, p.wpnav_accel_m_s2, dt_s)
        vtn, vte = s.vel_n + cn, s.vel_e + ce
        an = self.vel_n.update(vtn, body.vn, dt_s) + s.acc_n
        ae = self.vel_e.update(vte, body.ve, dt_s) + s.acc_e
        an, ae = limit_2d(an, ae, GRAVITY_M_S2 * math.tan(p.angle_max_rad))
        c, sn = math.cos(body.yaw_rad), math.sin(body.yaw_rad)
        a_fwd = c * an + sn * ae
        a_rgt = -sn * an + c * ae
        fwd = math.atan(a_fwd / GRAVITY_M_S2) / p.angle_max_rad
        lat = math.atan(a_rgt / GRAVITY_M_S2) / p.angle_max_rad
        return clamp(fwd, -1.0, 1.0), clamp(lat, -1.0, 1.0)

    def _z_to(self, target_down: float, target_vel_down: float, dt_s: float) -> None:
        p = self.p
        self.z.step_1d(target_down, target_vel_down, p.wpnav_speed_up_m_s, p.wpnav_speed_down_m_s, p.wpnav_accel_z_m_s2, dt_s)

    def _z_climb(self, rate_down_m_s: float, dt_s: float) -> None:
        """Move the depth command at a rate (positive down), accel-limited."""
        z = self.z
        a = clamp(z.vel_gain * (rate_down_m_s - z.vel_n), -self.p.wpnav_accel_z_m_s2, self.p.wpnav_accel_z_m_s2)
        z.acc_n = a
        z.vel_n += a * dt_s
        z.pos_n += z.vel_n * dt_s

    def _z_pilot(self, stick_down: float, depth_target_m: float | None, dt_s: float) -> None:
        dz = self.p.pilot_throttle_deadzone
        if abs(stick_down) > dz:
            span = (abs(stick_down) - dz) / (1.0 - dz)
            rate = span * (self.p.pilot_speed_down_m_s if stick_down > 0 else -self.p.pilot_speed_up_m_s)
            self._z_climb(rate, dt_s)
        elif depth_target_m is not None:
            self._z_to(float(depth_target_m), 0.0, dt_s)
        else:
            self._z_climb(0.0, dt_s)

    def _z_control(self, body: RigidBody, dt_s: float) -> float:
        p = self.p
        z = self.z
        err = clamp(z.pos_n - body.down_m, -p.leash_m, p.leash_m)
        z.pos_n = body.down_m + err
        vel_target = z.vel_n + sqrt_controller(err, p.pos_z_p, p.wpnav_accel_z_m_s2, dt_s)
        accel_target = p.vel_z_p * (vel_target - body.vd) + z.acc_n
        # The accel PID works "up" like ArduPilot; bidirectional throttle = 0.2 * output (m/s/s).
        up = self.acc_z.update(-accel_target, -body.acc_d, dt_s)
        return clamp(-0.2 * up, -1.0, 1.0)

    def _yaw_step(self, demand: Demand, body: RigidBody, dt_s: float) -> float:
        p = self.p
        pilot = demand.manual[3]
        kind = demand.kind
        auto = kind in (ControlKind.POSITION, ControlKind.VELOCITY, ControlKind.POSVEL)
        if abs(pilot) > 1e-3 or not auto:
            self._follow_rate(pilot * p.pilot_yaw_rate_max_rad_s, body, dt_s)
        elif demand.target_yaw_rad is not None:
            slew = abs(demand.target_yaw_rate_rad_s) if demand.target_yaw_rate_rad_s else p.auto_yaw_slew_rad_s
            err = wrap_pi(float(demand.target_yaw_rad) - self._yaw_cmd)
            step = clamp(err, -slew * dt_s, slew * dt_s)
            self._yaw_cmd = wrap_pi(self._yaw_cmd + step)
            self._yaw_ff = step / dt_s
        elif demand.target_yaw_rate_rad_s is not None:
            self._follow_rate(float(demand.target_yaw_rate_rad_s), body, dt_s)
        else:
            self._yaw_ff = 0.0
        err = wrap_pi(self._yaw_cmd - body.yaw_rad)
        rate_target = self._yaw_ff + sqrt_controller(err, p.yaw_angle_p, p.yaw_accel_max_rad_s2, dt_s)
        return clamp(self.yaw_rate.update(rate_target, body.yaw_rate_rad_s, dt_s), -1.0, 1.0)

    def _follow_rate(self, rate_rad_s: float, body: RigidBody, dt_s: float) -> None:
        lim = self.p.yaw_leash_rad
        err = wrap_pi(self._yaw_cmd + rate_rad_s * dt_s - body.yaw_rad)
        self._yaw_cmd = wrap_pi(body.yaw_rad + clamp(err, -lim, lim))
        self._yaw_ff = rate_rad_s
