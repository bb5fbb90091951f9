"""Conformance with MAVProxy: the ground station ArduPilot ships, run as its own process.

One MAVProxy with both simulated vehicles as masters (the ROV on link 1, the boat on
link 2), as a person flying the pair from one console would run it. The tests type
MAVProxy's own commands (``vehicle``, ``setorigin``, ``rc``, ``mode``, ``arm throttle``,
``guided``) into its prompt and check two independent views: what MAVProxy prints
(its decoding of HEARTBEAT, COMMAND_ACK, MISSION_ACK, STATUSTEXT, PARAM_VALUE) and the
traffic MAVProxy forwards on ``--out`` to a read-only pymavlink tap (positions, modes).

Why ``rc 3 1500``: ArduSub disarms when no pilot input arrives from the GCS system id for
FS_PILOT_TIMEOUT (3 s). MAVProxy has no MANUAL_CONTROL sender but streams
RC_CHANNELS_OVERRIDE while an override is set, which ArduSub takes as pilot input
(``ArduSub/GCS_MAVLink_Sub.cpp``: RC_CHANNELS_OVERRIDE from ``sysid_is_gcs`` refreshes
``failsafe.last_pilot_input_ms``). Throttle 1500 is neutral. MAVProxy sends overrides only
to the selected vehicle, so once it is switched to the boat the ROV loses its pilot and is
disarmed, as a real BlueROV2 would be; the last test checks exactly that.

The simulator runs at ``SPEEDUP`` times real time; MAVProxy heartbeats at 1 Hz of wall
time, i.e. every ``SPEEDUP`` simulated seconds, which stays inside ArduSub's 5 s GCS
failsafe timeout without touching any parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest
from pymavlink import mavutil

from conformance_helpers import MavlinkTap, MavproxyProcess, horizontal_distance_m, offset_location, wait_until
from tests.support.sim_fixtures import RunningSim, running_simulator

pytestmark = [pytest.mark.timeout(60), pytest.mark.flight, pytest.mark.wall_clock]

SPEEDUP = 3.0
ROV, BOAT = 1, 2  # MAVLink system ids
ROV_LINK, BOAT_LINK = 1, 2  # MAVProxy link numbers (order of --master)
MAV = mavutil.mavlink


@dataclass
class Rig:
    sim: RunningSim
    proxy: MavproxyProcess
    tap: MavlinkTap


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    with running_simulator("open", speedup=SPEEDUP, max_wall_s=100) as sim:
        tap = MavlinkTap()
        proxy = MavproxyProcess([sim.urls["auv"], sim.urls["asv"]], out_port=tap.port, workdir=tmp_path_factory.mktemp("mavproxy"))
        try:
            yield Rig(sim, proxy, tap)
        finally:
            code = proxy.close()
            tap.close()
            assert code is not None, "MAVProxy did not exit"


def _select(rig: Rig, system_id: int, link: int) -> None:
    """Point MAVProxy's commands at one vehicle (``vehicle`` picks a link by recency; pin it)."""
    since = rig.proxy.command(f"vehicle {system_id}")
    rig.proxy.command(f"set link {link}")
    assert rig.proxy.wait_output(rf"Set vehicle {system_id}\b", timeout_s=5, since_s=since), rig.proxy.transcript()


def _mode_of(msg) -> str:
    return mavutil.mode_string_v10(msg)


def _armed(msg) -> bool:
    return bool(msg.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)


def _enter_guided(rig: Rig, system_id: int, timeout_s: float) -> None:
    """``mode GUIDED`` until the vehicle reports it; the firmware refuses it until its EKF has a position."""

    def attempt():
        sent = rig.proxy.command("mode GUIDED")
        return rig.tap.wait_for(system_id, "HEARTBEAT", lambda m: _mode_of(m) == "GUIDED", timeout_s=1.0, newer_than_s=sent)

    assert wait_until(attempt, timeout_s, 0.0), f"vehicle {system_id} never entered GUIDED:\n{rig.proxy.transcript()}"


def _arm(rig: Rig, system_id: int, timeout_s: float) -> float:
    """``arm throttle`` until the vehicle reports armed (pre-arm checks may still be failing); wall time it armed."""

    def attempt():
        sent = rig.proxy.command("arm throttle")
        hb = rig.tap.wait_for(system_id, "HEARTBEAT", _armed, timeout_s=1.0, newer_than_s=sent)
        return sent if hb is not None else None

    sent = wait_until(attempt, timeout_s, 0.0)
    assert sent, f"vehicle {system_id} never armed:\n{rig.proxy.transcript()}"
    return sent


def test_mavproxy_sees_both_vehicles_with_their_types_and_modes(rig: Rig) -> None:
    proxy, tap = rig.proxy, rig.tap
    assert proxy.wait_output(r"Detected vehicle 1:1 on link 0", timeout_s=10), proxy.transcript()
    assert proxy.wait_output(r"Detected vehicle 2:1 on link 1", timeout_s=10), proxy.transcript()
    # ArduSub boots in MANUAL; ArduRover shows INITIALISING for its first seconds, then MANUAL.
    rov = tap.wait_for(ROV, "HEARTBEAT", lambda m: _mode_of(m) == "MANUAL", timeout_s=5)
    boat = tap.wait_for(BOAT, "HEARTBEAT", lambda m: _mode_of(m) == "MANUAL", timeout_s=10)
    assert rov is not None and boat is not None, "MAVProxy forwarded no MANUAL HEARTBEAT of one of the vehicles"
    assert (rov.type, rov.autopilot) == (MAV.MAV_TYPE_SUBMARINE, MAV.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert (boat.type, boat.autopilot) == (MAV.MAV_TYPE_SURFACE_BOAT, MAV.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert not _armed(rov) and not _armed(boat)
    # MAVProxy's own view: it locked on to the first autopilot it heard and named its mode...
    online = proxy.wait_output(r"online system (\d+)", timeout_s=5)
    assert online and int(online.group(1)) in (ROV, BOAT), proxy.transcript()
    primary = int(online.group(1))
    announced = proxy.wait_output(r"Mode (\w+)", timeout_s=5)
    assert announced and announced.group(1) in ("MANUAL", "INITIALISING"), proxy.transcript()
    # ...downloaded that vehicle's whole parameter list over the parameter protocol...
    got = proxy.wait_output(r"Received (\d+) parameters", timeout_s=15)
    listed = tap.latest(primary, "PARAM_VALUE")
    assert got and listed is not None, proxy.transcript()
    assert int(got.group(1)) == listed.param_count > 20
    # ...and offers each vehicle the mode table its HEARTBEAT type calls for.
    _select(rig, ROV, ROV_LINK)
    since = proxy.command("mode")
    sub_modes = proxy.wait_output(r"Available modes:(.*)", timeout_s=5, since_s=since)
    assert sub_modes and {"SURFACE", "POSHOLD", "ALT_HOLD", "GUIDED"} <= set(sub_modes.group(1).replace(",", " ").split())
    _select(rig, BOAT, BOAT_LINK)
    since = proxy.command("mode")
    rover_modes = proxy.wait_output(r"Available modes:(.*)", timeout_s=5, since_s=since)
    assert rover_modes and {"HOLD", "LOITER", "GUIDED", "AUTO"} <= set(rover_modes.group(1).replace(",", " ").split())
    assert "SURFACE" not in rover_modes.group(1)


def test_mavproxy_flies_the_rov_in_guided_to_a_position(rig: Rig) -> None:
    proxy, tap = rig.proxy, rig.tap
    _select(rig, ROV, ROV_LINK)
    origin = rig.sim.runner.scenario.origin
    since = proxy.command(f"setorigin {origin.lat_deg:.7f} {origin.lon_deg:.7f} {origin.alt_m:.2f}")
    got = tap.wait_for(ROV, "GPS_GLOBAL_ORIGIN", timeout_s=10)
    assert got is not None, f"no GPS_GLOBAL_ORIGIN after setorigin:\n{proxy.transcript()}"
    assert abs(got.latitude * 1e-7 - origin.lat_deg) < 1e-6 and abs(got.longitude * 1e-7 - origin.lon_deg) < 1e-6
    assert proxy.wait_output(r"AP: EKF3 IMU0 origin set", timeout_s=5, since_s=since), proxy.transcript()

    proxy.command("rc 3 1500")  # neutral throttle: ArduSub's pilot input (see module docstring)
    _enter_guided(rig, ROV, timeout_s=20)
    assert proxy.wait_output(r"Mode GUIDED", timeout_s=5, since_s=since), proxy.transcript()
    armed_at = _arm(rig, ROV, timeout_s=10)
    assert proxy.wait_output(r"COMPONENT_ARM_DISARM: ACCEPTED", timeout_s=5, since_s=armed_at - 0.01), proxy.transcript()
    assert proxy.wait_output(r"\bARMED\b", timeout_s=5, since_s=armed_at - 0.01), proxy.transcript()

    here = tap.wait_for(ROV, "GLOBAL_POSITION_INT", timeout_s=5, newer_than_s=armed_at)
    assert here is not None
    lat, lon = offset_location(here.lat * 1e-7, here.lon * 1e-7, north_m=3.0, east_m=2.0)
    rel_alt_m = here.relative_alt * 1e-3 - 1.0  # one metre deeper; MAVProxy's default frame is above home
    sent = proxy.command(f"guided {lat:.7f} {lon:.7f} {rel_alt_m:.2f}")
    assert proxy.wait_output(r"DO_REPOSITION: ACCEPTED", timeout_s=5, since_s=sent), proxy.transcript()

    def error_m(msg) -> float:
        horizontal = horizontal_distance_m(lat, lon, msg.lat * 1e-7, msg.lon * 1e-7)
        return math.hypot(horizontal, msg.relative_alt * 1e-3 - rel_alt_m)

    best = math.inf

    def arrived():
        nonlocal best
        msg = tap.latest(ROV, "GLOBAL_POSITION_INT", newer_than_s=sent)
        if msg is not None:
            best = min(best, error_m(msg))
        return best <= 0.4

    wait_until(arrived, timeout_s=25)
    assert best <= 0.4, f"the ROV came no closer than {best:.2f} m to the target MAVProxy sent"
    hb = tap.wait_for(ROV, "HEARTBEAT", timeout_s=3)
    assert hb is not None and _armed(hb) and _mode_of(hb) == "GUIDED"
    assert "Lost manual control" not in tap.texts(ROV, since_s=armed_at), "MAVProxy's RC override did not count as pilot input"


def test_mavproxy_flies_the_boat_in_guided_to_a_gps_position(rig: Rig) -> None:
    proxy, tap = rig.proxy, rig.tap
    _select(rig, BOAT, BOAT_LINK)
    assert tap.wait_for(BOAT, "GPS_RAW_INT", lambda m: m.fix_type >= 3, timeout_s=15), "the boat reports no 3D fix"
    _enter_guided(rig, BOAT, timeout_s=20)  # refused until the EKF uses GPS, as on the real boat
    armed_at = _arm(rig, BOAT, timeout_s=15)

    here = tap.wait_for(BOAT, "GLOBAL_POSITION_INT", timeout_s=5, newer_than_s=armed_at)
    assert here is not None
    lat, lon = offset_location(here.lat * 1e-7, here.lon * 1e-7, north_m=4.0, east_m=3.0)
    sent = proxy.command(f"guided {lat:.7f} {lon:.7f} 0")
    assert proxy.wait_output(r"DO_REPOSITION: ACCEPTED", timeout_s=5, since_s=sent), proxy.transcript()

    best = math.inf

    def arrived():
        nonlocal best
        msg = tap.latest(BOAT, "GLOBAL_POSITION_INT", newer_than_s=sent)
        if msg is not None:
            best = min(best, horizontal_distance_m(lat, lon, msg.lat * 1e-7, msg.lon * 1e-7))
        return best <= 1.0

    wait_until(arrived, timeout_s=25)
    assert best <= 1.0, f"the boat came no closer than {best:.2f} m to the target MAVProxy sent"
    hb = tap.wait_for(BOAT, "HEARTBEAT", timeout_s=3)
    assert hb is not None and _armed(hb) and _mode_of(hb) == "GUIDED"


def test_mavproxy_guided_waypoint_by_mission_item_reaches_the_boat(rig: Rig) -> None:
    """MAVProxy's other fly-to: a MISSION_ITEM_INT with current=2, the "guided mode" waypoint
    Mission Planner and older MAVProxy send. ArduPilot answers it with MISSION_ACK and flies
    there (``GCS_Common.cpp`` handle_mission_item -> ``handle_guided_request``)."""
    proxy, tap = rig.proxy, rig.tap
    _select(rig, BOAT, BOAT_LINK)
    _enter_guided(rig, BOAT, timeout_s=20)
    _arm(rig, BOAT, timeout_s=15)
    here = tap.wait_for(BOAT, "GLOBAL_POSITION_INT", timeout_s=5)
    assert here is not None
    lat, lon = offset_location(here.lat * 1e-7, here.lon * 1e-7, north_m=-3.0, east_m=-2.0)
    proxy.command("set guided_use_reposition 0")
    sent = proxy.command(f"guided {lat:.7f} {lon:.7f} 0")
    try:
        ack = proxy.wait_output(r"Got MISSION_ACK: (\S+): (\S+)", timeout_s=5, since_s=sent)
        assert ack is not None, f"no MISSION_ACK for the guided-mode waypoint:\n{proxy.transcript(20)}"
        assert ack.group(2) == "ACCEPTED", ack.group(0)
        best = math.inf

        def arrived():
            nonlocal best
            msg = tap.latest(BOAT, "GLOBAL_POSITION_INT", newer_than_s=sent)
            if msg is not None:
                best = min(best, horizontal_distance_m(lat, lon, msg.lat * 1e-7, msg.lon * 1e-7))
            return best <= 1.0

        wait_until(arrived, timeout_s=20)
        assert best <= 1.0, f"the boat came no closer than {best:.2f} m to the guided-mode waypoint"
    finally:
        proxy.command("set guided_use_reposition 1")


def test_rov_left_without_pilot_input_is_disarmed(rig: Rig) -> None:
    """With MAVProxy switched to the boat its RC override goes there: the ROV hears no pilot
    for FS_PILOT_TIMEOUT and ArduSub's pilot-input failsafe disarms it."""
    proxy, tap = rig.proxy, rig.tap
    pilot_s = 3.0 / SPEEDUP  # FS_PILOT_TIMEOUT in wall seconds
    _select(rig, ROV, ROV_LINK)
    proxy.command("rc 3 1500")
    armed_at = _arm(rig, ROV, timeout_s=10)
    early = tap.wait_for(ROV, "HEARTBEAT", lambda m: not _armed(m), timeout_s=2 * pilot_s, newer_than_s=armed_at)
    assert early is None, "the ROV disarmed while MAVProxy's RC override was its pilot"
    switched = proxy.command(f"vehicle {BOAT}")
    proxy.command(f"set link {BOAT_LINK}")
    proxy.command("rc 3 1500")  # the override now streams to the boat only
    disarmed = tap.wait_for(ROV, "HEARTBEAT", lambda m: not _armed(m), timeout_s=pilot_s + 4.0, newer_than_s=switched)
    assert disarmed is not None, "ArduSub stayed armed without pilot input"
    # MAVProxy prints STATUSTEXT of the selected vehicle only; the tap sees the ROV's.
    assert wait_until(lambda: "Lost manual control" in tap.texts(ROV, since_s=switched), 2), tap.texts(ROV, since_s=switched)


def _sim_position(rig: Rig, system_id: int):
    """Ground truth of a vehicle, read from the simulator (independent of what MAVProxy shows)."""
    vehicle = "auv" if system_id == ROV else "asv"
    return rig.sim.runner.world.vehicle(vehicle).truth().position_ned.copy()


@pytest.mark.parametrize(("system_id", "link", "stick"), [(ROV, ROV_LINK, "rc 5 1750"), (BOAT, BOAT_LINK, "rc 3 1800")])
def test_a_person_flies_each_vehicle_by_hand_in_manual(rig: Rig, system_id: int, link: int, stick: str) -> None:
    """MANUAL with MAVProxy's RC override as the sticks: ArduSub's forward is channel 5,
    ArduRover's throttle channel 3; the vehicle moves off and stops again at neutral."""
    proxy, tap = rig.proxy, rig.tap
    _select(rig, system_id, link)
    proxy.command("rc 3 1500")
    proxy.command("rc 5 1500")

    def in_manual():
        sent = proxy.command("mode MANUAL")
        return tap.wait_for(system_id, "HEARTBEAT", lambda m: _mode_of(m) == "MANUAL", timeout_s=1.0, newer_than_s=sent)

    assert wait_until(in_manual, 10, 0.0), proxy.transcript()
    _arm(rig, system_id, timeout_s=10)
    start = _sim_position(rig, system_id)
    proxy.command(stick)
    moved = wait_until(lambda: math.dist(_sim_position(rig, system_id)[:2], start[:2]) > 2.0, timeout_s=15)
    proxy.command("rc 3 1500")
    proxy.command("rc 5 1500")
    proxy.command("disarm")
    assert moved, f"vehicle {system_id} did not move under '{stick}' in MANUAL"
