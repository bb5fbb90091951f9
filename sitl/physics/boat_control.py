"""ArduRover-shaped onboard controller for the BlueBoat: ``Demand`` -> (throttle, steering).

Structure (Rover boat, skid steering; AR_AttitudeControl, AR_PosControl, Mode::loiter):

- speed controller: throttle = desired_speed * CRUISE_THROTTLE / CRUISE_SPEED + PID on
  the forward ground speed (ATC_SPEED P 0.2, I 0.2), desired speed slewed by
  ATC_ACCEL_MAX; at zero desired speed and below ATC_STOP_SPEED the throttle is 0;
- turn-rate controller: steering = FF * rate + PID (ATC_STR_RAT P 0.2, I 0.2), the rate
  limited by ATC_STR_RAT_MAX and slewed by ATC_STR_ACC_MAX; heading control is
  ATC_STR_ANG_P 2.0 on the heading error;
- position tracking (POSITION, POSVEL): targets shaped kinematically, then AR_PosControl:
  sqrt controller (PSC_POS_P 0.2) + velocity feed-forward -> velocity P (PSC_VEL_P 1.0)
  -> desired speed = forward part of the target velocity, turn rate = lateral
  acceleration / max(speed, 1 m/s); a pivot turn (WP_PIVOT_ANGLE 60 deg) when the
  target velocity points well away from the bow;
- POSITION ends within WP_RADIUS and the boat then loiters (LOIT_RADIUS, drifting
  freely inside, LOIT_SPEED_GAIN outside, reversing to a point behind it);
- HOLD_POSITION is loiter at the entry position; STOP (Rover HOLD) and IDLE stop the
  motors, so the boat drifts; VELOCITY flies heading atan2(vy, vx) at |v|.

MANUAL (also STABILIZE and DEPTH_HOLD, which a boat does not have) takes
``manual[0]`` as throttle and ``manual[3]`` as steering; SURFACE acts as STOP.
The controller sees the true state (no EKF).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.interface import ControlKind, Demand
from sitl.physics.body import RigidBody
from sitl.physics.shaping import Pid, Shaper, clamp, limit_2d, sqrt_controller_2d, wrap_pi


@dataclass(frozen=True)
class BoatControlParams:
    """ArduRover parameters used by the controller, in SI units, tuned for the boat model."""

    wp_speed_m_s: float = 2.0  # WP_SPEED
    accel_max_m_s2: float = 1.0  # ATC_ACCEL_MAX (WP_ACCEL 0 -> this)
    cruise_speed_m_s: float = 1.0  # CRUISE_SPEED
    cruise_throttle: float = 0.19  # CRUISE_THROTTLE 19 % (what this hull needs at 1 m/s)
    speed_p: float = 0.2  # ATC_SPEED_P
    speed_i: float = 0.2  # ATC_SPEED_I
    speed_imax: float = 1.0  # ATC_SPEED_IMAX
    speed_filt_hz: float = 10.0  # ATC_SPEED_FILT
    stop_speed_m_s: float = 0.1  # ATC_STOP_SPEED
    steer_rate_ff: float = 0.3  # ATC_STR_RAT_FF
    steer_rate_p: float = 0.2  # ATC_STR_RAT_P
    steer_rate_i: float = 0.2  # ATC_STR_RAT_I
    steer_rate_imax: float = 1.0  # ATC_STR_RAT_IMAX
    steer_rate_filt_hz: float = 10.0  # ATC_STR_RAT_FLTE
    steer_rate_max_rad_s: float = math.radians(90.0)  # ATC_STR_RAT_MAX
    steer_accel_max_rad_s2: float = math.radians(120.0)  # ATC_STR_ACC_MAX
    steer_angle_p: float = 2.0  # ATC_STR_ANG_P
    steer_speed_min_m_s: float = 1.0  # AR_ATTCONTROL_STEER_SPEED_MIN
    pos_p: float = 0.2  # PSC_POS_P
    vel_p: float = 1.0  # PSC_VEL_P
    vel_i: float = 0.0  # PSC_VEL_I
    pivot_angle_rad: float = math.radians(60.0)  # WP_PIVOT_ANGLE
    pivot_rate_rad_s: float = math.radians(60.0)  # WP_PIVOT_RATE
    pivot_exit_rad: float = math.radians(10.0)
    wp_radius_m: float = 2.0  # WP_RADIUS
    loiter_radius_m: float = 2.0  # LOIT_RADIUS
    loiter_speed_gain: float = 0.5  # LOIT_SPEED_GAIN
    shaping_pos_gain: float = 0.5
    shaping_vel_gain: float = 2.0


class BoatController:
    """Turns each ``Demand`` into (throttle, steering) in -1..1 (steering positive = turn right)."""

    def __init__(self, params: BoatControlParams | None = None) -> None:
        self.p = params or BoatControlParams()
        p = self.p
        self.shaper = Shaper(p.shaping_pos_gain, p.shaping_vel_gain)
        self.speed_pid = Pid(p.speed_p, p.speed_i, imax=p.speed_imax, filt_hz=p.speed_filt_hz)
        self.rate_pid = Pid(p.steer_rate_p, p.steer_rate_i, kff=p.steer_rate_ff, imax=p.steer_rate_imax, filt_hz=p.steer_rate_filt_hz)
        self.vel_n = Pid(p.vel_p, p.vel_i)
        self.vel_e = Pid(p.vel_p, p.vel_i)
        self._kind: ControlKind | None = None
        self._armed = False
        self._desired_speed = 0.0
        self._desired_rate = 0.0
        self._desired_yaw = 0.0
        self._loiter: tuple[float, float] | None = None
        self._target: tuple[float, float] | None = None
        self._pivot = False
        self._tracking = False

    # ------------------------------------------------------------------ public

    @property
    def position_target_ned(self) -> tuple[float, float, float] | None:
        """Where the boat is steering to (loiter point or shaped command), NED m."""
        if self._loiter is not None:
            return (self._loiter[0], self._loiter[1], 0.0)
        if self._tracking:
            return (self.shaper.pos_n, self.shaper.pos_e, 0.0)
        return None

    def target_reached(self, body: RigidBody) -> bool:
        """True once a POSITION target was reached (the boat then loiters there)."""
        return self._kind is ControlKind.POSITION and self._loiter is not None

    def update(self, demand: Demand, body: RigidBody, dt_s: float) -> tuple[float, float]:
        """One controller step at the physics rate."""
        kind = demand.kind
        if not demand.armed or kind in (ControlKind.IDLE, ControlKind.STOP, ControlKind.SURFACE):
            self._kind = None
            self._armed = False
            self._loiter = None
            self._tracking = False
            return 0.0, 0.0
        if kind is not self._kind or not self._armed:
            self._enter(kind, body)
        if kind in (ControlKind.MANUAL, ControlKind.STABILIZE, ControlKind.DEPTH_HOLD):
            return clamp(demand.manual[0], -1.0, 1.0), clamp(demand.manual[3], -1.0, 1.0)

        speed_max = demand.speed_limit_m_s if demand.speed_limit_m_s is not None else self.p.wp_speed_m_s
        if kind is ControlKind.HOLD_POSITION:
            return self._loiter_step(body, speed_max, dt_s)
        if kind is ControlKind.VELOCITY:
            return self._velocity_step(demand, body, speed_max, dt_s)

        tp = demand.target_position_ned
        if tp is None:
            return self._loiter_step(body, speed_max, dt_s)
        target = (float(tp[0]), float(tp[1]))
        if target != self._target:
            self._target = target
            self._loiter = None
        if self._loiter is not None:
            return self._loiter_step(body, speed_max, dt_s)
        tvn = tve = 0.0
        if kind is ControlKind.POSVEL and demand.target_velocity_ned is not None:
            tvn, tve = float(demand.target_velocity_ned[0]), float(demand.target_velocity_ned[1])
        self.shaper.step_2d(target[0], target[1], tvn, tve, max(speed_max, math.hypot(tvn, tve)), self.p.accel_max_m_s2, dt_s)
        self._tracking = True
        if kind is ControlKind.POSITION:
            close = math.hypot(target[0] - body.north_m, target[1] - body.east_m) <= self.p.wp_radius_m
            settled = math.hypot(target[0] - self.shaper.pos_n, target[1] - self.shaper.pos_e) < 0.1
            if close and settled:
                self._loiter = target
                self._tracking = False
                return self._loiter_step(body, speed_max, dt_s)
        return self._track_step(body, speed_max, dt_s)

    # ------------------------------------------------------------------ modes

    def _enter(self, kind: ControlKind, body: RigidBody) -> None:
        self._kind = kind
        self._armed = True
        fwd, _, _ = body.body_velocity_ground()
        self._desired_speed = fwd
        self._desired_rate = body.yaw_rate_rad_s
        self._desired_yaw = body.yaw_rad
        self._loiter = (body.north_m, body.east_m) if kind is ControlKind.HOLD_POSITION else None
        self._target = None
        self._pivot = False
        self._tracking = False
        self.shaper.reset(body.north_m, body.east_m, body.vn, body.ve)
        for pid in (self.speed_pid, self.rate_pid, self.vel_n, self.vel_e):
            pid.reset()

    def _loiter_step(self, body: RigidBody, speed_max: float, dt_s: float) -> tuple[float, float]:
        p = self.p
        if self._loiter is None:
            self._loiter = (body.north_m, body.east_m)
        ln, le = self._loiter
        dist = math.hypot(ln - body.north_m, le - body.east_m)
        if dist <= p.loiter_radius_m:
            speed = 0.0
        else:
            speed = min((dist - p.loiter_radius_m) * p.loiter_speed_gain, speed_max)
            bearing = math.atan2(le - body.east_m, ln - body.north_m)
            err = wrap_pi(bearing - body.yaw_rad)
            if abs(err) > 0.5 * math.pi:  # LOIT_TYPE 0: reverse towards a point behind
                bearing = wrap_pi(bearing + math.pi)
                err = wrap_pi(bearing - body.yaw_rad)
                speed = -speed
            self._desired_yaw = bearing
            speed *= 1.0 - 0.5 * min(abs(err) / (0.5 * math.pi), 1.0)
        rate = clamp(p.steer_angle_p * wrap_pi(self._desired_yaw - body.yaw_rad), -p.steer_rate_max_rad_s, p.steer_rate_max_rad_s)
        if speed == 0.0 and dist <= p.loiter_radius_m:
            # Drifting inside the radius: motors stop (steering held only while moving).
            self._desired_speed = 0.0
            self.speed_pid.reset()
            self.rate_pid.reset()
            self._desired_rate = body.yaw_rate_rad_s
            return 0.0, 0.0
        return self._throttle(speed, body, dt_s), self._steering(rate, body, dt_s)

    def _velocity_step(self, demand: Demand, body: RigidBody, speed_max: float, dt_s: float) -> tuple[float, float]:
        p = self.p
        tv = demand.target_velocity_ned
        vn, ve = (float(tv[0]), float(tv[1])) if tv is not None else (0.0, 0.0)
        vn, ve = limit_2d(vn, ve, speed_max)
        speed = math.hypot(vn, ve)
        if demand.target_yaw_rate_rad_s is not None:
            rate = float(demand.target_yaw_rate_rad_s)
        else:
            if demand.target_yaw_rad is not None:
                self._desired_yaw = float(demand.target_yaw_rad)
                # heading and speed: a velocity pointing astern of the heading is ArduRover's
                # reverse (set_desired_heading_and_speed with a negative speed)
                if vn * math.cos(self._desired_yaw) + ve * math.sin(self._desired_yaw) < 0:
                    speed = -speed
            elif speed > 1e-3:
                self._desired_yaw = math.atan2(ve, vn)
            err = wrap_pi(self._desired_yaw - body.yaw_rad)
            rate = p.steer_angle_p * err
        rate = clamp(rate, -p.steer_rate_max_rad_s, p.steer_rate_max_rad_s)
        return self._throttle(speed, body, dt_s), self._steering(rate, body, dt_s)

    def _track_step(self, body: RigidBody, speed_max: float, dt_s: float) -> tuple[float, float]:
        """AR_PosControl::update on the shaped command, then speed and turn-rate control."""
        p = self.p
        s = self.shaper
        cn, ce = sqrt_controller_2d(s.pos_n - body.north_m, s.pos_e - body.east_m, p.pos_p, p.accel_max_m_s2, dt_s)
        vtn, vte = limit_2d(s.vel_n + cn, s.vel_e + ce, max(speed_max, math.hypot(s.vel_n, s.vel_e)))
        an = self.vel_n.update(vtn, body.vn, dt_s) + s.acc_n
        ae = self.vel_e.update(vte, body.ve, dt_s) + s.acc_e
        c, sn = math.cos(body.yaw_rad), math.sin(body.yaw_rad)
        v_fwd = c * vtn + sn * vte
        a_lat = -sn * an + c * ae
        v_len = math.hypot(vtn, vte)
        heading_err = wrap_pi(math.atan2(vte, vtn) - body.yaw_rad) if v_len > 0.05 else 0.0
        if not self._pivot and abs(heading_err) > p.pivot_angle_rad and v_len > 0.05:
            self._pivot = True
        elif self._pivot and (abs(heading_err) < p.pivot_exit_rad or v_len <= 0.05):
            self._pivot = False
        if self._pivot:
            rate = clamp(p.steer_angle_p * heading_err, -p.pivot_rate_rad_s, p.pivot_rate_rad_s)
            return self._throttle(0.0, body, dt_s), self._steering(rate, body, dt_s)
        speed = max(0.0, v_fwd)
        desired = self._slew_speed(speed, dt_s)
        rate = a_lat / max(abs(desired), p.steer_speed_min_m_s)
        rate = clamp(rate, -p.steer_rate_max_rad_s, p.steer_rate_max_rad_s)
        return self._throttle(desired, body, dt_s, slewed=True), self._steering(rate, body, dt_s)

    # ------------------------------------------------------------------ attitude control

    def _slew_speed(self, speed: float, dt_s: float) -> float:
        step = self.p.accel_max_m_s2 * dt_s
        self._desired_speed = clamp(speed, self._desired_speed - step, self._desired_speed + step)
        return self._desired_speed

    def _throttle(self, speed: float, body: RigidBody, dt_s: float, *, slewed: bool = False) -> float:
        p = self.p
        desired = speed if slewed else self._slew_speed(speed, dt_s)
        fwd, _, _ = body.body_velocity_ground()
        if desired == 0.0 and abs(fwd) < p.stop_speed_m_s:
            self.speed_pid.reset()
            return 0.0
        base = desired * p.cruise_throttle / p.cruise_speed_m_s
        return clamp(base + self.speed_pid.update(desired, fwd, dt_s), -1.0, 1.0)

    def _steering(self, rate: float, body: RigidBody, dt_s: float) -> float:
        p = self.p
        step = p.steer_accel_max_rad_s2 * dt_s
        self._desired_rate = clamp(rate, self._desired_rate - step, self._desired_rate + step)
        return clamp(self.rate_pid.update(self._desired_rate, body.yaw_rate_rad_s, dt_s), -1.0, 1.0)
