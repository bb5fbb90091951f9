"""The ROV's map kept on USBL fixes (``mission.executor.ugps.MapCorrector``) on synthetic fixes: a jump of the
dead reckoning restarts the map on the fixes; a burst of fixes that disagree with each other (the
topside turning, multipath) does not.

A stand-in ROV (its map and its velocity) and a stand-in feed (fixes already in the plan frame) are
enough: the filter reads nothing else of them. The flights (``test_ugps_flight.py``) fly it for real.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hardware.frames import FrameMap
from mission.executor.ugps import MapCorrector, UgpsOptions

RATE_HZ = 4.0
SIGMA_M = 0.15


@dataclass
class _Fix:
    measured_s: float
    plan_ne_m: np.ndarray
    horizontal_std_m: float = SIGMA_M
    relative: object = None


class _State:
    local_velocity_ned = (0.0, 0.0, 0.0)


class _Rov:
    def __init__(self, offset_ne: tuple[float, float]) -> None:
        self.frame_map = FrameMap((offset_ne[0], offset_ne[1], 0.0), "ugps")

    def set_frame_map(self, frame_map: FrameMap) -> None:
        self.frame_map = frame_map

    def state(self) -> _State:
        return _State()


class _Fixes:
    def __init__(self) -> None:
        self.new: list[_Fix] = []

    def drain(self) -> list[_Fix]:
        out, self.new = self.new, []
        return out

    def plan_ne(self, fix: _Fix) -> np.ndarray:
        return fix.plan_ne_m


class _History:
    """The ROV's dead-reckoned position: at rest at (0, 0), plus ``jump_ne`` from ``jump_s`` on."""

    def __init__(self, jump_s: float = math.inf, jump_ne: tuple[float, float] = (0.0, 0.0)) -> None:
        self.jump_s, self.jump_ne = jump_s, np.asarray(jump_ne, dtype=float)

    def local_ne_at(self, time_s: float) -> np.ndarray:
        return self.jump_ne.copy() if time_s >= self.jump_s else np.zeros(2)


def _fly(history: _History, true_ne, seconds: float, *, swing=lambda t: np.zeros(2), seed: int = 0):
    """Fixes at 4 Hz of a ROV truly at ``true_ne`` (+ ``swing(t)``, a systematic error), the map
    stepped each time; the corrector and its events."""
    rng = np.random.default_rng(seed)
    rov, fixes, events = _Rov((0.0, 0.0)), _Fixes(), []
    corrector = MapCorrector(rov, fixes, history, UgpsOptions(), lambda *a, **k: events.append((a, k)), sigma_m=0.1)
    for k in range(int(seconds * RATE_HZ)):
        t = k / RATE_HZ
        fixes.new.append(_Fix(t, np.asarray(true_ne, float) + swing(t) + rng.normal(0.0, SIGMA_M, 2)))
        corrector.step(t)
    return corrector, events


def test_a_jump_of_the_dead_reckoning_restarts_the_map_on_the_fixes():
    # the ROV stays at plan (0, 0); at 10 s its dead reckoning jumps 3 m north: the map must be -3 m
    corrector, events = _fly(_History(10.0, (3.0, 0.0)), (0.0, 0.0), 20.0)
    assert corrector.resets == 1 and corrector.inconsistent_runs == 0
    assert np.allclose(corrector.offset_ne, [-3.0, 0.0], atol=0.15), corrector.offset_ne
    restarts = [a for a, k in events if k.get("reset")]
    assert len(restarts) == 1 and "agreeing with each other" in restarts[0][1]


def test_a_burst_of_fixes_that_disagree_with_each_other_is_refused_and_the_map_kept():
    # for 3 s the fixes swing about the antenna by 2-4 m (a topside heading that lags a turning boat):
    # 12 refusals in a row, but not a jump of the dead reckoning
    def swing(t: float) -> np.ndarray:
        if not 8.0 <= t < 11.0:
            return np.zeros(2)
        angle = 2.0 * (t - 8.0)
        return (2.0 + (t - 8.0) * 0.7) * np.array([math.cos(angle), math.sin(angle)])

    corrector, events = _fly(_History(), (0.0, 0.0), 20.0, swing=swing)
    assert corrector.resets == 0 and corrector.inconsistent_runs >= 1
    assert corrector.rejected >= 10
    assert np.linalg.norm(corrector.offset_ne) < 0.15, corrector.offset_ne
    assert any(k.get("inconsistent") for _, k in events)
