"""What the ROV and boat EKFs share: a filterpy ``ExtendedKalmanFilter`` run on the vehicle's
clock, with chi-square innovation gating, counts, and angle helpers.

Time: every measurement carries the vehicle's time in seconds (``time_boot_ms / 1000``).
The filter predicts to that time, then updates. A measurement up to ``max_lag_s`` older than
the filter is applied at the filter's time (telemetry of one autopilot loop arrives a few ms
apart, in any order); an older one is ignored and counted as stale.

Gating: the normalised innovation squared ``nis = y' S^-1 y`` is compared with the
chi-square quantile of ``gate_probability`` for the measurement's dimension; above it the
measurement is rejected and counted. After ``reset_after_rejections`` consecutive rejections
of one kind the filter concludes that it, not the sensor, is wrong: the states that
measurement observes are re-initialised from it (their covariance reset) and the reset is
counted. Without this, a filter that drifted far (a long DVL dropout, say) would reject
every later fix.

Numerics: filterpy updates the covariance in Joseph form, ``P = (I-KH) P (I-KH)' + K R K'``,
which keeps P symmetric positive definite with the gated (hence sometimes large) R used here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

_RESET_VARIANCE = 1.0e6  # variance given to re-initialised states: the measurement takes over


def wrap_angle_rad(angle_rad: float) -> float:
    """``angle_rad`` wrapped to [-pi, pi)."""
    return (float(angle_rad) + math.pi) % (2.0 * math.pi) - math.pi


def rotation_frd_to_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """(3, 3) rotation taking body FRD vectors to NED (ZYX Euler angles, yaw 0 north,
    clockwise positive seen from above)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


@lru_cache(maxsize=64)
def chi2_threshold(probability: float, dof: int) -> float:
    """The chi-square quantile: the NIS a correct measurement stays under with ``probability``."""
    return float(chi2.ppf(probability, dof))


def constant_velocity_model(dt_s: float, axes_psd: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of a constant-velocity model with state [p_1..p_k, v_1..v_k] (positions, then
    velocities) driven by white acceleration of spectral density ``axes_psd[i]`` ((m/s^2)^2/Hz,
    i.e. m^2/s^3) on axis i.

    Q per axis is filterpy's ``Q_continuous_white_noise(dim=2)``, q * [[dt^3/3, dt^2/2],
    [dt^2/2, dt]], written out: it runs at every measurement of every vehicle, and building it
    through scipy's block_diag cost a millisecond each time.
    """
    k = len(axes_psd)
    F = np.eye(2 * k)
    F[:k, k:] = np.eye(k) * dt_s
    psd = np.asarray(axes_psd, dtype=float)
    Q = np.zeros((2 * k, 2 * k))
    idx = np.arange(k)
    Q[idx, idx] = psd * dt_s**3 / 3.0
    Q[idx, idx + k] = Q[idx + k, idx] = psd * dt_s**2 / 2.0
    Q[idx + k, idx + k] = psd * dt_s
    return F, Q


@dataclass(frozen=True)
class Innovation:
    """The last innovation of one measurement kind.

    ``y``: (dim_z,) measurement minus prediction (angles wrapped); ``S``: (dim_z, dim_z) its
    covariance; ``nis``: y' S^-1 y; ``threshold``: the gate; ``accepted``: used or rejected;
    ``reset``: the states it observes were re-initialised from it.
    """

    kind: str
    time_s: float
    y: np.ndarray
    S: np.ndarray
    nis: float
    threshold: float
    accepted: bool
    reset: bool = False


class GatedEkf:
    """A filterpy ExtendedKalmanFilter with gating, counts and the vehicle's clock.

    Subclasses give the process model (``_process``) and their measurements (``_measure``).

    Attributes:
        kf: the filterpy filter; ``kf.x`` (dim_x, 1) state, ``kf.P`` (dim_x, dim_x) covariance.
        time_s: vehicle time of the state (s), None before the first measurement.
        rejected: {kind: count} measurements refused by the gate.
        accepted: {kind: count} measurements used (resets included).
        resets: {kind: count} re-initialisations after consecutive rejections.
        ignored: {"<kind>_stale" | "<kind>_invalid": count} measurements too old, or not finite.
        innovations: {kind: Innovation} the last innovation of each kind.
    """

    def __init__(self, x0: np.ndarray, P0: np.ndarray, time_s: float | None, *, gate_probability: float,
                 max_lag_s: float, reset_after_rejections: int, angle_states: Sequence[int] = ()) -> None:
        if not 0.0 < gate_probability < 1.0:
            raise ValueError(f"gate_probability must be between 0 and 1 (e.g. 0.999), got {gate_probability}")
        if reset_after_rejections < 1:
            raise ValueError("reset_after_rejections must be at least 1")
        dim_x = len(x0)
        self.kf = ExtendedKalmanFilter(dim_x=dim_x, dim_z=1)
        self.kf.x = np.asarray(x0, dtype=float).reshape(dim_x, 1)
        self.kf.P = np.asarray(P0, dtype=float).copy()
        self.time_s = None if time_s is None else float(time_s)
        self.gate_probability = float(gate_probability)
        self.max_lag_s = float(max_lag_s)
        self.reset_after_rejections = int(reset_after_rejections)
        self._angle_states = tuple(angle_states)
        self.rejected: dict[str, int] = {}
        self.accepted: dict[str, int] = {}
        self.resets: dict[str, int] = {}
        self.ignored: dict[str, int] = {}
        self.innovations: dict[str, Innovation] = {}
        self._consecutive: dict[str, int] = {}

    # ------------------------------------------------------------------ public

    @property
    def covariance(self) -> np.ndarray:
        """(dim_x, dim_x) copy of the state covariance."""
        return self.kf.P.copy()

    @property
    def state(self) -> np.ndarray:
        """(dim_x,) copy of the state."""
        return self.kf.x[:, 0].copy()

    def predict(self, t_s: float) -> bool:
        """Propagate the state to vehicle time ``t_s``. False when ``t_s`` is more than
        ``max_lag_s`` older than the filter (nothing changes); a slightly older time is
        taken as now."""
        t_s = float(t_s)
        if not math.isfinite(t_s):
            return False
        if self.time_s is None:
            self.time_s = t_s
            return True
        dt = t_s - self.time_s
        if dt < 0.0:
            return -dt <= self.max_lag_s
        if dt == 0.0:
            return True
        F, Q = self._process(dt)
        self.kf.F, self.kf.Q = F, Q
        self.kf.predict()
        self._wrap_angles()
        self.time_s = t_s
        return True

    # ------------------------------------------------------------------ for subclasses

    def _process(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _count(self, table: dict[str, int], key: str) -> None:
        table[key] = table.get(key, 0) + 1

    def _measure(self, kind: str, t_s: float, z: np.ndarray, H: np.ndarray, R: np.ndarray,
                 angle_rows: Sequence[int] = (), gated: bool = True) -> bool:
        """Predict to ``t_s`` and apply the linear(ised) measurement z = H x + v, v ~ N(0, R),
        gated unless ``gated`` is False (the NIS is still recorded). ``angle_rows``: rows of z
        that are angles (their residual is wrapped)."""
        z = np.asarray(z, dtype=float).reshape(-1, 1)
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(R)) and math.isfinite(float(t_s))):
            self._count(self.ignored, f"{kind}_invalid")
            return False
        if not self.predict(t_s):
            self._count(self.ignored, f"{kind}_stale")
            return False
        rows = tuple(angle_rows)

        def residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            r = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
            for i in rows:
                r[i, 0] = wrap_angle_rad(r[i, 0])
            return r

        P = self.kf.P
        y = residual(z, H @ self.kf.x)
        S = H @ P @ H.T + R
        S = 0.5 * (S + S.T)
        nis = float((y.T @ np.linalg.solve(S, y)).item())
        threshold = chi2_threshold(self.gate_probability, z.shape[0])
        time_s = float(self.time_s) if self.time_s is not None else float(t_s)
        reset = False
        if gated and not (nis <= threshold):
            streak = self._consecutive.get(kind, 0) + 1
            self._consecutive[kind] = streak
            if streak < self.reset_after_rejections:
                self._count(self.rejected, kind)
                self.innovations[kind] = Innovation(kind, time_s, y[:, 0].copy(), S, nis, threshold, False)
                return False
            self._reinitialise(H)
            self._count(self.resets, kind)
            reset = True
        self._consecutive[kind] = 0
        self.kf.update(z, HJacobian=lambda _x: H, Hx=lambda x: H @ x, R=R, residual=residual)
        self.kf.P = 0.5 * (self.kf.P + self.kf.P.T)
        self._wrap_angles()
        self._count(self.accepted, kind)
        self.innovations[kind] = Innovation(kind, time_s, y[:, 0].copy(), S, nis, threshold, True, reset)
        return True

    def _reinitialise(self, H: np.ndarray) -> None:
        """Forget what the filter knows about the states ``H`` observes."""
        touched = np.any(H != 0.0, axis=0)
        P = self.kf.P.copy()
        P[touched, :] = 0.0
        P[:, touched] = 0.0
        P[touched, touched] = _RESET_VARIANCE
        self.kf.P = P

    def _wrap_angles(self) -> None:
        for i in self._angle_states:
            self.kf.x[i, 0] = wrap_angle_rad(self.kf.x[i, 0])
