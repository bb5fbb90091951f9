"""What MAVSDK and MAVProxy rely on, as ArduPilot does it (found by the conformance tests)."""

from __future__ import annotations

import pytest
from mavlink_fakes import ORIGIN, KinematicVehicle, Loop, command, connect_client, of_type, stream_manual_control

from sitl.mavlink import ArduSubAutopilot, AutopilotOptions, open_endpoint

pytestmark = pytest.mark.timeout(20)

PREARM_BIT = 1 << 28
GUIDED, SET_MODE, ARM = 4, 176, 400
MISSION_ERROR, MISSION_ACCEPTED = 1, 0


@pytest.fixture
def loop():
    endpoint = open_endpoint("udpin:127.0.0.1:0")
    autopilot = ArduSubAutopilot(KinematicVehicle(), [endpoint], system_id=1, origin=ORIGIN, options=AutopilotOptions.fast(ekf_start_s=1.0))
    client = connect_client(endpoint.client_url)
    harness = Loop(autopilot.vehicle, autopilot, client)
    yield harness
    client.close()
    autopilot.close()
    assert autopilot.handler_errors == 0


def _guided_and_armed(loop: Loop) -> None:
    stream_manual_control(loop)
    loop.collect(1.5)
    loop.client.mav.set_gps_global_origin_send(1, int(ORIGIN[0] * 1e7), int(ORIGIN[1] * 1e7), 0)
    loop.collect(0.5)
    assert command(loop, SET_MODE, 1, GUIDED).result == 0
    assert command(loop, ARM, 1).result == 0


def test_sys_status_carries_the_prearm_bit_healthy_only_when_armable(loop: Loop) -> None:
    early = loop.run_until(of_type("SYS_STATUS"), 2.0)
    assert early.onboard_control_sensors_present & PREARM_BIT
    assert early.onboard_control_sensors_enabled & PREARM_BIT  # ARMING_CHECK is on by default
    assert not early.onboard_control_sensors_health & PREARM_BIT  # no origin yet: not armable
    _guided_and_armed(loop)
    later = loop.run_until(of_type("SYS_STATUS"), 2.0, since=loop.mark())
    assert later.onboard_control_sensors_health & PREARM_BIT


def test_mission_item_0_is_home_even_before_home_is_known(loop: Loop) -> None:
    loop.client.mav.mission_request_int_send(1, 1, 0, 0)
    item = loop.run_until(of_type("MISSION_ITEM_INT", seq=0), 1.0)
    assert item is not None and (item.x, item.y, item.z) == (0, 0, 0.0)


def test_a_stray_mission_item_is_refused_with_an_error(loop: Loop) -> None:
    loop.client.mav.mission_item_int_send(1, 1, 1, 6, 16, 0, 1, 0, 0, 0, 0, 470001000, 80002000, 5.0, 0)
    ack = loop.run_until(of_type("MISSION_ACK"), 1.0)
    assert ack is not None and ack.type == MISSION_ERROR


def test_fly_here_waypoint_needs_guided_then_becomes_the_guided_target(loop: Loop) -> None:
    lat, lon = int(ORIGIN[0] * 1e7) + 300, int(ORIGIN[1] * 1e7)
    loop.client.mav.mission_item_int_send(1, 1, 0, 6, 16, 2, 1, 0, 0, 0, 0, lat, lon, -2.0, 0)
    refused = loop.run_until(of_type("MISSION_ACK"), 1.0)
    assert refused is not None and refused.type == MISSION_ERROR  # MANUAL: not a guided mode
    _guided_and_armed(loop)
    mark = loop.mark()
    loop.client.mav.mission_item_int_send(1, 1, 0, 6, 16, 2, 1, 0, 0, 0, 0, lat, lon, -2.0, 0)
    accepted = loop.run_until(of_type("MISSION_ACK"), 1.0, since=mark)
    assert accepted is not None and accepted.type == MISSION_ACCEPTED
    loop.collect(0.2)
    target = loop.autopilot.vehicle.demand.target_position_ned
    assert target is not None and target[0] == pytest.approx(300 * 1e-7 * 111_320, abs=0.2)
    assert target[2] == pytest.approx(2.0, abs=0.05)
