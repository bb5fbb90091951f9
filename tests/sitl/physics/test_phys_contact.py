"""Vehicle contacts with obstacles and the seabed: pushed out, one event per contact, counted."""

from __future__ import annotations

import numpy as np

from sim_scenarios import build_scenario
from sitl.interface import ControlKind as K
from sitl.interface import Demand
from sitl.world import SimWorld

BOX = {"type": "box", "min": [5.0, -2.0, 2.0], "max": [7.0, 2.0, 9.0]}


def test_auv_hitting_a_box_is_detected_once_and_counted() -> None:
    w = SimWorld(build_scenario(obstacles=[BOX], auv_start=(0.0, 0.0, 5.0), tether_m=30.0), seed=0)
    w.auv.set_demand(Demand(kind=K.VELOCITY, armed=True, target_velocity_ned=np.array([0.5, 0.0, 0.0])))
    gaps = []
    for _ in range(300):
        w.step(0.1)
        gaps.append(w.scenario.world.obstacle_distance(w.auv.truth().position_ned[None, :])[0] - w.auv.radius_m)
    assert min(gaps) > -0.02  # pressed against the face, never through it
    assert w.auv.truth().position_ned[0] < 5.0
    events = w.drain_events()
    hits = [e for e in events if e.kind == "collision"]
    assert len(hits) == 1 and hits[0].vehicle == "auv" and len(hits[0].text) <= 50
    assert w.counters.collisions == 1
    # Back off to the start (a new mode clears the wound-up integrators), come again.
    w.auv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array([2.0, 0.0, 5.0])))
    w.step(10.0)
    assert w.auv.truth().position_ned[0] < 3.0
    w.auv.set_demand(Demand(kind=K.VELOCITY, armed=True, target_velocity_ned=np.array([0.5, 0.0, 0.0])))
    w.step(10.0)
    assert w.counters.collisions == 2
    assert w.counters.events[-1].kind == "collision"


def test_auv_touching_the_seabed_is_counted() -> None:
    w = SimWorld(build_scenario(depth_m=8.0, auv_start=(8.0, 0.0, 5.0), tether_m=12.0), seed=0)
    w.auv.set_demand(Demand(kind=K.VELOCITY, armed=True, target_velocity_ned=np.array([0.0, 0.0, 0.4])))
    w.step(20.0)
    down = w.auv.truth().position_ned[2]
    assert 8.0 - w.auv.radius_m - 0.02 < down <= 8.0 - w.auv.radius_m + 1e-6
    assert w.counters.seabed_contacts == 1
    assert [e.kind for e in w.drain_events() if e.vehicle == "auv"] == ["seabed"]


def test_boat_hitting_a_monopile_stays_on_the_surface() -> None:
    pile = {"type": "cylinder", "center": [10.0, 0.0], "radius": 1.0, "down": [-5.0, 25.0]}
    w = SimWorld(build_scenario(obstacles=[pile], auv_start=(-3.0, 0.0, 5.0), tether_m=30.0), seed=0)
    w.asv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(0.4, 0.0, 0.0, 0.0)))
    w.step(20.0)
    t = w.asv.truth()
    assert t.position_ned[2] == 0.0
    assert np.hypot(t.position_ned[0] - 10.0, t.position_ned[1]) > 1.0 + w.asv.radius_m - 0.02
    assert w.counters.collisions == 1
    assert w.drain_events()[0].vehicle == "asv"
