"""The plan clock's rate: slowed for a laggard, stopped for the tether or a pause, slewed."""

import pytest

from mission.executor.sync import ClockGovernor, SyncOptions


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


def test_in_a_current_the_clock_leaves_each_vehicle_speed_in_hand():
    from hypothesis import given, strategies as st

    from mission.executor.sync import rate_for_current

    # A ROV planned at its full 0.5 m/s in a 0.2 m/s current: 0.6 of the plan's speed.
    assert rate_for_current({"asv": 0.77, "auv": 0.5}, {"asv": 0.8, "auv": 0.5}, 0.2) == pytest.approx(0.6)
    assert rate_for_current({"asv": 0.3, "auv": 0.2}, {"asv": 0.8, "auv": 0.5}, 0.2) == 1.0  # slow plan: room to spare
    assert rate_for_current({"asv": 0.77, "auv": 0.5}, {"asv": 0.8, "auv": 0.5}, 0.45) == 0.2  # the floor
    with pytest.raises(ValueError, match="magnitude"):
        rate_for_current({"auv": 0.5}, {"auv": 0.5}, -0.1)

    @given(peak=st.floats(0.05, 1.0), limit=st.floats(0.1, 1.5), current=st.floats(0.0, 1.0))
    def within_the_limit(peak, limit, current):
        rate = rate_for_current({"auv": peak}, {"auv": limit}, current)
        assert 0.2 <= rate <= 1.0
        if rate > 0.2:  # above the floor, the scaled plan plus the current fits the vehicle
            assert rate * peak + current <= limit + 1e-9

    within_the_limit()


def test_the_top_rate_caps_the_governor():
    g = ClockGovernor(SyncOptions(max_rate=0.6))
    assert settle(g, {"asv": 0.0, "auv": 0.0}) == pytest.approx(0.6)
    assert "at most 0.60" in g.reason
    assert settle(g, {"asv": 1.3, "auv": 0.0}) == pytest.approx(0.5)  # a laggard still slows it further
    with pytest.raises(ValueError, match="max_rate"):
        SyncOptions(max_rate=1.5)
