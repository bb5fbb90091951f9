"""Control building blocks shaped like ArduPilot's (AP_Math/control.cpp, AC_PID).

Plain-float code on purpose: it runs once per vehicle per physics step, where a numpy
call on a 2-vector costs more than the arithmetic itself.
"""

from __future__ import annotations

import math


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt_s: float) -> float:
    """ArduPilot's sqrt controller: linear ``p * error`` near zero, ``sqrt(2 a |e|)`` far away.

    The output is the rate (e.g. velocity for a position error) that stops exactly on
    the target under the acceleration limit ``second_ord_lim``; it never overshoots the
    error in one step of ``dt_s``.
    """
    if second_ord_lim <= 0.0:
        out = error * p
    elif p == 0.0:
        out = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error)
    else:
        linear_dist = second_ord_lim / (p * p)
        if abs(error) > linear_dist:
            out = math.copysign(math.sqrt(2.0 * second_ord_lim * (abs(error) - 0.5 * linear_dist)), error)
        else:
            out = error * p
    if dt_s > 0.0 and abs(out) > abs(error) / dt_s:
        out = error / dt_s
    return out


def sqrt_controller_2d(
    error_n: float, error_e: float, p: float, second_ord_lim: float, dt_s: float
) -> tuple[float, float]:
    """The sqrt controller applied to the length of a 2-D error, keeping its direction."""
    length = math.hypot(error_n, error_e)
    if length < 1e-12:
        return 0.0, 0.0
    scale = sqrt_controller(length, p, second_ord_lim, dt_s) / length
    return error_n * scale, error_e * scale


def limit_2d(x: float, y: float, max_length: float) -> tuple[float, float]:
    """(x, y) scaled down to at most ``max_length``."""
    length = math.hypot(x, y)
    if length > max_length > 0.0:
        s = max_length / length
        return x * s, y * s
    return x, y


class Pid:
    """A PID like AC_PID: error low-pass filtered, integrator clamped to ``imax``.

    The derivative acts on the filtered error. ``update`` returns P + I + D + FF*target.
    """

    __slots__ = ("kp", "ki", "kd", "kff", "imax", "filt_hz", "_integrator", "_error", "_last_error", "_primed")

    def __init__(
        self, kp: float, ki: float = 0.0, kd: float = 0.0, *, kff: float = 0.0, imax: float = math.inf, filt_hz: float = 0.0
    ) -> None:
        self.kp, self.ki, self.kd, self.kff = kp, ki, kd, kff
        self.imax = imax
        self.filt_hz = filt_hz
        self.reset()

    def reset(self) -> None:
        """Zero the integrator and forget the filter state."""
        self._integrator = 0.0
        self._error = 0.0
        self._last_error = 0.0
        self._primed = False

    @property
    def integrator(self) -> float:
        return self._integrator

    def update(self, target: float, measurement: float, dt_s: float, *, limit_integrator: bool = False) -> float:
        """One controller step; ``limit_integrator`` freezes I growth while the output saturates."""
        error = target - measurement
        if not self._primed:
            self._error = error
            self._last_error = error
            self._primed = True
        elif self.filt_hz > 0.0:
            alpha = dt_s / (dt_s + 1.0 / (2.0 * math.pi * self.filt_hz))
            self._error += alpha * (error - self._error)
        else:
            self._error = error
        derivative = (self._error - self._last_error) / dt_s if dt_s > 0.0 else 0.0
        self._last_error = self._error
        if self.ki != 0.0 and dt_s > 0.0:
            grow = self._error * self.ki * dt_s
            if not limit_integrator or grow * self._integrator < 0.0:
                self._integrator = clamp(self._integrator + grow, -self.imax, self.imax)
        return self.kp * self._error + self._integrator + self.kd * derivative + self.kff * target


class Shaper:
    """Kinematic input shaping: a command (position, velocity, acceleration) that chases a
    target (position + velocity feed-forward) within a speed and an acceleration limit.

    Like ``shape_pos_vel_accel`` of AP_Math/control.cpp without the jerk stage: the
    command's velocity aims at ``target_velocity + sqrt_controller(target - command)``
    and changes no faster than ``accel_max``. One instance per axis group (2-D
    horizontal or 1-D vertical); vertical uses ``n`` only.
    """

    __slots__ = ("pos_n", "pos_e", "vel_n", "vel_e", "acc_n", "acc_e", "pos_gain", "vel_gain")

    def __init__(self, pos_gain: float = 1.0, vel_gain: float = 4.0) -> None:
        self.pos_gain = pos_gain
        self.vel_gain = vel_gain
        self.reset(0.0, 0.0, 0.0, 0.0)

    def reset(self, pos_n: float, pos_e: float, vel_n: float, vel_e: float) -> None:
        """Start the command at a given state (e.g. the vehicle's at mode entry)."""
        self.pos_n, self.pos_e = pos_n, pos_e
        self.vel_n, self.vel_e = vel_n, vel_e
        self.acc_n = self.acc_e = 0.0

    def step_2d(
        self,
        target_n: float,
        target_e: float,
        target_vel_n: float,
        target_vel_e: float,
        speed_max: float,
        accel_max: float,
        dt_s: float,
    ) -> None:
        """Advance the 2-D command one step towards the target."""
        cn, ce = sqrt_controller_2d(target_n - self.pos_n, target_e - self.pos_e, self.pos_gain, accel_max, 0.0)
        cn, ce = limit_2d(cn, ce, speed_max)
        want_n, want_e = limit_2d(target_vel_n + cn, target_vel_e + ce, max(speed_max, math.hypot(target_vel_n, target_vel_e)))
        an, ae = limit_2d(self.vel_gain * (want_n - self.vel_n), self.vel_gain * (want_e - self.vel_e), accel_max)
        self.acc_n, self.acc_e = an, ae
        self.vel_n += an * dt_s
        self.vel_e += ae * dt_s
        self.pos_n += self.vel_n * dt_s
        self.pos_e += self.vel_e * dt_s

    def step_1d(
        self, target: float, target_vel: float, speed_up: float, speed_down: float, accel_max: float, dt_s: float
    ) -> None:
        """Advance the 1-D (down) command; ``speed_up``/``speed_down`` are positive limits."""
        c = sqrt_controller(target - self.pos_n, self.pos_gain, accel_max, 0.0)
        want = clamp(target_vel + c, -max(speed_up, -target_vel), max(speed_down, target_vel))
        a = clamp(self.vel_gain * (want - self.vel_n), -accel_max, accel_max)
        self.acc_n = a
        self.vel_n += a * dt_s
        self.pos_n += self.vel_n * dt_s
