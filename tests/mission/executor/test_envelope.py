"""The setpoint envelope in front of the links: whatever asks for a target, only one inside the
plan's bounds plus margin, within the speed limit and near the vehicle goes out (property tests
through the adapters' own verbs, judged on the bytes the links write)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from tests.support.flight_harness import planned
from hardware.setpoints import Setpoint
from tests.support.memory_link import memory_vehicles, sent_messages
from mission.executor.envelope import EnvelopeGuards, EnvelopeOptions, SetpointEnvelope
from mission.executor.vehicle_profile import Role

pytestmark = pytest.mark.timeout(300)
PLAN = planned("bop", "asv")
ORIGIN = PLAN.origin
OPTIONS = EnvelopeOptions()
ROLES = {"asv": Role(surface=True), "auv": Role(surface=False)}
B = PLAN.world.bounds
LIMIT = {v: OPTIONS.speed_factor * PLAN.limits[v].max_speed_m_s for v in ("asv", "auv")}
TARGETS = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT")


def _fleet():
    vehicles = memory_vehicles(ORIGIN, rov_offset_ned=(3.0, -2.0, 0.0))
    reports = []
    guards = EnvelopeGuards.install(vehicles.adapters, PLAN, OPTIONS, roles=ROLES, report=lambda v, text, data: reports.append((v, text, data)))
    return vehicles, guards, reports


@pytest.fixture(scope="module")
def fleet():
    built = _fleet()
    yield built
    built[0].close()


@pytest.fixture
def fresh_fleet():
    """A fleet of its own: reports are paced by the wall clock, so refusals of an earlier test
    less than ``report_period_s`` ago would hold back this test's first report."""
    built = _fleet()
    yield built
    built[0].close()


EDGE_M = 0.05  # the wire's resolution (float32 metres, 1e-7 degrees): examples this close to a limit are not judged


def _clear_of_edges(p, vehicle: str, lead_m: float) -> bool:
    m = OPTIONS.margin_m
    edges = [p[0] - (B.north_m[0] - m), (B.north_m[1] + m) - p[0], p[1] - (B.east_m[0] - m), (B.east_m[1] + m) - p[1],
             lead_m - OPTIONS.max_lead_m]
    if vehicle == "auv":
        edges += [p[2] + m, B.max_depth_m + m - p[2]]
    return all(abs(x) > EDGE_M for x in edges if math.isfinite(x))


def _inside(p, vehicle: str, margin: float = OPTIONS.margin_m) -> bool:
    n_ok = B.north_m[0] - margin <= p[0] <= B.north_m[1] + margin
    e_ok = B.east_m[0] - margin <= p[1] <= B.east_m[1] + margin
    d_ok = vehicle == "asv" or -margin <= p[2] <= B.max_depth_m + margin
    return n_ok and e_ok and d_ok


def _targets(vehicles, vehicle: str):
    return [m for m in sent_messages(vehicles.transports[vehicle]) if m.get_type() in TARGETS]


coordinate = st.floats(-40.0, 40.0, allow_nan=False)
velocity = st.floats(-2.0, 2.0, allow_nan=False)
weird = st.sampled_from([math.nan, math.inf, -math.inf, 1e9])


@given(target=st.tuples(coordinate, coordinate, st.floats(-5.0, 20.0)), vel=st.tuples(velocity, velocity, velocity),
       here=st.tuples(coordinate, coordinate, st.floats(0.0, 12.0)), spoil=st.one_of(st.none(), st.tuples(st.integers(0, 5), weird)))
@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_a_rov_target_goes_out_only_inside_the_envelope(fleet, target, vel, here, spoil):
    vehicles, _guards, _reports = fleet
    values = list(target) + list(vel)
    if spoil is not None:
        values[spoil[0]] = spoil[1]
    vehicles.place("auv", here)
    _targets(vehicles, "auv")
    rov = vehicles.adapters["auv"]
    reported = rov.state().position_plan_ned  # what the vehicle says: the guard judges by it
    p, v = np.array(values[:3]), np.array(values[3:])
    lead = float(np.linalg.norm(p - reported)) if np.all(np.isfinite(p)) else math.inf
    assume(_clear_of_edges(p, "auv", lead) and abs(np.linalg.norm(v) - LIMIT["auv"]) > 1e-3)
    rov.send_setpoint(Setpoint(p, v, 0.0))
    out = _targets(vehicles, "auv")
    allowed = np.all(np.isfinite(values)) and _inside(p, "auv") and np.linalg.norm(v) <= LIMIT["auv"] and lead <= OPTIONS.max_lead_m
    assert bool(out) == bool(allowed), (values, here)
    for msg in out:  # what went out is in the vehicle's frame: back to the plan's, and inside
        plan_p = rov.frame_map.to_plan([msg.x, msg.y, msg.z])
        assert _inside(plan_p, "auv") and math.hypot(msg.vx, msg.vy, msg.vz) <= LIMIT["auv"] + 1e-6


@given(target=st.tuples(coordinate, coordinate), here=st.tuples(coordinate, coordinate),
       heading=st.floats(-10.0, 10.0), speed=st.one_of(st.floats(-3.0, 3.0), weird))
@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_a_boat_target_or_heading_and_speed_goes_out_only_inside_the_envelope(fleet, target, here, heading, speed):
    vehicles, _guards, _reports = fleet
    boat = vehicles.adapters["asv"]
    vehicles.place("asv", (*here, 0.0))
    _targets(vehicles, "asv")
    reported = boat.state().position_plan_ned
    lead = math.dist(target, reported[:2])
    assume(_clear_of_edges((*target, 0.0), "asv", lead) and (not math.isfinite(speed) or abs(abs(speed) - LIMIT["asv"]) > 1e-3))
    boat.send_setpoint(Setpoint(np.array([*target, 0.0])))
    went = _targets(vehicles, "asv")
    allowed = _inside((*target, 0.0), "asv") and lead <= OPTIONS.max_lead_m
    assert bool(went) == allowed, (target, here)
    boat.send_heading_speed(heading, speed)
    went = _targets(vehicles, "asv")
    assert bool(went) == (math.isfinite(speed) and abs(speed) <= LIMIT["asv"]), speed
    for msg in went:
        assert math.hypot(msg.vx, msg.vy) <= LIMIT["asv"] + 1e-6


def test_the_plan_itself_is_never_refused(fleet):
    vehicles, guards, _reports = fleet
    before = {v: guards.guards[v].refusals for v in ("asv", "auv")}
    for i in range(0, len(PLAN.t_s), 3):
        for vehicle in ("asv", "auv"):
            position, speed = PLAN.position[vehicle][i], PLAN.velocity[vehicle][i]
            vehicles.place(vehicle, position)
            adapter = vehicles.adapters[vehicle]
            if vehicle == "auv":
                adapter.send_setpoint(Setpoint(np.asarray(position), np.asarray(speed), 0.0))
            else:
                adapter.send_heading_speed(0.3, float(np.linalg.norm(speed)))
    assert {v: guards.guards[v].refusals for v in ("asv", "auv")} == before


def test_refusals_are_counted_reported_and_become_a_failsafe_when_they_persist(fresh_fleet):
    vehicles, guards, reports = fresh_fleet
    rov, guard = vehicles.adapters["auv"], guards.guards["auv"]
    vehicles.place("auv", (0.0, 0.0, 2.0))
    assert rov.send_setpoint(Setpoint(np.array([0.5, 0.0, 2.0]), np.zeros(3), 0.0)), "a target next to the ROV goes"
    assert guard.trigger() is None
    reports.clear()
    voice = vehicles.voices["auv"]
    for _ in range(30):  # 3 s of the ROV's clock, every target 50 m away
        rov.link.feed(voice.local_position(rov.frame_map.to_vehicle((0.0, 0.0, 2.0))))
        assert not rov.send_setpoint(Setpoint(np.array([50.0, 0.0, 2.0]), np.zeros(3), 0.0))
    assert reports and reports[0][0] == "auv" and "outside the plan's bounds" in reports[0][1]
    assert reports[0][2]["refused_total"] >= 1 and guard.refused["bounds"] >= 30
    trigger = guards.trigger()
    assert trigger is not None and trigger.kind == "envelope" and trigger.vehicle == "auv" and trigger.action.value == "hold"
    assert guards.trigger() is None, "once per run of refusals"
    assert rov.link.stats.refused >= 30
    assert rov.send_setpoint(Setpoint(np.array([0.5, 0.0, 2.0]), np.zeros(3), 0.0)), "a good target again ends the run"


def test_sticks_rc_overrides_and_foreign_frames_are_refused(fleet):
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    vehicles, guards, _reports = fleet
    link = vehicles.adapters["auv"].link
    assert link.send(mavlink2.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0)), "neutral sticks go"
    assert not link.send(mavlink2.MAVLink_manual_control_message(1, 1000, 0, 500, 0, 0))
    assert not link.send(mavlink2.MAVLink_rc_channels_override_message(1, 1, *([1900] * 8)))
    assert not link.send(mavlink2.MAVLink_set_position_target_local_ned_message(0, 1, 1, mavlink2.MAV_FRAME_BODY_OFFSET_NED, 0x0DF8,
                                                                                 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert not link.send(mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 5.0, -1, 0, 0, 0, 0))
    counts = guards.counts()["auv"]
    assert counts["sticks"] >= 1 and counts["never_sent"] >= 1 and counts["frame"] >= 1 and counts["speed"] >= 1


def test_the_envelope_of_a_plan_is_its_bounds_plus_margin():
    rov = SetpointEnvelope.of_plan(PLAN, "auv", EnvelopeOptions(margin_m=2.0), role=ROLES["auv"])
    assert rov.north_m == (B.north_m[0] - 2.0, B.north_m[1] + 2.0) and rov.depth_m == (-2.0, B.max_depth_m + 2.0)
    assert SetpointEnvelope.of_plan(PLAN, "asv", role=ROLES["asv"]).depth_m is None
    assert rov.refusal([0, 0, 1], estimate_ned=None) == "no position of the vehicle to judge the target by"
