"""The tether: catenary shape, pull when taut, snags on obstacles, lying on the seabed."""

from __future__ import annotations

import numpy as np
import pytest

from sim_scenarios import build_scenario, horizontal
from coralguide.tether import polyline_length
from sitl.interface import ControlKind as K
from sitl.interface import Demand
from sitl.physics.tether import TetherParams
from sitl.world import SimWorld
from logs.contacts import is_contact_report


def test_slack_tether_hangs_as_a_catenary_and_pulls_nothing() -> None:
    w = SimWorld(build_scenario(auv_start=(6.0, 0.0, 4.0), tether_m=10.0), seed=0)
    w.auv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    w.asv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    w.step(2.0)
    s = w.tether_status()
    assert s.points_ned.shape == (32, 3)
    assert s.points_ned[0] == pytest.approx(w.asv.attach_point_ned())
    assert s.points_ned[-1] == pytest.approx(w.auv.attach_point_ned(), abs=0.01)
    assert float(polyline_length(s.points_ned)) == pytest.approx(10.0, rel=0.01)
    assert s.points_ned[:, 2].max() > s.points_ned[-1, 2]  # it sags below the AUV
    assert s.tension_n == 0.0 and not s.taut and not s.snagged
    assert s.chord_m == pytest.approx(np.linalg.norm(np.subtract(w.auv.attach_point_ned(), w.asv.attach_point_ned())), abs=0.02)
    assert s.length_m == 10.0


def test_taut_tether_pulls_both_vehicles() -> None:
    # The AUV sits idle 6 m behind the boat on a 9 m tether; the boat drives away north.
    sc = build_scenario(asv_start=(0.0, 0.0, 0.0), auv_start=(-6.0, 0.0, 5.0), tether_m=9.0)
    free = SimWorld(sc, seed=0, tether_params=TetherParams(stiffness_n_m=0.0, damping_n_s_m=0.0))
    w = SimWorld(sc, seed=0)
    for world in (w, free):
        world.asv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(0.4, 0.0, 0.0, 0.0)))
        world.auv.set_demand(Demand(kind=K.IDLE, armed=False))
        world.step(25.0)
    s = w.tether_status()
    assert s.taut and s.tension_n > 5.0
    assert s.chord_m == pytest.approx(9.0, abs=0.05)  # stiff: hardly stretches
    assert s.tension_n == pytest.approx(TetherParams().stiffness_n_m * (s.chord_m - 9.0), rel=0.5, abs=3.0)
    auv_v = w.auv.truth().velocity_ned
    assert auv_v[0] > 0.3  # towed north ...
    assert horizontal(free.auv.truth().velocity_ned) < 0.01  # ... which an untethered AUV is not
    assert w.asv.truth().velocity_ned[0] < free.asv.truth().velocity_ned[0] - 0.1  # and the boat is held back
    taut_events = [e for e in w.drain_events() if e.kind == "tether_taut"]
    assert len(taut_events) == 1 and len(taut_events[0].text) <= 50


def test_tether_snag_on_an_obstacle_is_detected_counted_and_reported() -> None:
    box = {"type": "box", "min": [3.5, -3.0, 6.0], "max": [4.5, 3.0, 20.0]}
    w = SimWorld(build_scenario(obstacles=[box], auv_start=(8.0, 0.0, 3.0), tether_m=12.0), seed=0)
    assert not w.tether_status().snagged
    # The AUV dives beyond the box top: the cable now hangs across it.
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True, depth_target_m=12.0))
    w.asv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    w.step(8.0)
    s = w.tether_status()
    assert s.snagged and s.min_clearance_m < 0.0
    events = [e for e in w.drain_events() if e.kind == "tether_snag"]
    assert len(events) == 1 and events[0].vehicle == "tether" and len(events[0].text) <= 50
    assert is_contact_report(events[0].text)  # what logs.contacts counts
    assert w.counters.tether_snags == 1
    # Reported points are pushed out of the obstacle.
    assert float(w.scenario.world.obstacle_distance(s.points_ned[1:-1]).min()) > -1e-3


def test_tether_lying_on_the_seabed_is_reported_once() -> None:
    w = SimWorld(build_scenario(depth_m=4.0, auv_start=(9.0, 0.0, 2.0), tether_m=10.0), seed=0)
    w.asv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array([7.0, 0.0, 0.0])))
    w.auv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    w.step(30.0)
    s = w.tether_status()
    assert s.points_ned[:, 2].max() == pytest.approx(4.0)  # resting on, not through, the bed
    assert s.min_clearance_m == pytest.approx(0.0, abs=1e-9)
    events = [e for e in w.drain_events() if e.kind == "tether_seabed"]
    assert len(events) == 1 and is_contact_report(events[0].text)
    assert w.counters.seabed_contacts == 1
