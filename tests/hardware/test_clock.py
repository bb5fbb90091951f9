"""The vehicle clock fitted from timestamped telemetry."""

import numpy as np
import pytest

from hardware.clock import VehicleClock


class FakeWall:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.mark.parametrize("rate", [1.0, 5.0, 20.0])
def test_rate_and_time_from_samples_with_latency_jitter(rate):
    wall = FakeWall()
    clock = VehicleClock(wall)
    rng = np.random.default_rng(1)
    boot_wall = 90.0
    for _ in range(60):
        wall.t += 0.05
        latency = abs(rng.normal(0.0, 0.004))  # telemetry arrives late by a few ms, never early
        clock.observe((wall.t - latency - boot_wall) * rate, wall.t)
    assert clock.rate == pytest.approx(rate, rel=0.05)
    # the lower envelope of the latency: the estimate is within a few ms (of wall time) of the truth
    assert clock.now_s() == pytest.approx((wall.t - boot_wall) * rate, abs=0.01 * rate)
    assert clock.wall_seconds(rate) == pytest.approx(1.0, rel=0.05)


def test_unknown_until_first_sample():
    clock = VehicleClock(FakeWall())
    assert clock.now_s() is None and not clock.known


def test_a_clock_going_back_is_a_reboot():
    wall = FakeWall()
    clock = VehicleClock(wall)
    for i in range(20):
        wall.t += 0.1
        assert not clock.observe(50.0 + i * 0.1, wall.t)
    wall.t += 0.1
    assert clock.observe(0.2, wall.t)
    assert clock.reboots == 1
    assert clock.now_s() == pytest.approx(0.2, abs=0.01)


def test_a_reordered_old_sample_changes_nothing():
    wall = FakeWall()
    clock = VehicleClock(wall)
    for i in range(10):
        wall.t += 0.1
        clock.observe(i * 0.1, wall.t)
    before = clock.now_s()
    assert not clock.observe(0.55, wall.t)
    assert clock.now_s() == pytest.approx(before)
