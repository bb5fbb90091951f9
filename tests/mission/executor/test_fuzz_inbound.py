"""Hostile inbound MAVLink, 10 000 cases: random bytes, truncated and corrupted frames, unknown
message ids, every message type with any field values (NaN, infinities, extremes), wrong and
spoofed system and component ids, and a second vehicle claiming the boat's or the ROV's id.

Each case is fed to both vehicles' links (``MavlinkLink.feed``, as if the transport delivered it),
then everything the executor builds from what the links decoded is built: the adapters' states, the
estimates, the boat's guidance, the snapshot as the run log writes it, and the targets the executor
sends from them (the ROV's plan point, each vehicle held where it says it is, the boat's heading and
speed). Nothing may raise; every state number is finite; every target that reaches a link's
transport is inside the plan's envelope; what was dropped is counted and reported.
"""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import orjson
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.support.flight_harness import planned
from tests.support.memory_link import MAV_TYPES, SYSIDS, VehicleVoice, memory_vehicles, sent_messages
from coralguide.geodesy import GeoPoint, geodetic_to_plan
from mission.executor.envelope import EnvelopeGuards, EnvelopeOptions
from mission.executor.estimation import AutopilotEstimator
from mission.executor.guidance import BoatGuidance, rov_setpoint, stationary_setpoint
from mission.executor.plan_track import PlanTrack
from mission.executor.snapshot import vehicle_snapshot
from mission.executor.vehicle_profile import Role

pytestmark = pytest.mark.timeout(600)
CASES = int(__import__("os").environ.get("FUZZ_CASES", 10_000))
PLAN = planned("bop", "asv")
TRACK = PlanTrack(PLAN)
POINTS = {v: [TRACK.at(v, i / 39 * TRACK.duration_s) for i in range(40)] for v in ("asv", "auv")}
ORIGIN = PLAN.origin
OPTIONS = EnvelopeOptions()
ROLES = {"asv": Role(surface=True), "auv": Role(surface=False)}
B = PLAN.world.bounds
TARGETS = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT")
INTERESTING = sorted({getattr(mavlink2, f"MAVLINK_MSG_ID_{t}") for t in (
    "HEARTBEAT", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS", "BATTERY_STATUS", "GPS_RAW_INT",
    "EKF_STATUS_REPORT", "GPS_GLOBAL_ORIGIN", "HOME_POSITION", "SYSTEM_TIME", "VFR_HUD", "STATUSTEXT", "DISTANCE_SENSOR",
    "COMMAND_ACK", "TIMESYNC", "SIM_STATE", "PARAM_VALUE", "RADIO_STATUS")})
_INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-2**15, 2**15 - 1), "uint16_t": (0, 2**16 - 1),
               "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}
NUMBER_FIELDS = [f for f in ("vehicle_time_s", "local_time_s", "global_time_s", "position_time_s", "roll_rad", "pitch_rad", "yaw_rad",
                             "yaw_rate_rad_s", "attitude_time_s", "depth_m", "altitude_above_seabed_m", "battery_voltage_v",
                             "battery_remaining_pct", "battery_current_a", "gps_eph_m", "gps_speed_m_s", "gps_course_rad", "gps_time_s")]


_FLOATS = {kind: st.one_of(st.floats(width=width), st.sampled_from([0.0, 1e6, -1e6, 3.4e38]))
           for kind, width in (("float", 32), ("double", 64))}
_INTS = {kind: st.one_of(st.integers(lo, hi), st.sampled_from([lo, hi, 0])) for kind, (lo, hi) in _INT_RANGES.items()}
_FIELDS: dict[int, st.SearchStrategy] = {}


def _fields_of(msg_id: int) -> st.SearchStrategy:
    """Any values of message ``msg_id``'s fields, in constructor order (cached: strategies are costly to build)."""
    if msg_id not in _FIELDS:
        cls = mavlink2.mavlink_map[msg_id]
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
        parts = []
        for name, kind in zip(cls.fieldnames, cls.fieldtypes):
            n = lengths.get(name, 0)
            one = _FLOATS[kind] if kind in _FLOATS else _INTS.get(kind)
            if kind == "char":
                parts.append(st.binary(max_size=n or 1))
            elif kind == "uint8_t" and n:
                parts.append(st.binary(min_size=n, max_size=n).map(list))
            elif n:
                parts.append(st.tuples(one, one).map(lambda ab, n=n: [ab[0]] * (n - 1) + [ab[1]]))
            else:
                parts.append(one)
        _FIELDS[msg_id] = st.tuples(*parts)
    return _FIELDS[msg_id]


_MESSAGE_IDS = st.one_of(st.sampled_from(INTERESTING), st.sampled_from(sorted(mavlink2.mavlink_map)))


@st.composite
def _message(draw) -> mavlink2.MAVLink_message:
    msg_id = draw(_MESSAGE_IDS)
    return mavlink2.mavlink_map[msg_id](*draw(_fields_of(msg_id)))


_KINDS = st.sampled_from(["bytes", "message", "message", "message", "truncated", "corrupted", "unknown", "conflict", "spoofed"])
_BYTES = st.binary(max_size=300)
_SYSTEMS = st.one_of(st.sampled_from([SYSIDS["auv"], SYSIDS["asv"], 0, 255]), st.integers(0, 255))
_COMPONENTS = st.one_of(st.sampled_from([1, 1, 0, 190, 191]), st.integers(0, 255))


@st.composite
def _frame(draw) -> bytes:
    """One thing a hostile network may deliver."""
    kind = draw(_KINDS)
    if kind == "bytes":
        return draw(_BYTES)
    system = draw(_SYSTEMS)
    component = draw(_COMPONENTS)
    voice = VehicleVoice(system, component)
    voice.mav.seq = draw(st.integers(0, 255))
    if kind == "unknown":
        payload = draw(st.binary(max_size=40))
        msg_id = draw(st.integers(0, 2**24 - 1).filter(lambda i: i not in mavlink2.mavlink_map))
        header = struct.pack("<BBBBBBB", 0xFD, len(payload), 0, 0, voice.mav.seq, system, component) + msg_id.to_bytes(3, "little")
        return header + payload + draw(st.binary(min_size=2, max_size=2))
    if kind == "conflict":  # another vehicle with the same id: the wrong MAV_TYPE, then a position of its own
        vehicle = draw(st.sampled_from(["auv", "asv"]))
        voice = VehicleVoice(SYSIDS[vehicle])
        other = MAV_TYPES["asv" if vehicle == "auv" else "auv"]
        return voice.heartbeat(other, armed=draw(st.booleans())) + voice.local_position(
            [draw(st.floats(-1e4, 1e4)) for _ in range(3)])
    msg = draw(_message())
    if kind == "spoofed":  # the vehicle's own id, any component
        voice = VehicleVoice(draw(st.sampled_from([SYSIDS["auv"], SYSIDS["asv"]])), component)
    try:
        packed = voice.pack(msg)
    except (struct.error, TypeError, ValueError, OverflowError):
        return draw(st.binary(max_size=100))
    if kind == "truncated":
        return packed[: draw(st.integers(0, max(0, len(packed) - 1)))]
    if kind == "corrupted":
        data = bytearray(packed)
        i = draw(st.integers(0, len(data) - 1))
        data[i] ^= draw(st.integers(1, 255))
        return bytes(data)
    return packed


def _inside(p, vehicle: str) -> bool:
    m = OPTIONS.margin_m + 0.05  # the wire's resolution
    ok = B.north_m[0] - m <= p[0] <= B.north_m[1] + m and B.east_m[0] - m <= p[1] <= B.east_m[1] + m
    return ok and (vehicle == "asv" or -m <= p[2] <= B.max_depth_m + m)


def _world():
    vehicles = memory_vehicles(ORIGIN, rov_offset_ned=(1.0, -1.0, 0.0))
    guards = EnvelopeGuards.install(vehicles.adapters, PLAN, OPTIONS, roles=ROLES)
    reports = []
    for vehicle, adapter in vehicles.adapters.items():
        adapter.link.on_event(lambda ev, v=vehicle: reports.append((v, ev.kind, ev.text)))
    return vehicles, guards, reports


def _check_state(state) -> None:
    for name in NUMBER_FIELDS:
        value = getattr(state, name)
        assert value is None or math.isfinite(value), (name, value)
    for name in ("position_plan_ned", "velocity_plan_ned", "local_position_ned", "local_velocity_ned"):
        value = getattr(state, name)
        assert value is None or np.all(np.isfinite(value)), (name, value)
    for point in (state.global_position, state.gps_position, state.ekf_origin, state.home):
        assert point is None or (abs(point.lat_deg) <= 90 and abs(point.lon_deg) <= 180 and math.isfinite(point.alt_m)), point


def _check_targets(vehicles, v: str, seen: dict) -> None:
    """Every target the link wrote is inside the envelope (judged here, apart from the guard)."""
    adapter = vehicles.adapters[v]
    for msg in sent_messages(vehicles.transports[v]):
        if msg.get_type() not in TARGETS:
            continue
        seen["targets"][v] += 1
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and (msg.type_mask & 0b111) != 0b111:
            assert _inside(adapter.frame_map.to_plan([msg.x, msg.y, msg.z]), v), msg
        if msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
            assert _inside(geodetic_to_plan(GeoPoint(msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt), ORIGIN), v), msg
        if (msg.type_mask & 0b111000) != 0b111000:
            assert math.hypot(msg.vx, msg.vy, msg.vz) <= OPTIONS.speed_factor * PLAN.limits[v].max_speed_m_s + 1e-6


def test_hostile_input_never_breaks_the_executor_nor_gets_a_target_past_the_envelope():
    vehicles, guards, reports = _world()
    seen = {"cases": 0, "targets": {"asv": 0, "auv": 0}}

    @given(frames=st.lists(_frame(), min_size=1, max_size=3), at=st.integers(0, 39), vehicle=st.sampled_from(["asv", "auv", "both"]))
    @settings(max_examples=CASES, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
    def case(frames, at, vehicle):
        seen["cases"] += 1
        for frame in frames:
            for v in ("asv", "auv"):
                if vehicle in (v, "both"):
                    vehicles.adapters[v].link.feed(frame)
        estimators = {"asv": AutopilotEstimator(surface_down_m=float(PLAN.position["asv"][0][2])), "auv": AutopilotEstimator()}
        for v, adapter in vehicles.adapters.items():
            state = adapter.state()
            _check_state(state)
            estimate = estimators[v].update(state)
            point = POINTS[v][at]
            snapshot = vehicle_snapshot(adapter, state, estimate, None, point, None)
            orjson.dumps(snapshot.to_dict(), option=orjson.OPT_SERIALIZE_NUMPY)
            if v == "auv":
                adapter.send_setpoint(rov_setpoint(point, 1.0))
            else:
                command = BoatGuidance().command(point, 1.0, estimate, 0.1)
                if command.position_ned is not None:
                    adapter.send_setpoint(stationary_setpoint(command.position_ned, None))
                else:
                    adapter.send_heading_speed(command.heading_rad, command.speed_m_s)
            if state.position_plan_ned is not None:  # held where it says it is, as at arming
                adapter.send_setpoint(stationary_setpoint(np.asarray(state.position_plan_ned, dtype=float), state.yaw_rad))
            _check_targets(vehicles, v, seen)
        for v in ("asv", "auv"):  # the genuine vehicles go on talking, from their plan starts
            vehicles.voices[v].boot_ms += 200
            vehicles.adapters[v].link.feed(vehicles.voices[v].heartbeat(MAV_TYPES[v]))
            vehicles.place(v, PLAN.position[v][0])

    try:
        case()
        time.sleep(5.5)  # one report period of the links' threads
        assert seen["cases"] >= CASES
        for vehicle, adapter in vehicles.adapters.items():
            link = adapter.link
            screened = link.stats_snapshot().screened
            print(f"{vehicle}: {seen['cases']} cases, bad frames {link.stats.bad_frames}, screened {screened}, "
                  f"targets sent {seen['targets'][vehicle]}, envelope {guards.counts()[vehicle]}, reboots {link.clock.reboots}, "
                  f"stream rounds {adapter.streams.rounds}")
            assert link.stats.bad_frames > 100
            assert {"unknown", "non_finite", "conflict", "implausible"} <= set(screened), screened
            assert seen["targets"][vehicle] > CASES / 4, "targets still went out: the vehicles were not locked out"
            assert any(v == vehicle and kind == "dropped" for v, kind, _ in reports), "drops are reported"
        assert sum(g.refusals for g in guards.guards.values()) > 0, "lying telemetry made the executor ask for targets the envelope refused"
    finally:
        vehicles.close()
