"""The ROV registered, and its map kept, by the Water Linked Underwater GPS (USBL).

The autopilot dead-reckons the ROV's position (``LOCAL_POSITION_NED``) from its DVL; the map
between that frame and the plan's (``hardware.frames.FrameMap``, a translation) is what
registration sets. With a USBL the map can be measured, and kept: each fix (plan north/east,
its 1-sigma, the vehicle time it describes, from ``hardware.ugps_feed``) against where the
autopilot put the ROV at that same instant (``LocalHistory``, its reported positions
interpolated, for the fix's latency) is one measurement of the map's offset.

- ``register_by_ugps``: the offset averaged over a window of fixes (outliers more than
  ``outlier_m`` from the median left out), with its 1-sigma: the fixes' noise over their number,
  plus the part that averaging cannot remove (the bearing error, ``bearing_sigma_rad`` of the
  range). The ROV need not be at rest: each fix is paired with the ROV's own position then.
- ``MapCorrector``: in flight, a Kalman filter (filterpy) on the offset, a random walk at
  ``drift_m_s`` plus ``drift_per_m`` of the ROV's speed (the dead reckoning drifts with the
  distance it travels), and on the topside's bearing bias (a constant
  rotation of every antenna-to-ROV vector: an error across the line of sight of range times
  bias, which no averaging removes; observable as the boat and the ROV move around each
  other, from the antenna's position, the boat's), each fix gated (chi-square, 2 degrees of freedom;
  every refusal counted; after ``reset_after`` refusals in a row that agree with each other
  (within ``restart_spread`` sigmas of their median) the filter restarts on their median, the
  dead reckoning being the fault then; refusals that disagree among themselves are multipath,
  outliers or a topside turning, and stay refused). The map follows the filter at a bounded rate: at most
  every ``period_s``, at most ``max_rate_m_s`` of correction per second, not for less than
  ``deadband_m``; each correction is a ``ugps`` event with its size, so that targets are flown
  where the ROV really is, and the log says by how much the belief was moved.

See docs/ugps.md.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np
from filterpy.kalman import KalmanFilter

from coralguide.geodesy import GeoPoint
from hardware.frames import FrameMap
from hardware.ugps_feed import UgpsFeed, UgpsFix, fix_to_plan_ne
from hardware.vehicle import VehicleAdapter
from mission.executor.registration import Registration

_CHI2_2DOF_999 = 13.82  # chi-square quantile, 2 degrees of freedom, probability 0.999
_BIAS_WANDER_RAD_S = math.radians(0.01)  # the bearing bias is the topside's alignment: all but constant


@dataclass(frozen=True)
class UgpsOptions:
    """Times are vehicle seconds, distances metres."""

    window_s: float = 5.0  # registration: fixes over this long ...
    min_fixes: int = 4  # ... and at least this many
    wait_s: float = 20.0  # for them, at most
    outlier_m: float = 3.0
    bearing_sigma_rad: float = math.radians(1.5)  # the bias averaging leaves (Water Linked: 1-2 degrees)
    drift_m_s: float = 0.01  # how fast the dead reckoning's offset may wander at rest ...
    drift_per_m: float = 0.1  # ... and per metre travelled (a DVL's 1-4 degrees of heading and 0.5-2 % of scale)
    min_sigma_m: float = 0.1
    reset_after: int = 8
    restart_spread: float = 4.0  # ... if those fixes lie within this many of their sigmas of their median
    period_s: float = 1.0
    max_rate_m_s: float = 0.2  # a correction never moves a target faster than this
    deadband_m: float = 0.03  # the fixes' noise is not chased


class LocalHistory:
    """The ROV's reported local positions (vehicle time, LOCAL_POSITION_NED) of the last
    ``keep_s``, interpolated at a fix's time. Fed by the adapter's telemetry (its link's thread)."""

    def __init__(self, adapter: VehicleAdapter, *, keep_s: float = 10.0) -> None:
        self.adapter = adapter
        self.keep_s = keep_s
        self._rows: deque[tuple[float, float, float]] = deque()
        self._lock = threading.Lock()
        adapter.telemetry.on_update(self._on_update)

    def _on_update(self, msg_type: str) -> None:
        if msg_type != "LOCAL_POSITION_NED":
            return
        state = self.adapter.state()
        if state.local_time_s is None or state.local_position_ned is None:
            return
        t, p = float(state.local_time_s), state.local_position_ned
        with self._lock:
            if self._rows and t <= self._rows[-1][0]:
                return
            self._rows.append((t, float(p[0]), float(p[1])))
            while self._rows and self._rows[0][0] < t - self.keep_s:
                self._rows.popleft()

    def local_ne_at(self, time_s: float) -> np.ndarray | None:
        """Local north/east at ``time_s`` (None outside what is kept, or more than 0.5 s past the newest)."""
        with self._lock:
            rows = np.array(self._rows) if self._rows else None
        if rows is None or time_s < rows[0, 0] or time_s > rows[-1, 0] + 0.5:
            return None
        if time_s >= rows[-1, 0]:
            return rows[-1, 1:].copy()
        return np.array([np.interp(time_s, rows[:, 0], rows[:, 1]), np.interp(time_s, rows[:, 0], rows[:, 2])])


class UgpsFixes:
    """The feed's fixes (its thread) kept for the executor's (``drain``) and registration's use."""

    def __init__(self, feed_factory: Callable[[Callable[[UgpsFix], None]], UgpsFeed], plan_origin: GeoPoint) -> None:
        self.plan_origin = plan_origin
        self._lock = threading.Lock()
        self._new: list[UgpsFix] = []
        self.feed = feed_factory(self._on_fix)

    def _on_fix(self, fix: UgpsFix) -> None:
        with self._lock:
            self._new.append(fix)

    def drain(self) -> list[UgpsFix]:
        with self._lock:
            fixes, self._new = self._new, []
        return fixes

    def plan_ne(self, fix: UgpsFix) -> np.ndarray:
        return fix_to_plan_ne(fix, self.plan_origin)


def _sigma(fix: UgpsFix, options: UgpsOptions) -> float:
    return max(options.min_sigma_m, float(fix.horizontal_std_m)) if math.isfinite(fix.horizontal_std_m) else 1.0


def _range_m(fix: UgpsFix) -> float | None:
    r = fix.relative
    if r is None or not getattr(r, "valid", False):
        return None
    return float(math.hypot(r.x_m, r.y_m))


def register_by_ugps(adapter: VehicleAdapter, fixes: UgpsFixes, history: LocalHistory, options: UgpsOptions,
                     *, sleep: Callable[[float], None]) -> tuple[Registration | None, str]:
    """The ROV registered from a window of USBL fixes, or None and why not."""
    clock = adapter.link.clock
    started = clock.now_s()
    pairs: list[tuple[np.ndarray, float, float | None]] = []  # offset ne, sigma, range
    first_t: float | None = None
    deadline_wall = adapter.link.wall_clock() + options.wait_s + 5.0
    fixes.drain()  # only fixes taken from now on
    while True:
        for fix in fixes.drain():
            local = history.local_ne_at(fix.measured_s)
            if local is None:
                continue
            pairs.append((fixes.plan_ne(fix) - local, _sigma(fix, options), _range_m(fix)))
            first_t = fix.measured_s if first_t is None else first_t
        now = clock.now_s()
        if first_t is not None and now is not None and len(pairs) >= options.min_fixes and now - first_t >= options.window_s:
            break
        if (now is not None and started is not None and now - started >= options.wait_s) or adapter.link.wall_clock() >= deadline_wall:
            counters = fixes.feed.counters
            return None, (f"only {len(pairs)} USBL fixes in {options.wait_s:g} s (need {options.min_fixes} over {options.window_s:g} s): "
                          f"{counters.fixes} fixes, {counters.invalid} invalid, {counters.failures} failed polls"
                          + (f" ({counters.last_error})" if counters.last_error else "")
                          + "; check the topside, the Locator and its depth input, or register by start, origin or N,E")
        sleep(0.05)
    offsets = np.array([p[0] for p in pairs])
    median = np.median(offsets, axis=0)
    keep = np.linalg.norm(offsets - median, axis=1) <= options.outlier_m
    used = offsets[keep]
    sigmas = np.array([p[1] for p, k in zip(pairs, keep) if k])
    ranges = [p[2] for p, k in zip(pairs, keep) if k and p[2] is not None]
    bias = options.bearing_sigma_rad * (float(np.mean(ranges)) if ranges else 10.0)
    sigma = float(math.sqrt(float(np.mean(sigmas ** 2)) / len(used) + bias ** 2))
    offset = used.mean(axis=0)
    state = adapter.state()
    old = adapter.frame_map or FrameMap.identity()
    frame_map = FrameMap((float(offset[0]), float(offset[1]), float(old.offset_ned[2])), "ugps")
    local = np.asarray(state.local_position_ned, dtype=float)
    text = (f"by {len(used)} USBL fixes over {options.window_s:g} s ({int((~keep).sum())} outliers left out)"
            + (f", {np.mean(ranges):.1f} m from the topside" if ranges else ""))
    return Registration("ugps", frame_map, sigma, local, frame_map.to_plan(local), state.local_time_s, None, text), ""


class MapCorrector:
    """The ROV's map kept on the USBL in flight (see the module docstring)."""

    def __init__(self, adapter: VehicleAdapter, fixes: UgpsFixes, history: LocalHistory, options: UgpsOptions,
                 event: Callable[..., None], *, sigma_m: float = 1.0, on_correction: Callable[[np.ndarray], None] | None = None,
                 on_fix: Callable[[np.ndarray, float, float], None] | None = None,
                 antenna_ne: Callable[[], np.ndarray | None] | None = None) -> None:
        """``on_correction(step_ne)`` after each correction of the map; ``on_fix(plan_ne, sigma_m,
        measured_s)`` for each fix taken in (the ROV's EKF fuses them too: ``mission.executor.estimation``);
        ``antenna_ne()``: where the topside's antenna is now (plan north/east: the boat carrying it),
        for the bearing bias (None: not estimated)."""
        self.adapter = adapter
        self.fixes = fixes
        self.history = history
        self.options = options
        self._event = event
        self._on_correction = on_correction
        self._on_fix = on_fix
        self._antenna_ne = antenna_ne
        start = adapter.frame_map or FrameMap.identity()
        # x = [offset north m, offset east m, bearing bias rad]: a fix is offset + local + bias x the
        # line of sight turned a quarter (a small rotation of the antenna-to-ROV vector about the antenna)
        self.kf = KalmanFilter(dim_x=3, dim_z=2)
        self.kf.x = np.array([[start.offset_ned[0]], [start.offset_ned[1]], [0.0]])
        self.kf.P = np.diag([max(sigma_m, options.min_sigma_m) ** 2] * 2 + [options.bearing_sigma_rad ** 2])
        self.kf.F = np.eye(3)
        self._t: float | None = None
        self._last_applied_s: float | None = None
        self._refused_in_a_row = 0
        self._refused: list[tuple[np.ndarray, float]] = []  # the offsets and sigmas of the refused run
        self.inconsistent_runs = 0  # runs of refusals that disagreed among themselves (no restart)
        self.accepted = 0
        self.rejected = 0
        self.resets = 0
        self.corrections = 0
        self.corrected_m = 0.0  # the sum of the corrections' sizes

    @property
    def offset_ne(self) -> np.ndarray:
        return self.kf.x[:2, 0].copy()

    @property
    def bearing_bias_deg(self) -> float:
        """The topside's bearing bias as estimated so far (degrees, clockwise seen from above)."""
        return math.degrees(float(self.kf.x[2, 0]))

    @property
    def sigma_m(self) -> float:
        return float(math.sqrt(max(self.kf.P[0, 0], self.kf.P[1, 1])))

    def _predict_to(self, t: float) -> None:
        if self._t is not None and t > self._t:
            dt = t - self._t
            v = self.adapter.state().local_velocity_ned
            speed = 0.0 if v is None else float(math.hypot(float(v[0]), float(v[1])))
            wander = self.options.drift_m_s ** 2 + (self.options.drift_per_m * speed) ** 2
            self.kf.Q = np.diag([wander * dt] * 2 + [_BIAS_WANDER_RAD_S ** 2 * dt])
            self.kf.predict()
        self._t = t if self._t is None else max(self._t, t)

    def _take(self, fix: UgpsFix) -> None:
        local = self.history.local_ne_at(fix.measured_s)
        if local is None:
            return
        plan_ne = self.fixes.plan_ne(fix)
        z = (plan_ne - local).reshape(2, 1)
        sigma = _sigma(fix, self.options)
        if self._on_fix is not None:
            self._on_fix(plan_ne, sigma, fix.measured_s)
        self._predict_to(fix.measured_s)
        H = np.zeros((2, 3))
        H[0, 0] = H[1, 1] = 1.0
        antenna = self._antenna_ne() if self._antenna_ne is not None else None
        if antenna is not None:
            sight = plan_ne - np.asarray(antenna, float)[:2]
            H[:, 2] = [-sight[1], sight[0]]
        R = np.eye(2) * sigma ** 2
        y = z - H @ self.kf.x
        S = H @ self.kf.P @ H.T + R
        d2 = float((y.T @ np.linalg.solve(S, y))[0, 0])
        if d2 > _CHI2_2DOF_999:
            # the offset this fix says, its bearing bias taken out as the filter has it
            self._refused.append(((z - H[:, 2:] @ self.kf.x[2:]).ravel(), sigma))
            del self._refused[:-self.options.reset_after]
            if len(self._refused) < self.options.reset_after or not self._restart_on_refused(math.sqrt(d2)):
                self._refused_in_a_row += 1
                self.rejected += 1
                return
        else:
            self.kf.update(z, R=R, H=H)
        self._refused.clear()
        self._refused_in_a_row = 0
        self.accepted += 1

    def _restart_on_refused(self, sigmas_off: float) -> bool:
        """After ``reset_after`` refusals in a row: if those fixes agree with each other (each within
        ``restart_spread`` of its sigma of their median) the dead reckoning jumped, and the filter
        restarts on their median; if they do not (multipath, a burst of outliers, a topside that
        turned), it keeps refusing (False)."""
        offsets = np.array([o for o, _ in self._refused])
        sigmas = np.array([s for _, s in self._refused])
        median = np.median(offsets, axis=0)
        spread = np.linalg.norm(offsets - median, axis=1) / sigmas
        if float(spread.max()) > self.options.restart_spread:
            if self._refused_in_a_row + 1 == self.options.reset_after:  # said once per run
                self.inconsistent_runs += 1
                self._event("ugps", f"USBL: {len(offsets)} fixes in a row off the map, and up to {spread.max():.0f} sigma off each "
                            "other: still refused (multipath, outliers, or the topside turning), the map kept", "info", "auv",
                            inconsistent=True)
            return False
        self.kf.x[:2, 0] = median
        self.kf.P[:2, :2] = np.eye(2) * float(np.mean(sigmas ** 2))
        self.kf.P[:2, 2] = self.kf.P[2, :2] = 0.0
        self.resets += 1
        self._event("ugps", f"USBL: {len(offsets)} fixes in a row {sigmas_off:.0f} sigma off the map, agreeing with each other: "
                    "the map restarts on them", "warning", "auv", reset=True)
        return True

    def step(self, now_s: float | None) -> None:
        """Take the fixes that came in, and move the map toward the filter (bounded)."""
        for fix in self.fixes.drain():
            self._take(fix)
        if now_s is None or self._t is None:
            return
        o = self.options
        if self._last_applied_s is not None and now_s - self._last_applied_s < o.period_s:
            return
        elapsed = o.period_s if self._last_applied_s is None else now_s - self._last_applied_s
        current = self.adapter.frame_map or FrameMap.identity()
        gap = self.offset_ne - np.asarray(current.offset_ned[:2])
        size = float(np.linalg.norm(gap))
        self._last_applied_s = now_s
        if size < o.deadband_m:
            return
        step = gap * min(1.0, o.max_rate_m_s * elapsed / size)
        new = FrameMap((current.offset_ned[0] + float(step[0]), current.offset_ned[1] + float(step[1]), current.offset_ned[2]), "ugps")
        self.adapter.set_frame_map(new)
        self.corrections += 1
        self.corrected_m += float(np.linalg.norm(step))
        if self._on_correction is not None:
            self._on_correction(step)
        self._event("ugps", f"map corrected by {np.linalg.norm(step):.2f} m (N {step[0]:+.2f} E {step[1]:+.2f}) toward the USBL "
                    f"(dead reckoning {size:.2f} m off its fixes, map ±{self.sigma_m:.2f} m)", "info", "auv",
                    correction_ne=[float(step[0]), float(step[1])], gap_m=size, sigma_m=self.sigma_m,
                    bearing_bias_deg=round(self.bearing_bias_deg, 2),
                    accepted=self.accepted, rejected=self.rejected, restarts=self.resets)
