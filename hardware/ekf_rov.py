"""The ROV's EKF (filterpy): DVL velocity, AHRS attitude and yaw rate, depth, position fixes.

State, plan frame (NED metres from the plan's origin), ``x`` shape (8, 1)::

    [north_m, east_m, down_m, v_north_m_s, v_east_m_s, v_down_m_s, yaw_rad, yaw_rate_rad_s]

Process: constant velocity driven by white acceleration (horizontal and vertical spectral
densities), constant yaw rate driven by white yaw acceleration; exact discretisation for any
step, so the filter runs at whatever rate measurements arrive.

Measurements (all gated, see ``hardware.ekf_core``):

- ``update_dvl``: the DVL's bottom-track velocity in the vehicle frame FRD (x forward,
  y right, z down), z = C(roll, pitch, yaw)' v_ned, with the attitude the AHRS reported for
  the DVL's time of validity. The attitude is taken as known and its uncertainty
  (``dvl_attitude_std_rad``) is added to the measurement noise through the Jacobian of the
  rotation, so a heading error of 0.02 rad at 0.5 m/s counts as 0.01 m/s of velocity noise.
- ``update_attitude``: yaw and yaw rate from the autopilot's ATTITUDE; roll and pitch are kept
  (``roll_rad``, ``pitch_rad``) for callers but are not states.
- ``update_depth``: depth (m, down positive) from the pressure sensor (``depth_from_pressure_m``).
- ``update_position``: a position fix in the plan frame (surface GPS through geodesy, an
  operator's fix, or the autopilot's reported position), each axis with its own std; a NaN
  axis is not measured.
- ``update_ugps``: a USBL fix (Water Linked Underwater GPS through ``hardware.ugps_feed``),
  plan-frame north/east with its horizontal 1-sigma and the time it describes, counted apart
  (kind "ugps") and late by design: the acoustics and the device's filter make a fix about
  0.5 s old when it arrives (see its docstring for how the lag is handled).

Between fixes the horizontal position is dead reckoning: its error grows with the DVL's
noise and, above all, with heading error. Not thread-safe: call from one thread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from hardware.ekf_core import GatedEkf, constant_velocity_model, rotation_frd_to_ned, wrap_angle_rad

GRAVITY_M_S2 = 9.80665
STANDARD_ATMOSPHERE_PA = 101325.0

# state indices
N, E, D, VN, VE, VD, YAW, YAW_RATE = range(8)
DIM_X = 8
_VELOCITY = slice(VN, VD + 1)


@dataclass(frozen=True)
class RovEkfConfig:
    """Noise and gating of the ROV's EKF (standard deviations unless a name says psd).

    ``*_accel_psd_m2_s3``: white-acceleration spectral density, (m/s^2)^2/Hz; the velocity's
    std grows as sqrt(psd * t) without measurements. ``yaw_accel_psd_rad2_s3`` likewise.
    ``dvl_min_std_m_s``: floor under the DVL's fom (a report claiming 0.1 mm/s is not trusted
    that far). ``gate_probability``: a correct measurement passes the gate this often.
    ``ugps_max_latency_s``: a USBL fix describing a time older than this behind the filter is
    ignored (counted ``ugps_stale``); ``ugps_min_std_m``: floor under a fix's stated sigma.
    ``gate_attitude``: gate the AHRS yaw too. Off by default: the AHRS is the filter's heading
    reference, and a constant-yaw-rate model would vote out real turns (ArduSub slews at up
    to 60 deg/s).
    """

    horizontal_accel_psd_m2_s3: float = 0.01
    vertical_accel_psd_m2_s3: float = 0.005
    yaw_accel_psd_rad2_s3: float = 0.2  # ArduSub slews yaw at up to 60 deg/s
    dvl_min_std_m_s: float = 0.005
    dvl_attitude_std_rad: float = 0.01
    yaw_std_rad: float = 0.02
    yaw_rate_std_rad_s: float = 0.01
    depth_std_m: float = 0.02
    initial_position_std_m: float = 0.5
    initial_velocity_std_m_s: float = 0.2
    initial_yaw_std_rad: float = math.pi
    initial_yaw_rate_std_rad_s: float = 0.2
    gate_probability: float = 0.999
    gate_attitude: bool = False
    max_lag_s: float = 0.25
    reset_after_rejections: int = 5
    ugps_max_latency_s: float = 3.0
    ugps_min_std_m: float = 0.1


def depth_from_pressure_m(pressure_pa: float, surface_pressure_pa: float = STANDARD_ATMOSPHERE_PA,
                          water_density_kg_m3: float = 1000.0) -> float:
    """Depth (m, down positive) of a pressure sensor reading ``pressure_pa`` (absolute), as
    ArduSub computes it: (p - p_surface) / (rho g). ``surface_pressure_pa``: the reading at the
    surface (ArduSub captures it at boot); fresh water 1000 kg/m^3, sea about 1025."""
    return (float(pressure_pa) - float(surface_pressure_pa)) / (water_density_kg_m3 * GRAVITY_M_S2)


class RovEkf(GatedEkf):
    """Plan-frame position, velocity and yaw of the ROV from its DVL, AHRS and depth sensor.

    Args:
        config: noise and gating.
        position_ned: (3,) where the ROV is at ``time_s`` (its registration: the plan start,
            or an operator's fix), metres in the plan frame.
        time_s: the vehicle's clock (s since its boot) at that moment.
        velocity_ned: (3,) initial velocity, m/s (at rest by default).
        yaw_rad: initial yaw if known (its std is ``initial_yaw_std_rad``).

    Attributes (beside those of ``GatedEkf``: ``kf``, ``time_s``, ``rejected``, ``accepted``,
    ``resets``, ``ignored``, ``innovations``):
        position_ned: (3,) m; velocity_ned: (3,) m/s; yaw_rad, yaw_rate_rad_s: float;
        covariance: (8, 8); position_std_m: (3,); velocity_std_m_s: (3,); yaw_std_rad: float;
        roll_rad, pitch_rad: the last attitude given (None before one).
    """

    def __init__(self, config: RovEkfConfig, position_ned: Sequence[float], time_s: float, *,
                 velocity_ned: Sequence[float] = (0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> None:
        c = config
        x0 = np.zeros(DIM_X)
        x0[N:D + 1] = np.asarray(position_ned, dtype=float).reshape(3)
        x0[_VELOCITY] = np.asarray(velocity_ned, dtype=float).reshape(3)
        x0[YAW] = wrap_angle_rad(yaw_rad)
        P0 = np.diag([c.initial_position_std_m**2] * 3 + [c.initial_velocity_std_m_s**2] * 3
                     + [c.initial_yaw_std_rad**2, c.initial_yaw_rate_std_rad_s**2])
        super().__init__(x0, P0, time_s, gate_probability=c.gate_probability, max_lag_s=c.max_lag_s,
                         reset_after_rejections=c.reset_after_rejections, angle_states=(YAW,))
        self.config = c
        self.roll_rad: float | None = None
        self.pitch_rad: float | None = None
        self._H_velocity = np.zeros((3, DIM_X))

    # ------------------------------------------------------------------ estimates

    @property
    def position_ned(self) -> np.ndarray:
        return self.kf.x[N:D + 1, 0].copy()

    @property
    def velocity_ned(self) -> np.ndarray:
        return self.kf.x[_VELOCITY, 0].copy()

    @property
    def yaw_rad(self) -> float:
        return float(self.kf.x[YAW, 0])

    @property
    def yaw_rate_rad_s(self) -> float:
        return float(self.kf.x[YAW_RATE, 0])

    @property
    def position_std_m(self) -> np.ndarray:
        return np.sqrt(np.diag(self.kf.P)[N:D + 1])

    @property
    def velocity_std_m_s(self) -> np.ndarray:
        return np.sqrt(np.diag(self.kf.P)[_VELOCITY])

    @property
    def yaw_std_rad(self) -> float:
        return float(math.sqrt(self.kf.P[YAW, YAW]))

    # ------------------------------------------------------------------ model

    def _process(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        F = np.eye(DIM_X)
        Q = np.zeros((DIM_X, DIM_X))
        f, q = constant_velocity_model(dt_s, (c.horizontal_accel_psd_m2_s3, c.horizontal_accel_psd_m2_s3,
                                              c.vertical_accel_psd_m2_s3))
        F[:6, :6], Q[:6, :6] = f, q
        f, q = constant_velocity_model(dt_s, (c.yaw_accel_psd_rad2_s3,))
        F[YAW:, YAW:], Q[YAW:, YAW:] = f, q
        return F, Q

    # ------------------------------------------------------------------ measurements

    def update_dvl(self, t_s: float, velocity_frd_m_s: Sequence[float], roll_rad: float, pitch_rad: float,
                   yaw_rad: float, fom_m_s: float, *, covariance_frd: np.ndarray | None = None) -> bool:
        """A valid DVL bottom-track velocity (vehicle frame FRD, m/s) at vehicle time ``t_s``,
        with the attitude at that time and the report's fom (m/s). ``covariance_frd`` (3, 3),
        if given, replaces fom^2 * I (the floor still applies). False: rejected or ignored."""
        c = self.config
        z = np.asarray(velocity_frd_m_s, dtype=float).reshape(3)
        angles = (float(roll_rad), float(pitch_rad), float(yaw_rad))
        if not (all(math.isfinite(a) for a in angles) and math.isfinite(float(fom_m_s))):
            self._count(self.ignored, "dvl_invalid")
            return False
        C = rotation_frd_to_ned(*angles)
        H = self._H_velocity.copy()
        H[:, _VELOCITY] = C.T
        std = max(float(fom_m_s), c.dvl_min_std_m_s)
        R = np.eye(3) * std**2 if covariance_frd is None else np.asarray(covariance_frd, dtype=float) + np.eye(3) * c.dvl_min_std_m_s**2
        # attitude uncertainty through the rotation: d(C' v)/d(roll, pitch, yaw) at the state's velocity
        if c.dvl_attitude_std_rad > 0.0:
            if not self.predict(t_s):
                self._count(self.ignored, "dvl_stale")
                return False
            v = self.kf.x[_VELOCITY, 0]
            J = np.empty((3, 3))
            h = 1e-6
            for i in range(3):
                plus, minus = list(angles), list(angles)
                plus[i] += h
                minus[i] -= h
                J[:, i] = (rotation_frd_to_ned(*plus).T @ v - rotation_frd_to_ned(*minus).T @ v) / (2 * h)
            R = R + (J @ J.T) * c.dvl_attitude_std_rad**2
        return self._measure("dvl", t_s, z, H, R)

    def update_attitude(self, t_s: float, roll_rad: float, pitch_rad: float, yaw_rad: float,
                        yaw_rate_rad_s: float | None = None) -> bool:
        """The AHRS attitude (rad; yaw 0 north, clockwise positive) and yaw rate (rad/s)."""
        c = self.config
        if math.isfinite(float(roll_rad)) and math.isfinite(float(pitch_rad)):
            self.roll_rad, self.pitch_rad = float(roll_rad), float(pitch_rad)
        if yaw_rate_rad_s is None:
            H = np.zeros((1, DIM_X))
            H[0, YAW] = 1.0
            return self._measure("attitude", t_s, np.array([yaw_rad]), H, np.array([[c.yaw_std_rad**2]]), angle_rows=(0,),
                                 gated=c.gate_attitude)
        H = np.zeros((2, DIM_X))
        H[0, YAW] = 1.0
        H[1, YAW_RATE] = 1.0
        R = np.diag([c.yaw_std_rad**2, c.yaw_rate_std_rad_s**2])
        return self._measure("attitude", t_s, np.array([yaw_rad, yaw_rate_rad_s]), H, R, angle_rows=(0,),
                             gated=c.gate_attitude)

    def update_depth(self, t_s: float, depth_m: float) -> bool:
        """Depth (m, down positive) from the pressure sensor."""
        H = np.zeros((1, DIM_X))
        H[0, D] = 1.0
        return self._measure("depth", t_s, np.array([depth_m]), H, np.array([[self.config.depth_std_m**2]]))

    def update_position(self, t_s: float, position_ned: Sequence[float], std_m: float | Sequence[float]) -> bool:
        """A position fix in the plan frame (m) with its std (m, one for all axes or one per
        axis). A NaN axis (e.g. down from a surface GPS) is not measured."""
        p = np.asarray(position_ned, dtype=float).reshape(3)
        std = np.broadcast_to(np.asarray(std_m, dtype=float), (3,))
        axes = [i for i in range(3) if math.isfinite(p[i])]
        if not axes or not all(math.isfinite(std[i]) and std[i] > 0 for i in axes):
            self._count(self.ignored, "position_invalid")
            return False
        H = np.zeros((len(axes), DIM_X))
        for row, axis in enumerate(axes):
            H[row, axis] = 1.0
        return self._measure("position", t_s, p[axes], H, np.diag(std[axes] ** 2))

    # ------------------------------------------------------------------ USBL

    def update_ugps(self, position_plan_ne_m: Sequence[float], sigma_m: float, time_s: float) -> bool:
        """A USBL fix: plan-frame (north, east) in metres of the ROV, its horizontal 1-sigma
        per axis (m, floored at ``ugps_min_std_m``), and the vehicle time it describes (s: the
        receive time minus the fix's stated latency). True: used; False: gated out or ignored.

        Gate: the fix's normalised innovation squared against the chi-square quantile of
        ``gate_probability`` for 2 degrees of freedom (13.8 at the default 0.999, i.e. an
        isolated 5-20 m outlier on a filter that knows itself to a metre is refused); each
        refusal counts in ``rejected["ugps"]``, each use in ``accepted["ugps"]``. After
        ``reset_after_rejections`` refusals in a row the filter takes the fix (its horizontal
        position re-initialised, ``resets["ugps"]``): dead reckoning that drifted far is the
        fault then, not the USBL.

        Latency: a fix at most ``max_lag_s`` behind the filter is applied at the filter's time,
        as any measurement. An older one (up to ``ugps_max_latency_s``) is applied late: moved
        forward by the filter's own displacement since then, ``v * lag``, with the
        uncertainty of that displacement added to its variance, ``lag^2 P_vv + q lag^3 / 3``
        (velocity uncertainty and the horizontal process noise over the lag); the
        correlation between the moved fix and the velocity state is ignored, which only
        overstates the fix's variance. Older still: ignored, counted ``ugps_stale``.
        """
        c = self.config
        z = np.asarray(position_plan_ne_m, dtype=float).reshape(2)
        sigma = float(sigma_m)
        t = float(time_s)
        if not (np.all(np.isfinite(z)) and math.isfinite(sigma) and sigma >= 0.0 and math.isfinite(t)):
            self._count(self.ignored, "ugps_invalid")
            return False
        sigma = max(sigma, c.ugps_min_std_m)
        H = np.zeros((2, DIM_X))
        H[0, N] = H[1, E] = 1.0
        R = np.eye(2) * sigma**2
        lag = 0.0 if self.time_s is None else self.time_s - t
        if lag <= c.max_lag_s:
            return self._measure("ugps", t, z, H, R)
        if lag > c.ugps_max_latency_s:
            self._count(self.ignored, "ugps_stale")
            return False
        v = self.kf.x[VN:VE + 1, 0]
        P_vv = self.kf.P[VN:VE + 1, VN:VE + 1]
        R = R + lag**2 * P_vv + np.eye(2) * c.horizontal_accel_psd_m2_s3 * lag**3 / 3.0
        return self._measure("ugps", float(self.time_s), z + v * lag, H, R)  # type: ignore[arg-type]

    @property
    def ugps_accepted(self) -> int:
        """USBL fixes used (resets included)."""
        return self.accepted.get("ugps", 0)

    @property
    def ugps_rejected(self) -> int:
        """USBL fixes refused by the gate."""
        return self.rejected.get("ugps", 0)
