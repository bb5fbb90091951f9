"""What the differential tests against real ArduSub / ArduRover 4.7 SITL found wrong in the
built-in personalities, each pinned here on a fast loopback (the differential step named in
each test is the one that shows it against the firmware)."""

from __future__ import annotations

import numpy as np
import pytest
from mavlink_fakes import ORIGIN, KinematicVehicle, Loop, command, connect_client, of_type, stream_manual_control, texts

from coralguide.geodesy import GeoPoint
from sitl.mavlink import ArduRoverAutopilot, ArduSubAutopilot, AutopilotOptions, open_endpoint
from sitl.mavlink.frames import SimFrame

pytestmark = pytest.mark.timeout(30)

SET_MODE, ARM, SET_INTERVAL = 176, 400, 511
SUB_ALT_HOLD, SUB_GUIDED, SUB_SURFACE = 2, 4, 9
ROVER_MANUAL, ROVER_DOCK, ROVER_AUTO, ROVER_GUIDED = 0, 8, 10, 15
MSG_HOME_POSITION = 242
SIM = SimFrame(GeoPoint(*ORIGIN))


def _loop(autopilot_cls, vehicle: KinematicVehicle, system_id: int, **options: float) -> Loop:
    endpoint = open_endpoint("udpin:127.0.0.1:0")
    autopilot = autopilot_cls(vehicle, [endpoint], system_id=system_id, origin=ORIGIN,
                              options=AutopilotOptions.fast(**options))
    return Loop(vehicle, autopilot, connect_client(endpoint.client_url))


@pytest.fixture
def sub():
    loop = _loop(ArduSubAutopilot, KinematicVehicle(), 1, ekf_start_s=1.0)
    yield loop
    loop.client.close()
    loop.autopilot.close()
    assert loop.autopilot.handler_errors == 0


@pytest.fixture
def boat():
    vehicle = KinematicVehicle(name="asv", has_gps=True, has_dvl=False, max_speed_m_s=2.0, start_ned=(3.0, -4.0, 0.0))
    loop = _loop(ArduRoverAutopilot, vehicle, 2, ekf_start_s=1.0, gps_origin_delay_s=3.0, initialising_s=1.0)
    yield loop
    loop.client.close()
    loop.autopilot.close()
    assert loop.autopilot.handler_errors == 0


def _sub_ready(loop: Loop) -> None:
    stream_manual_control(loop)
    loop.collect(1.5)
    loop.client.mav.set_gps_global_origin_send(1, int(ORIGIN[0] * 1e7), int(ORIGIN[1] * 1e7), 0)
    assert loop.step_until(lambda: loop.autopilot.nav.position_ok(), 5.0)


def test_rov_reports_no_local_position_until_its_ekf_fuses_the_dvl() -> None:
    """sub.boot.data_stream_all_2hz: an origin alone is not a position (EKF3 getPosNE).
    The DVL is fused 3 s after the yaw alignment, so the origin (at 1.5 s) comes first."""
    sub = _loop(ArduSubAutopilot, KinematicVehicle(), 1, ekf_start_s=1.0, extnav_delay_s=3.0)
    try:
        _origin_before_the_dvl(sub)
    finally:
        sub.client.close()
        sub.autopilot.close()
    assert sub.autopilot.handler_errors == 0


def _origin_before_the_dvl(sub: Loop) -> None:
    stream_manual_control(sub)
    sub.collect(1.5)
    sub.client.mav.set_gps_global_origin_send(1, int(ORIGIN[0] * 1e7), int(ORIGIN[1] * 1e7), 0)
    assert sub.run_until(of_type("GPS_GLOBAL_ORIGIN"), 1.0) is not None
    early = [m for m in sub.collect(0.2) if m.get_type() == "LOCAL_POSITION_NED"]
    assert not sub.autopilot.nav.position_ok() and early == []
    assert sub.step_until(lambda: sub.autopilot.nav.position_ok(), 5.0)
    assert sub.run_until(of_type("LOCAL_POSITION_NED"), 1.0) is not None


def test_surface_mode_hands_over_to_alt_hold_at_the_surface(sub: Loop) -> None:
    """sub.modes.armed.surface: ModeSurface::run -> ALT_HOLD once at_surface (armed only)."""
    _sub_ready(sub)
    assert command(sub, SET_MODE, 1, SUB_SURFACE).result == 0
    sub.collect(1.0)
    assert sub.autopilot.mode == SUB_SURFACE  # disarmed: the detector does not run
    assert command(sub, ARM, 1).result == 0
    assert sub.run_until(of_type("HEARTBEAT", custom_mode=SUB_ALT_HOLD), 2.0) is not None


def test_rov_posvel_target_runs_ahead_at_twice_its_velocity_until_it_lapses(sub: Loop) -> None:
    """sub.guided.local_ned.posvel: the firmware advances the target twice per loop."""
    _sub_ready(sub)
    assert command(sub, SET_MODE, 1, SUB_GUIDED).result == 0
    assert command(sub, ARM, 1).result == 0
    local = sub.run_until(of_type("LOCAL_POSITION_NED"), 1.0)
    sub.client.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DC0, local.x, local.y + 2.0, local.z,
                                                      0, 0.3, 0, 0, 0, 0, 0, 0)
    sent = sub.autopilot.nav.ekf.to_sim(np.array([local.x, local.y + 2.0, local.z]))
    sub.collect(5.0)  # past the 3 s lapse of the velocity
    target = sub.vehicle.demand.target_position_ned  # what the controller is given
    np.testing.assert_allclose(target - sent, [0.0, 2 * 0.3 * 3.0, 0.0], atol=0.1)


def test_home_position_streams_at_the_interval_asked(sub: Loop) -> None:
    """sub.streams.home_position_1hz: any message the vehicle can build, at any interval."""
    _sub_ready(sub)
    assert command(sub, ARM, 1).result == 0  # home is set at arming
    assert command(sub, SET_INTERVAL, MSG_HOME_POSITION, 500_000).result == 0
    homes = [m for m in sub.collect(3.0) if m.get_type() == "HOME_POSITION"]
    assert 5 <= len(homes) <= 7


def _upload(loop: Loop, system: int, use_int: bool) -> tuple[list[str], int]:
    mav = loop.client.mav
    mav.mission_count_send(system, 1, 2, 0)
    kinds = []
    for seq in range(2):
        req = loop.run_until(lambda m: m.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT"), 2.0)
        assert req is not None and req.seq == seq
        kinds.append(req.get_type())
        where = SIM.to_geodetic(np.array([5.0 * seq, 0.0, 0.0]))
        if use_int:
            mav.mission_item_int_send(system, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, int(where.lat_deg * 1e7),
                                      int(where.lon_deg * 1e7), 0.0, 0)
        else:
            mav.mission_item_send(system, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, where.lat_deg, where.lon_deg, 0.0, 0)
    return kinds, loop.run_until(of_type("MISSION_ACK"), 1.0).type


def test_uploads_are_announced_and_the_old_item_message_warned_about(sub: Loop) -> None:
    """sub.mission.upload_int / upload_float_items: "Flight plan received", and the warning
    about MISSION_ITEM once per boot. Items are asked with MISSION_REQUEST_INT, where the
    firmware uses MISSION_REQUEST (deliberate: differences.toml, mission-request-int)."""
    _sub_ready(sub)
    assert _upload(sub, 1, use_int=True) == (["MISSION_REQUEST_INT", "MISSION_REQUEST_INT"], 0)
    assert "Flight plan received" in texts(sub.received)
    for _ in range(2):
        assert _upload(sub, 1, use_int=False)[1] == 0
    assert texts(sub.received).count("got MISSION_ITEM; GCS should send MISSION_ITEM_INT") == 1


def _count(loop: Loop, system: int) -> int:
    loop.client.mav.mission_request_list_send(system, 1, 0)
    return loop.run_until(of_type("MISSION_COUNT"), 1.0).count


def test_cleared_mission_counts_no_home_until_the_rov_sets_home_again(sub: Loop) -> None:
    """sub.mission.download_empty: AP_Mission::clear truncates to 0; home is written back when set."""
    _sub_ready(sub)
    assert command(sub, ARM, 1).result == 0
    sub.client.mav.mission_clear_all_send(1, 1, 0)
    assert sub.run_until(of_type("MISSION_ACK"), 1.0).type == 0
    assert _count(sub, 1) == 0
    assert command(sub, ARM, 0).result == 0
    assert command(sub, ARM, 1).result == 0  # arming re-takes home
    assert _count(sub, 1) == 1


def test_boat_writes_its_home_item_back_once_it_moves_half_a_metre(boat: Loop) -> None:
    """boat.mission.download_empty: Rover's update_home (disarmed) re-sets home, and with it
    the mission's home item, only once the boat is DISTANCE_HOME_MINCHANGE (0.5 m) away."""
    assert boat.run_until(of_type("GPS_GLOBAL_ORIGIN"), 6.0) is not None
    boat.collect(0.5)
    boat.client.mav.mission_clear_all_send(2, 1, 0)
    assert boat.run_until(of_type("MISSION_ACK"), 1.0).type == 0
    assert _count(boat, 2) == 0
    boat.vehicle.position[0] += 0.3
    boat.collect(0.5)
    assert _count(boat, 2) == 0
    boat.vehicle.position[0] += 0.3
    assert boat.run_until(of_type("HOME_POSITION"), 1.0) is not None
    assert _count(boat, 2) == 1


def test_auto_says_which_item_it_starts_even_disarmed(boat: Loop) -> None:
    """boat.mission.start_disarmed: AP_Mission::start_command says "Mission: 1 WP" on entering
    AUTO (real ArduRover 4.7 does so disarmed), and again each time AUTO is entered."""
    assert boat.run_until(of_type("GPS_GLOBAL_ORIGIN"), 6.0) is not None
    assert _upload(boat, 2, use_int=True)[1] == 0
    for _ in range(2):
        mark = boat.mark()
        assert command(boat, SET_MODE, 1, ROVER_AUTO, target_system=2).result == 0
        boat.collect(0.5)
        assert texts(boat.received[mark:]).count("Mission: 1 WP") == 1
        assert command(boat, SET_MODE, 1, ROVER_MANUAL, target_system=2).result == 0
    heartbeat = boat.run_until(of_type("HEARTBEAT"), 1.5)
    assert heartbeat is not None and not heartbeat.base_mode & 128  # never armed


def test_dock_is_refused_for_want_of_a_target(boat: Loop) -> None:
    """boat.modes.disarmed.dock: ModeDock::_enter says why before "Flight mode change failed"."""
    boat.collect(1.5)
    assert command(boat, SET_MODE, 1, ROVER_DOCK, target_system=2).result == 4
    assert texts(boat.received)[-2:] == ["Dock: target not acquired", "Flight mode change failed"]


def test_boat_mission_end_loiters_by_default(boat: Loop) -> None:
    """boat.param.read_guidance: Rover::init_ardupilot makes MIS_DONE_BEHAVE 1 (loiter) on a boat."""
    assert boat.autopilot.params.get_int("MIS_DONE_BEHAVE") == 1


class _NoClient:
    """Stands in for the ground station while its TCP connection is closed."""

    def recv_match(self, blocking: bool = False) -> None:
        return None


def _away_then_back(loop: Loop, endpoint, away_s: float) -> list[str]:
    """Close the client, say something while nobody is connected, stay away ``away_s``
    simulated seconds, reconnect: the texts the new connection gets in its first second."""
    url = endpoint.client_url
    loop.client.close()
    loop.client = _NoClient()
    assert loop.step_until(lambda: not endpoint.peers(), 2.0)
    loop.autopilot.send_text(4, "said while away")
    loop.collect(away_s)
    loop.client = connect_client(url)
    return [t for t in texts(loop.collect(1.0)) if t == "said while away"]


@pytest.mark.parametrize("away_s, delivered", [(3.0, ["said while away"]), (6.0, [])])
def test_statustext_waits_up_to_5_s_for_a_tcp_client_to_reconnect(away_s: float, delivered: list[str]) -> None:
    """sub.fs.link_closed: GCS_MAVLINK queues a STATUSTEXT while the port has no room (SITL's
    TCP port has none while no client is connected) and prunes it after 5 s."""
    endpoint = open_endpoint("tcpin:127.0.0.1:0")
    vehicle = KinematicVehicle()
    autopilot = ArduSubAutopilot(vehicle, [endpoint], system_id=1, origin=ORIGIN, options=AutopilotOptions.fast())
    loop = Loop(vehicle, autopilot, connect_client(endpoint.client_url))
    try:
        loop.collect(0.5)
        assert endpoint.peers()
        assert _away_then_back(loop, endpoint, away_s) == delivered
    finally:
        loop.client.close()
        autopilot.close()
    assert autopilot.handler_errors == 0
