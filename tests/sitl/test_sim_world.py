"""SimWorld: built from a scenario, fixed-step and deterministic, the SimVehicle protocol, events."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from coralguide.scenario import load_scenario
from sitl.interface import ControlKind as K
from sitl.interface import Demand, SensorFrame, SimVehicle, TetherStatus, Truth
from sitl.world import PHYSICS_RATE_HZ, SimWorld
from logs.contacts import is_contact_report


def _drive(w: SimWorld, seconds: float) -> list[tuple]:
    sc = w.scenario
    w.auv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array(sc.auv.goal_ned)))
    w.asv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array(sc.asv.goal_ned)))
    out = []
    for _ in range(int(seconds * 10)):
        w.step(0.1)
        for v in (w.asv, w.auv):
            s = v.sensors()
            out.append((v.truth().position_ned.tolist(), s.accel_frd_m_s2.tolist(), s.pressure_pa, s.mag_frd_gauss.tolist()))
    return out


def test_world_starts_from_the_scenario() -> None:
    sc = load_scenario("bop")
    w = SimWorld(sc, seed=0)
    assert set(w.vehicles) == {"asv", "auv"}
    for name in ("asv", "auv"):
        v: SimVehicle = w.vehicle(name)
        assert v.name == name and callable(v.set_demand)
        task = sc.task(name)
        t = v.truth()
        assert isinstance(t, Truth) and t.time_s == 0.0
        assert t.position_ned == pytest.approx(task.start_ned)
        assert t.attitude_rpy_rad[2] == pytest.approx(task.start_yaw_rad)
        assert isinstance(v.sensors(), SensorFrame)
    status = w.tether_status()
    assert isinstance(status, TetherStatus) and status.length_m == sc.tether.length_m
    assert status.points_ned.shape == (sc.tether.lumped_points, 3)
    assert w.time_s == 0.0 and w.physics_dt_s == pytest.approx(1.0 / PHYSICS_RATE_HZ)


def test_same_seed_same_run_and_the_seed_only_changes_the_noise() -> None:
    sc = load_scenario("bop")
    a = _drive(SimWorld(sc, current=(0.1, 0.05, 0.0), seed=11), 20.0)
    b = _drive(SimWorld(sc, current=(0.1, 0.05, 0.0), seed=11), 20.0)
    c = _drive(SimWorld(sc, current=(0.1, 0.05, 0.0), seed=12), 20.0)
    assert a == b
    assert [x[0] for x in a] == [x[0] for x in c]  # controllers see the truth: same motion
    assert [x[1:] for x in a] != [x[1:] for x in c]


def test_step_sizes_add_up_to_the_same_run() -> None:
    sc = load_scenario("open")
    coarse, fine = SimWorld(sc, seed=2), SimWorld(sc, seed=2)
    for w in (coarse, fine):
        w.auv.set_demand(Demand(kind=K.VELOCITY, armed=True, target_velocity_ned=np.array([0.3, 0.1, 0.0])))
    coarse.step(3.0)
    for _ in range(200):
        fine.step(0.015)  # not a multiple of the physics step: remainders are carried
    assert coarse.time_s == pytest.approx(3.0) and fine.time_s == pytest.approx(3.0)
    assert coarse.auv.truth().position_ned.tolist() == fine.auv.truth().position_ned.tolist()
    assert coarse.auv.sensors().accel_frd_m_s2.tolist() == fine.auv.sensors().accel_frd_m_s2.tolist()
    with pytest.raises(ValueError):
        coarse.step(-1.0)


def test_demand_takes_effect_from_the_next_step_and_is_copied() -> None:
    w = SimWorld(load_scenario("open"), seed=0)
    target = np.array([4.0, 0.0, 3.0])
    demand = Demand(kind=K.POSITION, armed=True, target_position_ned=target)
    w.auv.set_demand(demand)
    assert w.auv.motor_outputs == (0.0,) * 6  # nothing until a step
    target[0] = -100.0  # the caller's array changing later does not move the target
    w.step(30.0)
    assert w.auv.truth().position_ned[0] == pytest.approx(4.0, abs=0.3)


def test_motor_override_bypasses_the_controller() -> None:
    w = SimWorld(load_scenario("open"), seed=0)
    w.asv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    w.asv.set_motor_override((0.5, 0.5))
    w.step(10.0)
    assert w.asv.motor_outputs == (0.5, 0.5)
    assert np.linalg.norm(w.asv.truth().velocity_ned) > 0.5
    w.asv.set_motor_override(None)
    w.step(20.0)
    assert np.linalg.norm(w.asv.truth().velocity_ned) < 0.3  # loiter brings it back


def test_events_are_drained_once_and_kept_in_the_counters() -> None:
    w = SimWorld(load_scenario("bop"), seed=0)
    _drive(w, 30.0)  # straight lines through the BOP: the AUV and the tether hit it
    events = w.drain_events()
    assert events and w.drain_events() == []
    assert w.counters.collisions + w.counters.tether_snags >= 1
    assert w.counters.events[-len(events):] == events
    for e in events:
        assert e.vehicle in ("asv", "auv", "tether") and len(e.text) <= 50 and 0.0 < e.time_s <= w.time_s
        # the run log's analysis tells contacts apart by these texts (logs.contacts)
        assert is_contact_report(e.text) == (e.kind in ("collision", "seabed", "tether_snag", "tether_seabed")), e
    assert [e.time_s for e in events] == sorted(e.time_s for e in events)


def test_simworld_runs_much_faster_than_real_time() -> None:
    w = SimWorld(load_scenario("bop"), current=(0.2, 0.1, 0.0), seed=1)
    sc = w.scenario
    w.auv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array(sc.auv.goal_ned)))
    w.asv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array(sc.asv.goal_ned)))
    start = time.process_time()
    w.step(20.0)
    elapsed = time.process_time() - start
    # Measured ~240x on the 2-core box; 50x leaves room for a loaded CI machine.
    assert 20.0 / max(elapsed, 1e-9) > 50.0
    assert math.isfinite(w.tether_status().chord_m)
