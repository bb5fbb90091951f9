"""What a simulated Water Linked Underwater GPS (G2) measures: the documented, seeded error model.

The simulator's truth goes in at every step (``UgpsEmulation.step``); out come the API's
answers (``answers()``: the JSON of ``/position/global``, ``/position/acoustic/*`` and
``/position/master``), changing only at the device's update instants. The model (figures in
``UgpsErrorModel``; ``docs/ugps.md`` explains them):

- **Geometry.** The antenna (receivers) is on the boat, at the boat's position and
  ``antenna_depth_m`` below the surface, its 'Forward' along the boat's heading; or fixed at a
  plan north/east with a fixed heading (a tank, a pier). The acoustic position is the
  locator's in the antenna's frame: x forward, y to the right, z depth below the surface.
- **Update rate.** A new acoustic fix every 1/rate s, the rate falling with slant range from
  ``max_rate_hz`` (4 Hz, up to ``full_rate_range_m``) to ``min_rate_hz`` (1 Hz at
  ``max_range_m``), each interval jittered by +-10 %. Between fixes the answers do not change.
- **Latency.** A fix published at t describes the geometry at t - ``latency_s``.
- **Noise.** Per horizontal axis, Gaussian with sigma = ``range_fraction`` x slant range +
  ``floor_m`` (1 % + 0.1 m); the answer's ``std`` is that sigma (what the device cannot know,
  the bearing bias and outliers, is not in it).
- **Bearing.** The relative position is rotated by a bias drawn once per run (magnitude
  uniform in ``bearing_bias_deg``, 1-2 degrees, random sign) plus white noise
  (``bearing_noise_deg`` per fix): 1.5 degrees at 50 m is 1.3 m across the line of sight.
- **Outliers.** With ``outlier_probability`` (1 %) a fix is off by 5-20 m in a random
  horizontal direction (multipath).
- **Dropouts.** Starting at random (exponential, mean ``dropout_every_s`` apart), lasting
  ``dropout_s`` (2-8 s): no new fix, ``position_valid`` false. Likewise beyond ``max_range_m``.
- **Depth.** The Locator A1 has no depth sensor: without an external depth PUT within the last
  ``depth_timeout_s`` (simulated) there is no valid fix; z is the depth last sent.
- **Topside GPS and heading.** The master's position is the antenna's plus a Gauss-Markov
  error (``master_gps_sigma_m``, ``master_gps_tau_s``), updated at 1 Hz; its heading the true
  one plus white noise (``master_heading_noise_deg``). The global position is the topside's
  position and heading at the round's instant (its GNSS error, its heading noise) plus the
  measured relative position rotated by that heading.

Same seed, same errors. No clock but ``step``'s ``now_s``; not thread-safe (the server locks).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from coralguide.geodesy import GeoPoint
from sitl.mavlink.frames import SimFrame

_HISTORY_S = 5.0  # truth kept for the latency (more than any latency_s used)
_MASTER_PERIOD_S = 1.0  # /position/master: "Expected update frequency: 1 Hz"


@dataclass(frozen=True)
class UgpsErrorModel:
    """The error model's figures (see the module docstring); lengths m, angles degrees, s, Hz."""

    range_fraction: float = 0.01
    floor_m: float = 0.1
    bearing_bias_deg: tuple[float, float] = (1.0, 2.0)
    bearing_noise_deg: float = 0.3
    max_rate_hz: float = 4.0
    min_rate_hz: float = 1.0
    full_rate_range_m: float = 20.0
    max_range_m: float = 100.0
    latency_s: float = 0.5
    dropout_every_s: float = 120.0
    dropout_s: tuple[float, float] = (2.0, 8.0)
    outlier_probability: float = 0.01
    outlier_m: tuple[float, float] = (5.0, 20.0)
    depth_timeout_s: float = 2.0
    antenna_depth_m: float = 1.0
    master_gps_sigma_m: float = 0.3
    master_gps_tau_s: float = 60.0
    master_heading_noise_deg: float = 0.2
    hdop: float = 0.9
    numsats: int = 12

    def __post_init__(self) -> None:
        if not (0 < self.min_rate_hz <= self.max_rate_hz and 0 < self.full_rate_range_m < self.max_range_m):
            raise ValueError("UGPS model: need 0 < min_rate_hz <= max_rate_hz and 0 < full_rate_range_m < max_range_m")
        if not 0 <= self.latency_s < _HISTORY_S:
            raise ValueError(f"UGPS model: latency_s must be 0-{_HISTORY_S:g} s")

    def sigma_m(self, slant_m: float) -> float:
        """1-sigma per horizontal axis at slant range ``slant_m``."""
        return self.range_fraction * slant_m + self.floor_m

    def rate_hz(self, slant_m: float) -> float:
        """Acoustic update rate at slant range ``slant_m``."""
        span = (slant_m - self.full_rate_range_m) / (self.max_range_m - self.full_rate_range_m)
        return self.max_rate_hz - (self.max_rate_hz - self.min_rate_hz) * min(max(span, 0.0), 1.0)


@dataclass(frozen=True)
class UgpsFixRecord:
    """One acoustic fix as published (for tests and analysis; the API has no such record).
    ``true_*``: the geometry it describes, at ``described_s`` = ``published_s`` - latency."""

    published_s: float
    described_s: float
    valid: bool
    x_m: float
    y_m: float
    z_m: float
    std_m: float
    slant_m: float
    outlier: bool
    true_x_m: float
    true_y_m: float
    lat_deg: float
    lon_deg: float
    true_rov_ne_m: tuple[float, float]


class UgpsEmulation:
    """The Underwater GPS's measurements of one run (see the module docstring).

    ``origin``: the scenario's geodetic origin (plan NED origin); ``seed``: the run's;
    ``antenna_plan_ne_m``: None for an antenna on the boat, else its fixed plan north/east
    with ``antenna_heading_deg`` (clockwise from north) as its 'Forward'.
    """

    def __init__(self, origin: GeoPoint, seed: int, *, model: UgpsErrorModel | None = None,
                 antenna_plan_ne_m: Sequence[float] | None = None, antenna_heading_deg: float = 0.0) -> None:
        self.model = model or UgpsErrorModel()
        self.frame = SimFrame(origin)
        self.fixed_antenna = None if antenna_plan_ne_m is None else (float(antenna_plan_ne_m[0]), float(antenna_plan_ne_m[1]))
        self.fixed_heading_rad = math.radians(antenna_heading_deg)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x06B5]))
        m = self.model
        self.bearing_bias_deg = float(self._rng.uniform(*m.bearing_bias_deg) * self._rng.choice((-1.0, 1.0)))
        self._history_t: list[float] = []
        self._history: list[tuple[np.ndarray, np.ndarray, float, np.ndarray]] = []  # rov ned, antenna ne, heading, antenna v
        self._now_s: float | None = None
        self._next_fix_s: float | None = None
        self._next_master_s = 0.0
        self._dropout_until_s = -1.0
        self._next_dropout_s = float(self._rng.exponential(m.dropout_every_s)) if m.dropout_every_s > 0 else math.inf
        self._gps_error = self._rng.normal(0.0, m.master_gps_sigma_m, 2)
        self._master_heading_noise_rad = 0.0  # the topside heading's error at its last update
        self._depth: tuple[float, float, float] | None = None  # depth m, temp C, sim time received
        self.orientation_deg: float | None = None
        self.records: list[UgpsFixRecord] = []
        self._acoustic: dict[str, Any] = _acoustic_json(0.0, 0.0, 0.0, 0.0, False)
        self._global: dict[str, Any] | None = None
        self._master: dict[str, Any] | None = None

    # ------------------------------------------------------------------ inputs

    def step(self, now_s: float, rov_ned: Sequence[float], boat_ned: Sequence[float], boat_yaw_rad: float,
             boat_velocity_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """The truth at simulated time ``now_s``: the ROV's and the boat's NED positions (m),
        the boat's heading (rad, clockwise from north) and velocity (m/s)."""
        if self.fixed_antenna is not None:
            antenna, heading, velocity = np.array(self.fixed_antenna), self.fixed_heading_rad, np.zeros(2)
        else:
            antenna = np.asarray(boat_ned, dtype=float)[:2].copy()
            heading, velocity = float(boat_yaw_rad), np.asarray(boat_velocity_ned, dtype=float)[:2].copy()
        self._now_s = float(now_s)
        self._history_t.append(self._now_s)
        self._history.append((np.asarray(rov_ned, dtype=float).copy(), antenna, heading, velocity))
        cut = bisect.bisect_left(self._history_t, self._now_s - _HISTORY_S)
        if cut > 256:
            del self._history_t[:cut], self._history[:cut]
        if self._now_s >= self._next_master_s:
            self._update_master(self._now_s)
            self._next_master_s = self._now_s + _MASTER_PERIOD_S
        if self._next_fix_s is None:
            self._next_fix_s = self._now_s + self.model.latency_s  # the first round describes the start
        if self._now_s >= self._next_fix_s:
            slant = self._publish(self._now_s)
            rate = self.model.rate_hz(slant)
            self._next_fix_s = self._now_s + float(self._rng.uniform(0.9, 1.1)) / rate

    def set_external_depth(self, depth_m: float, temperature_c: float) -> None:
        """``PUT /api/v1/external/depth`` (received at the latest ``step``'s time)."""
        self._depth = (float(depth_m), float(temperature_c), self._now_s if self._now_s is not None else 0.0)

    # ------------------------------------------------------------------ outputs

    def answers(self) -> dict[str, dict[str, Any]]:
        """The JSON bodies now: keys "global", "acoustic", "master"."""
        master = self._master or _satellite_json(self.frame.origin.lat_deg, self.frame.origin.lon_deg, -1.0, -1.0, -1.0, 0, -1.0, -1)
        located = self._global or {**master, "fix_quality": 0, "hdop": -1, "numsats": -1, "orientation": -1, "cog": -1, "sog": -1}
        return {"global": dict(located), "acoustic": dict(self._acoustic), "master": dict(master)}

    @property
    def depth_fresh(self) -> bool:
        return (self._depth is not None and self._now_s is not None
                and self._now_s - self._depth[2] <= self.model.depth_timeout_s)

    # ------------------------------------------------------------------ model

    def _truth_at(self, t: float) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        i = bisect.bisect_right(self._history_t, t) - 1
        return self._history[max(i, 0)]

    def _update_master(self, now_s: float) -> None:
        m = self.model
        if m.master_gps_tau_s > 0:
            phi = math.exp(-_MASTER_PERIOD_S / m.master_gps_tau_s)
            self._gps_error = phi * self._gps_error + math.sqrt(1 - phi * phi) * self._rng.normal(0.0, m.master_gps_sigma_m, 2)
        _, antenna, heading, velocity = self._history[-1]
        self._master_heading_noise_rad = math.radians(self._rng.normal(0.0, m.master_heading_noise_deg))
        self._master_heading_rad = heading + self._master_heading_noise_rad
        position = antenna + self._gps_error
        point = self.frame.to_geodetic(np.array([position[0], position[1], 0.0]))
        speed = float(np.hypot(*velocity))
        cog = math.degrees(math.atan2(velocity[1], velocity[0])) % 360.0 if speed > 0.1 else -1.0
        self._master_position_ne = position
        self._master = _satellite_json(point.lat_deg, point.lon_deg, math.degrees(self._master_heading_rad) % 360.0,
                                       cog, speed * 3.6, 1, m.hdop, m.numsats)

    def _publish(self, now_s: float) -> float:
        """A new acoustic round at ``now_s``; returns its slant range (m)."""
        m = self.model
        described = now_s - m.latency_s
        rov, antenna, heading, _ = self._truth_at(described)
        d_n, d_e = rov[0] - antenna[0], rov[1] - antenna[1]
        ch, sh = math.cos(heading), math.sin(heading)
        true_x, true_y = ch * d_n + sh * d_e, -sh * d_n + ch * d_e
        slant = math.sqrt(d_n * d_n + d_e * d_e + (rov[2] - m.antenna_depth_m) ** 2)
        # the noise is drawn every round, valid or not
        bearing = math.radians(self.bearing_bias_deg + self._rng.normal(0.0, m.bearing_noise_deg))
        noise = self._rng.normal(0.0, 1.0, 2)
        outlier = bool(self._rng.random() < m.outlier_probability)
        outlier_m, outlier_dir = self._rng.uniform(*m.outlier_m), self._rng.uniform(0.0, 2 * math.pi)
        if self._next_dropout_s <= now_s:
            self._dropout_until_s = now_s + float(self._rng.uniform(*m.dropout_s))
            self._next_dropout_s = self._dropout_until_s + float(self._rng.exponential(m.dropout_every_s))
        valid = now_s >= self._dropout_until_s and slant <= m.max_range_m and self.depth_fresh
        sigma = m.sigma_m(slant)
        cb, sb = math.cos(bearing), math.sin(bearing)
        x = cb * true_x - sb * true_y + sigma * noise[0]
        y = sb * true_x + cb * true_y + sigma * noise[1]
        if outlier:
            x, y = x + outlier_m * math.cos(outlier_dir), y + outlier_m * math.sin(outlier_dir)
        z = self._depth[0] if self._depth is not None else 0.0
        lat = lon = math.nan
        if valid:
            self._acoustic = _acoustic_json(x, y, z, sigma, True)
            # the topside places the round with its GNSS and heading at the round's own instant (its
            # receiver interpolated), not with the 1 Hz /position/master answer, which on a moving boat
            # is up to a second (and metres) behind
            # the heading's own noise (drawn at the master's update), not the boat's turn since then: a
            # boat turning 30 degrees a second would otherwise swing a fix 9 m away by metres
            mh = heading + self._master_heading_noise_rad
            topside = antenna + self._gps_error
            n = topside[0] + math.cos(mh) * x - math.sin(mh) * y
            e = topside[1] + math.sin(mh) * x + math.cos(mh) * y
            point = self.frame.to_geodetic(np.array([n, e, z]))
            lat, lon = point.lat_deg, point.lon_deg
            self._global = _satellite_json(lat, lon, -1.0 if self.orientation_deg is None else self.orientation_deg,
                                           -1.0, -1.0, 1, m.hdop, m.numsats)
        else:
            self._acoustic = {**self._acoustic, "position_valid": False}
        self.records.append(UgpsFixRecord(now_s, described, valid, x, y, z, sigma, slant, outlier, true_x, true_y, lat, lon,
                                          (float(rov[0]), float(rov[1]))))
        if len(self.records) > 100_000:
            del self.records[:50_000]
        return slant


def _acoustic_json(x: float, y: float, z: float, std: float, valid: bool) -> dict[str, Any]:
    """``WaterlinkedAccousticPosition``: the G2 antenna's four receivers."""
    return {"position_valid": valid, "receiver_distance": [0.0] * 4, "receiver_nsd": [0.0] * 4,
            "receiver_rssi": [0.0] * 4, "receiver_valid": [1.0 if valid else 0.0] * 4,
            "std": round(std, 4), "x": round(x, 4), "y": round(y, 4), "z": round(z, 4)}


def _satellite_json(lat: float, lon: float, orientation: float, cog: float, sog_kmh: float, fix_quality: int,
                    hdop: float, numsats: int) -> dict[str, Any]:
    """``WlSatellitePosition``: -1 is the API's "no data"."""
    return {"lat": lat, "lon": lon, "orientation": round(orientation, 2), "cog": round(cog, 2), "sog": round(sog_kmh, 3),
            "fix_quality": fix_quality, "hdop": hdop, "numsats": numsats}
