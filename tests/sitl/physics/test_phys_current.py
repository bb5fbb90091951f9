"""Water current: idle vehicles drift with it; varying currents are seeded and order-independent."""

from __future__ import annotations

import numpy as np
import pytest

from sim_scenarios import build_scenario
from sitl.physics.current import OrnsteinUhlenbeckCurrent, SinusoidalCurrent, UniformCurrent
from sitl.world import SimWorld


def test_idle_vehicles_drift_at_the_current_speed() -> None:
    w = SimWorld(build_scenario(auv_start=(3.0, 0.0, 5.0), tether_m=30.0), current=(0.3, -0.2, 0.0), seed=0)
    start = {name: v.truth().position_ned.copy() for name, v in w.vehicles.items()}
    w.step(10.0)  # spin-up: the hulls accelerate to the water's speed
    mid = {name: v.truth().position_ned.copy() for name, v in w.vehicles.items()}
    w.step(20.0)
    for name, vehicle in w.vehicles.items():
        t = vehicle.truth()
        assert t.velocity_ned[:2] == pytest.approx([0.3, -0.2], abs=0.005)
        assert (t.position_ned - mid[name])[:2] == pytest.approx([6.0, -4.0], abs=0.05)
        assert np.linalg.norm((mid[name] - start[name])[:2]) > 1.0
    assert w.asv.truth().position_ned[2] == 0.0


def test_slowly_varying_current_carries_the_boat_with_it() -> None:
    current = SinusoidalCurrent((0.2, 0.0, 0.0), amplitude_m_s=0.1, period_s=120.0, seed=4)
    w = SimWorld(build_scenario(auv_start=(3.0, 0.0, 5.0), tether_m=30.0), current=current, seed=0)
    speeds = []
    for _ in range(12):
        w.step(10.0)
        v = w.asv.truth().velocity_ned
        speeds.append(v[0])
        assert v[:2] == pytest.approx(current.velocity_ned(w.time_s)[:2], abs=0.02)
    assert max(speeds) - min(speeds) > 0.1


def test_ornstein_uhlenbeck_current_is_seeded_and_independent_of_query_order() -> None:
    a = OrnsteinUhlenbeckCurrent((0.1, 0.0, 0.0), std_m_s=0.05, correlation_time_s=30.0, seed=9)
    b = OrnsteinUhlenbeckCurrent((0.1, 0.0, 0.0), std_m_s=0.05, correlation_time_s=30.0, seed=9)
    late = b.velocity_ned(5000.0)
    early = [a.velocity_ned(t) for t in np.arange(0.0, 5000.0, 0.5)]
    assert a.velocity_ned(5000.0) == late
    assert b.velocity_ned(1234.5) == early[2469]
    north = np.array([v[0] for v in early])
    assert north.mean() == pytest.approx(0.1, abs=0.03)
    assert north.std() == pytest.approx(0.05, rel=0.4)
    assert UniformCurrent(0.1, 0.2, 0.0).velocity_ned(99.0) == (0.1, 0.2, 0.0)
