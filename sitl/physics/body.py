"""A marine rigid body in the horizontal plane plus heave: the integrator both vehicles share.

State: position NED [m], yaw [rad, 0 north, clockwise positive], velocity *relative to
the water* in NED [m/s] and yaw rate [rad/s], plus roll and pitch [rad] and their rates.
Ground velocity = water-relative velocity + current, so a vehicle with no thrust drifts
with the water, and damping acts on the water-relative velocity only.

Roll and pitch (``step_attitude``) are two decoupled small-angle oscillators about the
level attitude, each

    I dp/dt = M - k sin(angle) - (d_lin + d_quad |p|) p

with ``k`` the hydrostatic restoring moment (weight times the distance of the centre of
gravity below the centre of buoyancy) and ``M`` the moments of the thrusters and the
tether. Body rates are taken equal to the Euler angle rates (small angles), and the
translational dynamics keep using yaw only: a few degrees of tilt tip the thrust by a
few per cent, which the controllers absorb.

Per body axis (surge x, sway y, heave z, yaw) the equation is

    (m + m_added) du/dt = F_thrust + F_external - (d_lin + d_quad |u|) u

with the external force (tether, contact, net buoyancy) given in NED and rotated into
the body. The rigid-body and added-mass Coriolis/centripetal terms and the Munk moment
are left out: in the NED integration a turning vehicle keeps its NED velocity and the
(strong, for a boat) sway damping removes the sideways part, which is the behaviour
that matters here. Damping is integrated implicitly (linearised), so even a very
stiff sway damping is unconditionally stable at 50 Hz; the rest is semi-implicit Euler
(velocity first, then position with the new velocity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class HullParams:
    """Inertia and damping of one hull, per body axis (surge, sway, heave, yaw).

    Masses in kg include the added mass; yaw inertia in kg m^2 includes the added inertia.
    Linear damping in N s/m (N m s/rad for yaw), quadratic in N s^2/m^2 (N m s^2/rad^2).
    """

    mass_kg: tuple[float, float, float, float]
    linear_damping: tuple[float, float, float, float]
    quadratic_damping: tuple[float, float, float, float]


def ned_to_frd(roll: float, pitch: float, yaw: float, n: float, e: float, d: float) -> tuple[float, float, float]:
    """A NED vector in body FRD axes, R_nb^T v for ZYX Euler angles (written out: it runs per sample)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    x = cp * cy * n + cp * sy * e - sp * d
    y = (sr * sp * cy - cr * sy) * n + (sr * sp * sy + cr * cy) * e + sr * cp * d
    z = (cr * sp * cy + sr * sy) * n + (cr * sp * sy - sr * cy) * e + cr * cp * d
    return x, y, z


@dataclass(frozen=True)
class AttitudeParams:
    """Roll and pitch response of one hull, per axis (roll, pitch).

    Inertia in kg m^2 including the added inertia; damping in N m s/rad (linear) and
    N m s^2/rad^2 (quadratic); restoring moment in N m per radian of tilt (m g BG).
    """

    inertia_kg_m2: tuple[float, float]
    linear_damping: tuple[float, float]
    quadratic_damping: tuple[float, float]
    restoring_nm_per_rad: tuple[float, float]


class RigidBody:
    """Mutable state of one vehicle and its integrator (see the module docstring)."""

    __slots__ = (
        "hull", "north_m", "east_m", "down_m", "yaw_rad",
        "vn_rel", "ve_rel", "vd_rel", "yaw_rate_rad_s",
        "vn", "ve", "vd", "acc_n", "acc_e", "acc_d",
        "surface_locked", "min_down_m",
        "roll_rad", "pitch_rad", "roll_rate_rad_s", "pitch_rate_rad_s",
    )

    def __init__(
        self,
        hull: HullParams,
        north_m: float,
        east_m: float,
        down_m: float,
        yaw_rad: float,
        *,
        surface_locked: bool = False,
        min_down_m: float = 0.0,
    ) -> None:
        self.hull = hull
        self.north_m, self.east_m = north_m, east_m
        self.down_m = 0.0 if surface_locked else down_m
        self.yaw_rad = yaw_rad
        self.vn_rel = self.ve_rel = self.vd_rel = 0.0
        self.yaw_rate_rad_s = 0.0
        self.vn = self.ve = self.vd = 0.0  # ground velocity, NED
        self.acc_n = self.acc_e = self.acc_d = 0.0  # ground acceleration, NED
        self.surface_locked = surface_locked
        self.min_down_m = min_down_m
        self.roll_rad = self.pitch_rad = 0.0
        self.roll_rate_rad_s = self.pitch_rate_rad_s = 0.0

    def body_velocity_rel(self) -> tuple[float, float, float]:
        """Water-relative velocity in body axes (forward, right, down) [m/s]."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return c * self.vn_rel + s * self.ve_rel, -s * self.vn_rel + c * self.ve_rel, self.vd_rel

    def body_velocity_ground(self) -> tuple[float, float, float]:
        """Ground (seabed-relative) velocity in body axes (forward, right, down) [m/s], tilt included."""
        return ned_to_frd(self.roll_rad, self.pitch_rad, self.yaw_rad, self.vn, self.ve, self.vd)

    def step(
        self,
        dt_s: float,
        thrust_frd_n: tuple[float, float, float],
        yaw_moment_nm: float,
        external_ned_n: tuple[float, float, float],
        current_ned_m_s: tuple[float, float, float],
    ) -> None:
        """Integrate one step of ``dt_s`` under body thrust, yaw moment, NED external force and current."""
        m_x, m_y, m_z, i_z = self.hull.mass_kg
        l_x, l_y, l_z, l_r = self.hull.linear_damping
        q_x, q_y, q_z, q_r = self.hull.quadratic_damping
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        ext_n, ext_e, ext_d = external_ned_n
        u = c * self.vn_rel + s * self.ve_rel
        v = -s * self.vn_rel + c * self.ve_rel
        fx = thrust_frd_n[0] + c * ext_n + s * ext_e
        fy = thrust_frd_n[1] - s * ext_n + c * ext_e
        u = (m_x * u + dt_s * fx) / (m_x + dt_s * (l_x + q_x * abs(u)))
        v = (m_y * v + dt_s * fy) / (m_y + dt_s * (l_y + q_y * abs(v)))
        r = self.yaw_rate_rad_s
        r = (i_z * r + dt_s * yaw_moment_nm) / (i_z + dt_s * (l_r + q_r * abs(r)))
        cur_n, cur_e, cur_d = current_ned_m_s
        self.vn_rel = c * u - s * v
        self.ve_rel = s * u + c * v
        if self.surface_locked:
            self.vd_rel = -cur_d
        else:
            w = self.vd_rel
            fz = thrust_frd_n[2] + ext_d
            self.vd_rel = (m_z * w + dt_s * fz) / (m_z + dt_s * (l_z + q_z * abs(w)))
        self.yaw_rate_rad_s = r
        yaw = self.yaw_rad + r * dt_s
        self.yaw_rad = (yaw + math.pi) % (2.0 * math.pi) - math.pi

        vn = self.vn_rel + cur_n
        ve = self.ve_rel + cur_e
        vd = 0.0 if self.surface_locked else self.vd_rel + cur_d
        self.north_m += vn * dt_s
        self.east_m += ve * dt_s
        if not self.surface_locked:
            down = self.down_m + vd * dt_s
            if down < self.min_down_m:
                # At the surface: the hull cannot rise further out of the water.
                down = self.min_down_m
                if vd < 0.0:
                    vd = 0.0
                    self.vd_rel = -cur_d
            self.down_m = down
        inv = 1.0 / dt_s
        self.acc_n = (vn - self.vn) * inv
        self.acc_e = (ve - self.ve) * inv
        self.acc_d = (vd - self.vd) * inv
        self.vn, self.ve, self.vd = vn, ve, vd

    def step_attitude(self, dt_s: float, params: AttitudeParams, roll_moment_nm: float, pitch_moment_nm: float) -> None:
        """Integrate roll and pitch one step under body moments (damping implicit, restoring explicit)."""
        (i_r, i_p), (l_r, l_p), (q_r, q_p), (k_r, k_p) = (
            params.inertia_kg_m2, params.linear_damping, params.quadratic_damping, params.restoring_nm_per_rad
        )
        p, q = self.roll_rate_rad_s, self.pitch_rate_rad_s
        p = (i_r * p + dt_s * (roll_moment_nm - k_r * math.sin(self.roll_rad))) / (i_r + dt_s * (l_r + q_r * abs(p)))
        q = (i_p * q + dt_s * (pitch_moment_nm - k_p * math.sin(self.pitch_rad))) / (i_p + dt_s * (l_p + q_p * abs(q)))
        self.roll_rate_rad_s, self.pitch_rate_rad_s = p, q
        self.roll_rad += p * dt_s
        self.pitch_rad += q * dt_s

    def set_attitude(self, roll_rad: float, pitch_rad: float, roll_rate_rad_s: float, pitch_rate_rad_s: float) -> None:
        """Impose roll and pitch from outside (a boat riding the waves)."""
        self.roll_rad, self.pitch_rad = roll_rad, pitch_rad
        self.roll_rate_rad_s, self.pitch_rate_rad_s = roll_rate_rad_s, pitch_rate_rad_s

    def set_ground_velocity(self, vn: float, ve: float, vd: float, current_ned_m_s: tuple[float, float, float]) -> None:
        """Overwrite the ground velocity (contact resolution), keeping the current."""
        self.vn, self.ve = vn, ve
        self.vd = 0.0 if self.surface_locked else vd
        self.vn_rel = vn - current_ned_m_s[0]
        self.ve_rel = ve - current_ned_m_s[1]
        self.vd_rel = self.vd - current_ned_m_s[2]
