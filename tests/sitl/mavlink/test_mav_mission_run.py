"""AUTO's mission walk (MissionRun) on simulated time, without sockets."""

from __future__ import annotations

import numpy as np

from sitl.mavlink.mission import MissionItem
from sitl.mavlink.mission_run import Finished, MissionRun, Reached

HOME = MissionItem(0, 0, 16)


def _ned(item: MissionItem) -> np.ndarray | None:
    return None if item.x == 999 else np.array([float(item.x), float(item.y), 0.0])


def test_waypoints_are_reached_in_order_with_hold_time_and_skips() -> None:
    items = [
        HOME,
        MissionItem(1, 3, 16, param1=2.0, x=10, y=0),  # hold 2 s
        MissionItem(2, 2, 178, x=0, y=0),  # DO_CHANGE_SPEED: skipped
        MissionItem(3, 3, 16, x=999),  # unusable position: skipped
        MissionItem(4, 3, 16, x=10, y=10),
    ]
    run = MissionRun()
    kw = dict(radius_m=1.0, item_ned=_ned)
    assert run.advance(items, 0.0, np.zeros(3), **kw) == []
    np.testing.assert_allclose(run.target_ned, [10, 0, 0])
    assert run.advance(items, 5.0, np.array([9.5, 0.0, 0.0]), **kw) == [Reached(1, 0.5)]
    assert run.advance(items, 6.0, np.array([9.5, 0.0, 0.0]), **kw) == []  # holding
    assert run.advance(items, 7.1, np.array([9.5, 0.0, 0.0]), **kw) == []  # hold over: next item
    np.testing.assert_allclose(run.target_ned, [10, 10, 0])
    assert run.seq == 4
    assert run.advance(items, 9.0, np.array([10.0, 10.0, 0.0]), **kw) == [Reached(4, 0.0), Finished()]
    assert run.complete and run.target_ned is None
    assert run.advance(items, 10.0, np.zeros(3), **kw) == []


def test_loiter_unlimited_never_finishes_and_home_only_is_no_mission() -> None:
    run = MissionRun()
    items = [HOME, MissionItem(1, 3, 17, x=1, y=1)]
    for t in range(5):
        assert run.advance(items, float(t), np.array([1.0, 1.0, 0.0]), radius_m=1.0, item_ned=_ned) == []
    assert not run.complete
    assert MissionRun().advance([HOME], 0.0, np.zeros(3), radius_m=1.0, item_ned=_ned) == []
