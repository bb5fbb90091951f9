"""The plan clock's rate: slowed for a laggard, stopped for the tether or a pause, slewed."""

import pytest

from mission.sync import ClockGovernor, SyncOptions


def settle(governor, lags, **kw):
    for _ in range(200):
        governor.update(lags, 0.1, **kw)
    return governor.rate


def test_full_rate_inside_the_dead_band():
    assert settle(ClockGovernor(), {"asv": 0.2, "auv": -1.0}) == 1.0


def test_a_laggard_slows_both():
    g = ClockGovernor(SyncOptions(lag_deadband_s=0.3, gain_per_s=0.5, min_rate=0.1))
    assert settle(g, {"asv": 1.3, "auv": 0.0}) == pytest.approx(0.5)
    assert "asv" in g.reason
    assert settle(g, {"asv": 10.0, "auv": 0.0}) == pytest.approx(0.1)


def test_tether_and_pause_stop_the_clock():
    g = ClockGovernor()
    assert settle(g, {"asv": 0.0}, tether_near=True) == 0.0 and "tether" in g.reason
    assert settle(g, {"asv": 0.0}, paused=True) == 0.0


def test_rate_changes_are_slewed():
    g = ClockGovernor(SyncOptions(slew_up_per_s=0.5, slew_down_per_s=2.0))
    g.reset(0.0)
    assert g.update({}, 0.1) == pytest.approx(0.05)
    g.reset(1.0)
    assert g.update({}, 0.1, paused=True) == pytest.approx(0.8)
