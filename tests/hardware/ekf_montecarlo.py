"""Monte-Carlo runs for the EKFs' consistency tests: truth drawn from each filter's own process
model (exactly discretised white acceleration), measurements with the noise the filter is
told, NEES = e' P^-1 e at regular checkpoints."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d
from scipy.stats import chi2

from hardware.ekf_boat import BoatEkf, BoatEkfConfig
from hardware.ekf_core import constant_velocity_model, rotation_frd_to_ned, wrap_angle_rad
from hardware.ekf_rov import RovEkf, RovEkfConfig
from hardware.frames import GeoPoint

ORIGIN = (56.0, 2.0, 0.0)


@dataclass
class NeesResult:
    nees: np.ndarray  # (runs, checkpoints) full state
    nees_position: np.ndarray  # (runs, checkpoints) position block
    dim: int
    dim_position: int

    def fraction_inside(self, nees: np.ndarray, dim: int, probability: float = 0.95) -> float:
        """Fraction of checkpoints whose run-averaged NEES lies in the two-sided chi-square
        interval of ``probability`` (Bar-Shalom's test)."""
        runs = nees.shape[0]
        lo, hi = chi2.ppf([(1 - probability) / 2, (1 + probability) / 2], runs * dim) / runs
        mean = nees.mean(axis=0)
        return float(np.mean((mean >= lo) & (mean <= hi)))


def _cv_noise(dt_s: float, psds: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    F, Q = constant_velocity_model(dt_s, psds)
    return F, np.linalg.cholesky(Q)


def _nees(e: np.ndarray, P: np.ndarray) -> float:
    return float(e @ np.linalg.solve(P, e))


def rov_runs(runs: int, duration_s: float = 40.0, dt_s: float = 0.1, seed: int = 7,
             config: RovEkfConfig = RovEkfConfig(), fix_every_s: float = 15.0) -> NeesResult:
    """The ROV: DVL and attitude at 10 Hz, depth at 5 Hz, a 0.5 m position fix every 15 s."""
    c = config
    F6, L6 = _cv_noise(dt_s, (c.horizontal_accel_psd_m2_s3,) * 2 + (c.vertical_accel_psd_m2_s3,))
    F2, L2 = _cv_noise(dt_s, (c.yaw_accel_psd_rad2_s3,))
    steps = int(round(duration_s / dt_s))
    fix_every = int(round(fix_every_s / dt_s))
    check_every = int(round(1.0 / dt_s))
    out, out_p = [], []
    for run in range(runs):
        rng = np.random.default_rng([seed, run])
        x = np.zeros(8)
        x[:3] = rng.normal(0.0, c.initial_position_std_m, 3) + np.array([10.0, -5.0, 8.0])
        x[3:6] = rng.normal(0.0, c.initial_velocity_std_m_s, 3)
        x[6] = rng.uniform(-math.pi, math.pi)
        x[7] = rng.normal(0.0, c.initial_yaw_rate_std_rad_s)
        t = 1000.0
        ekf = RovEkf(c, position_ned=(10.0, -5.0, 8.0), time_s=t)
        nees, nees_p = [], []
        for k in range(1, steps + 1):
            x[:6] = F6 @ x[:6] + L6 @ rng.normal(size=6)
            x[6:] = F2 @ x[6:] + L2 @ rng.normal(size=2)
            t += dt_s
            roll, pitch = 0.05 * math.sin(0.3 * t), 0.03 * math.cos(0.2 * t)
            ahrs = np.array([roll, pitch, x[6]]) + rng.normal(0.0, c.dvl_attitude_std_rad, 3)
            ekf.update_attitude(t, ahrs[0], ahrs[1], x[6] + rng.normal(0.0, c.yaw_std_rad),
                                x[7] + rng.normal(0.0, c.yaw_rate_std_rad_s))
            fom = 0.005
            v_frd = rotation_frd_to_ned(roll, pitch, x[6]).T @ x[3:6] + rng.normal(0.0, fom, 3)
            ekf.update_dvl(t, v_frd, ahrs[0], ahrs[1], ahrs[2], fom)
            if k % 2 == 0:
                ekf.update_depth(t, x[2] + rng.normal(0.0, c.depth_std_m))
            if k % fix_every == 0:
                ekf.update_position(t, x[:3] + rng.normal(0.0, 0.5, 3), 0.5)
            if k % check_every == 0:
                e = ekf.state - x
                e[6] = wrap_angle_rad(e[6])
                P = ekf.covariance
                nees.append(_nees(e, P))
                nees_p.append(_nees(e[:3], P[:3, :3]))
        out.append(nees)
        out_p.append(nees_p)
    return NeesResult(np.array(out), np.array(out_p), 8, 3)


def boat_runs(runs: int, duration_s: float = 40.0, dt_s: float = 0.1, seed: int = 11,
              config: BoatEkfConfig = BoatEkfConfig(), eph_m: float = 0.5) -> NeesResult:
    """The boat: heading at 10 Hz, GPS (position and velocity) and course/speed at 5 Hz."""
    c = config
    F4, L4 = _cv_noise(dt_s, (c.accel_psd_m2_s3,) * 2)
    F2, L2 = _cv_noise(dt_s, (c.yaw_accel_psd_rad2_s3,))
    steps = int(round(duration_s / dt_s))
    check_every = int(round(1.0 / dt_s))
    out, out_p = [], []
    lat0, lon0, alt0 = ORIGIN
    for run in range(runs):
        rng = np.random.default_rng([seed, run])
        x = np.zeros(6)
        x[:2] = rng.uniform(-50.0, 50.0, 2)
        x[2:4] = rng.normal(0.0, c.initial_velocity_std_m_s, 2)
        x[4] = rng.uniform(-math.pi, math.pi)
        x[5] = rng.normal(0.0, c.initial_yaw_rate_std_rad_s)
        t = 50.0
        ekf = BoatEkf(c, origin=GeoPoint(*ORIGIN))
        nees, nees_p = [], []
        for k in range(1, steps + 1):
            x[:4] = F4 @ x[:4] + L4 @ rng.normal(size=4)
            x[4:] = F2 @ x[4:] + L2 @ rng.normal(size=2)
            t += dt_s
            ekf.update_heading(t, wrap_angle_rad(x[4] + rng.normal(0.0, c.heading_std_rad)))
            if k % 2 == 0:
                n, e = x[:2] + rng.normal(0.0, eph_m, 2)
                lat, lon, _ = pymap3d.ned2geodetic(n, e, 0.0, lat0, lon0, alt0)
                v = np.array([x[2], x[3], 0.0]) + np.append(rng.normal(0.0, c.gps_velocity_std_m_s, 2), 0.0)
                ekf.update_gps(t, float(lat), float(lon), eph_m, velocity_ned=v)
                speed = math.hypot(x[2], x[3])
                course = math.atan2(x[3], x[2])
                # the receiver's course error shrinks with speed as the filter assumes
                sigma_course = max(speed * c.course_std_rad, c.speed_std_m_s) / max(speed, 1e-6)
                ekf.update_course_speed(t, course + rng.normal(0.0, min(sigma_course, 0.5)),
                                        max(speed + rng.normal(0.0, c.speed_std_m_s), 0.0))
            if k % check_every == 0 and k > 10:
                err = ekf.state - x
                err[4] = wrap_angle_rad(err[4])
                P = ekf.covariance
                nees.append(_nees(err, P))
                nees_p.append(_nees(err[:2], P[:2, :2]))
        out.append(nees)
        out_p.append(nees_p)
    return NeesResult(np.array(out), np.array(out_p), 6, 2)
