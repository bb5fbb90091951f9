"""Surface waves for the boat: heave, roll and pitch from a sea state, as a seeded sum of swells.

The sea state is the WMO / Douglas code (0 calm, glassy ... 6 very rough); its
significant wave height ``Hs`` is the middle of the code's band (0, 0.05, 0.3, 0.875,
1.875, 3.25, 5 m; fractional codes interpolate) and the peak period of a wind sea that
height is about ``Tp = 5 s * sqrt(Hs / 1 m)`` (at least 1 s). The elevation is a sum of
``components`` long-crested waves sampled from the Pierson-Moskowitz spectrum between
0.6 and 3 times the peak frequency, each with a seeded phase and a direction within
+-30 degrees of the mean, deep-water wavenumber ``k = w^2 / g``.

The hull follows the surface averaged over its length (pitch) and beam (roll): each
component's slope is scaled by ``|sinc(k L cos(b) / 2)|`` (``|sinc(k B sin(b) / 2)|``),
``b`` the angle between the wave and the bow, so chop much shorter than the boat barely
rocks it while swell tips it with the wave slope. Heave is the averaged elevation. No
resonance, no effect on the horizontal motion (the hull model stays on the surface).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY_M_S2 = 9.80665
# Significant wave height [m] at WMO sea state codes 0..6 (middle of each band).
SEA_STATE_HS_M = (0.0, 0.05, 0.3, 0.875, 1.875, 3.25, 5.0)
MAX_SEA_STATE = len(SEA_STATE_HS_M) - 1
_YAW_STEP_RAD = 0.01  # the hull factors are kept while the heading moves less than this


def significant_wave_height_m(sea_state: float) -> float:
    """Hs [m] of a (possibly fractional) sea state code 0..6; ValueError outside."""
    if not 0.0 <= sea_state <= MAX_SEA_STATE:
        raise ValueError(f"sea state {sea_state:g} is outside 0..{MAX_SEA_STATE} (WMO code: 0 calm ... 6 very rough)")
    low = int(math.floor(sea_state))
    high = min(low + 1, MAX_SEA_STATE)
    frac = sea_state - low
    return SEA_STATE_HS_M[low] + frac * (SEA_STATE_HS_M[high] - SEA_STATE_HS_M[low])


@dataclass(frozen=True)
class WaveParams:
    """A sea and the hull riding it. ``direction_rad`` is where the waves travel to (0 north,
    clockwise); None draws it from the seed."""

    sea_state: float = 0.0
    direction_rad: float | None = None
    components: int = 8
    hull_length_m: float = 1.2  # BlueBoat
    hull_beam_m: float = 1.0


@dataclass
class WaveMotion:
    """The hull's wave motion at one instant: heave (down positive) and tilt, with rates."""

    heave_down_m: float = 0.0
    heave_rate_m_s: float = 0.0
    heave_accel_m_s2: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    roll_rate_rad_s: float = 0.0
    pitch_rate_rad_s: float = 0.0


def _sinc(x: float) -> float:
    return 1.0 if abs(x) < 1e-9 else math.sin(x) / x


class WaveField:
    """The wave field of ``params`` (see the module docstring); ``motion`` samples it."""

    def __init__(self, params: WaveParams, seed: int) -> None:
        self.params = params
        self.hs_m = significant_wave_height_m(params.sea_state)
        rng = np.random.default_rng(seed)
        self.peak_period_s = max(1.0, 5.0 * math.sqrt(self.hs_m))
        mean_dir = params.direction_rad if params.direction_rad is not None else float(rng.uniform(-math.pi, math.pi))
        self.direction_rad = mean_dir
        n = max(1, int(params.components))
        wp = 2.0 * math.pi / self.peak_period_s
        omegas = np.linspace(0.6 * wp, 3.0 * wp, n)
        dw = float(omegas[1] - omegas[0]) if n > 1 else wp
        spectrum = 5.0 / 16.0 * self.hs_m**2 * wp**4 * omegas**-5.0 * np.exp(-1.25 * (wp / omegas) ** 4)
        amps = np.sqrt(2.0 * spectrum * dw)
        phases = rng.uniform(0.0, 2.0 * math.pi, n)
        dirs = mean_dir + rng.uniform(-math.radians(30.0), math.radians(30.0), n)
        # Per component: amplitude, omega, k, phase, cos/sin of its direction.
        self._components = [
            (float(a), float(w), float(w * w / GRAVITY_M_S2), float(ph), math.cos(d), math.sin(d))
            for a, w, ph, d in zip(amps, omegas, phases, dirs)
            if a > 0.0
        ]
        self._factors: list[tuple[float, float, float, float]] | None = None
        self._factors_yaw = 0.0

    @property
    def calm(self) -> bool:
        return not self._components

    def motion(self, time_s: float, north_m: float, east_m: float, yaw_rad: float) -> WaveMotion:
        """Heave and tilt of a hull at (north, east) heading ``yaw_rad`` at ``time_s``."""
        out = WaveMotion()
        if not self._components:
            return out
        factors = self._hull_factors(yaw_rad)
        heave = heave_rate = heave_acc = roll = pitch = roll_rate = pitch_rate = 0.0
        for (a, w, k, ph, cd, sd), (f_len, f_beam, c_rel, s_rel) in zip(self._components, factors):
            theta = k * (cd * north_m + sd * east_m) - w * time_s + ph
            ct, st = math.cos(theta), math.sin(theta)
            f_area = f_len * f_beam * a
            heave -= f_area * ct
            heave_rate -= f_area * w * st
            heave_acc += f_area * w * w * ct
            slope, slope_rate = -a * k * st, a * k * w * ct  # d(elevation)/ds along the wave and its rate
            pitch += f_len * c_rel * slope
            pitch_rate += f_len * c_rel * slope_rate
            roll -= f_beam * s_rel * slope
            roll_rate -= f_beam * s_rel * slope_rate
        out.heave_down_m, out.heave_rate_m_s, out.heave_accel_m_s2 = heave, heave_rate, heave_acc
        out.roll_rad, out.pitch_rad, out.roll_rate_rad_s, out.pitch_rate_rad_s = roll, pitch, roll_rate, pitch_rate
        return out

    def _hull_factors(self, yaw_rad: float) -> list[tuple[float, float, float, float]]:
        """Per component: the length and beam averaging factors and the wave's direction
        relative to the bow (cos, sin); recomputed only when the heading moved."""
        if self._factors is not None and abs(yaw_rad - self._factors_yaw) < _YAW_STEP_RAD:
            return self._factors
        cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
        half_l, half_b = 0.5 * self.params.hull_length_m, 0.5 * self.params.hull_beam_m
        factors = []
        for _a, _w, k, _ph, cd, sd in self._components:
            c_rel = cd * cy + sd * sy  # cos of (wave direction - yaw)
            s_rel = sd * cy - cd * sy
            factors.append((abs(_sinc(k * half_l * c_rel)), abs(_sinc(k * half_b * s_rel)), c_rel, s_rel))
        self._factors, self._factors_yaw = factors, yaw_rad
        return factors
