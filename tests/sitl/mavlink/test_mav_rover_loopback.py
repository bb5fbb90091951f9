"""ArduRover (BlueBoat) personality against a real pymavlink client over UDP, on a simulated clock."""

from __future__ import annotations

import numpy as np
import pytest
from mavlink_fakes import ORIGIN, KinematicVehicle, Loop, command, connect_client, of_type, stream_heartbeats, texts
from pymavlink import mavutil

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind
from sitl.mavlink import ArduRoverAutopilot, AutopilotOptions, open_endpoint
from sitl.mavlink.frames import SimFrame

pytestmark = pytest.mark.timeout(20)

MANUAL, HOLD, LOITER, AUTO, GUIDED, INITIALISING = 0, 4, 5, 10, 15, 16
SET_MODE, ARM = 176, 400
SIM = SimFrame(GeoPoint(*ORIGIN))


@pytest.fixture
def loop():
    endpoint = open_endpoint("udpin:127.0.0.1:0")
    vehicle = KinematicVehicle(name="asv", has_gps=True, has_dvl=False, max_speed_m_s=2.0, start_ned=(3.0, -4.0, 0.0))
    options = AutopilotOptions.fast(ekf_start_s=1.0, gps_origin_delay_s=3.0, initialising_s=1.0)
    autopilot = ArduRoverAutopilot(vehicle, [endpoint], system_id=2, origin=ORIGIN, options=options)
    client = connect_client(endpoint.client_url)
    harness = Loop(vehicle, autopilot, client)
    yield harness
    client.close()
    autopilot.close()
    assert autopilot.handler_errors == 0


def _ready(loop: Loop) -> None:
    """Until the EKF uses GPS (origin set), then GUIDED and armed."""
    assert loop.run_until(of_type("GPS_GLOBAL_ORIGIN"), 6.0) is not None
    assert command(loop, SET_MODE, 1, GUIDED, target_system=2).result == 0
    assert command(loop, ARM, 1, target_system=2).result == 0


def test_boat_heartbeat_boot_sequence_and_frame_class(loop: Loop) -> None:
    hb = loop.run_until(of_type("HEARTBEAT"), 1.0)
    assert (hb.type, hb.autopilot, hb.custom_mode, hb.system_status) == (11, 3, INITIALISING, 2)
    assert hb.get_srcSystem() == 2
    hb = loop.run_until(of_type("HEARTBEAT", custom_mode=MANUAL), 2.0)
    assert mavutil.mode_string_v10(hb) == "MANUAL" and hb.base_mode == 1 | 64 and hb.system_status == 4
    loop.client.mav.param_set_send(2, 1, b"FRAME_CLASS", 1, 2)
    assert loop.run_until(of_type("HEARTBEAT", type=10), 2.0) is not None  # a plain rover now


def test_gps_origin_gates_guided_and_external_origin_is_refused(loop: Loop) -> None:
    loop.collect(1.5)
    # disarmed, a mode needing a position is refused only by its own entry: LOITER needs a
    # location to stop at, GUIDED does not (Rover's Mode::enter checks the position when armed)
    assert command(loop, SET_MODE, 1, LOITER, target_system=2).result == 4
    assert "Flight mode change failed" in texts(loop.received)
    assert command(loop, SET_MODE, 1, GUIDED, target_system=2).result == 0
    assert command(loop, ARM, 1, target_system=2).result == 4  # not without a position
    loop.client.mav.set_gps_global_origin_send(2, 10, 10, 0)  # EKF3 configured for GPS refuses it
    origin = loop.run_until(of_type("GPS_GLOBAL_ORIGIN"), 6.0)
    assert "EKF3 IMU0 is using GPS" in texts(loop.received)
    start = SIM.to_geodetic(np.array([3.0, -4.0, 0.0]))
    assert origin.latitude == pytest.approx(start.lat_deg * 1e7, abs=2)
    assert origin.longitude == pytest.approx(start.lon_deg * 1e7, abs=2)
    assert command(loop, SET_MODE, 1, GUIDED, target_system=2).result == 0
    local = loop.run_until(of_type("LOCAL_POSITION_NED"), 1.0)
    assert abs(local.x) < 0.01 and abs(local.y) < 0.01  # the origin is where the boat got its fix
    gps = loop.run_until(of_type("GPS_RAW_INT"), 1.5)
    assert gps.fix_type == 3 and gps.time_usec > 1_700_000_000 * 10**6


def test_global_target_is_reached_and_reported(loop: Loop) -> None:
    _ready(loop)
    assert "Throttle armed" in texts(loop.received)
    goal = SIM.to_geodetic(np.array([20.0, 10.0, 0.0]))
    loop.client.mav.set_position_target_global_int_send(
        0, 2, 1, 6, 0x0DF8, int(goal.lat_deg * 1e7), int(goal.lon_deg * 1e7), 50.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    loop.collect(1.0)
    assert loop.vehicle.demand.kind is ControlKind.POSITION
    reached = loop.run_until(of_type("MISSION_ITEM_REACHED", seq=0), 30.0)
    assert reached is not None
    assert float(np.hypot(loop.vehicle.position[0] - 20.0, loop.vehicle.position[1] - 10.0)) <= 2.05
    target = loop.run_until(of_type("POSITION_TARGET_GLOBAL_INT"), 2.0)
    assert target.lat_int == pytest.approx(goal.lat_deg * 1e7, abs=5) and target.coordinate_frame == 0


def test_velocity_target_lapses_into_loiter_with_the_firmware_text(loop: Loop) -> None:
    _ready(loop)
    loop.client.mav.set_position_target_local_ned_send(0, 2, 1, 1, 0x0DC7, 0, 0, 0, 1.0, 0.0, 0.0, 0, 0, 0, 0, 0)
    loop.collect(1.0)
    assert loop.vehicle.demand.kind is ControlKind.VELOCITY
    msg = loop.run_until(lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("target not received"), 3.0)
    assert msg.text == "target not received last 3secs, stopping"
    loop.collect(0.1)
    assert loop.vehicle.demand.kind is ControlKind.HOLD_POSITION  # a boat loiters


def test_accel_mask_is_complained_about(loop: Loop) -> None:
    _ready(loop)
    loop.client.mav.set_position_target_local_ned_send(0, 2, 1, 1, 0x0038, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    loop.collect(0.2)
    assert "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask" in texts(loop.received)


def _upload(loop: Loop, points: list[tuple[float, float]]) -> int:
    mav = loop.client.mav
    mav.mission_count_send(2, 1, len(points) + 1, 0)
    for seq in range(len(points) + 1):
        req = loop.run_until(lambda m: m.get_type() == "MISSION_REQUEST_INT", 2.0)  # the firmware asks with MISSION_REQUEST (differences.toml)
        assert req is not None and req.seq == seq
        north, east = points[seq - 1] if seq else (0.0, 0.0)
        where = SIM.to_geodetic(np.array([north, east, 0.0]))
        mav.mission_item_int_send(
            2, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, int(where.lat_deg * 1e7), int(where.lon_deg * 1e7), 0.0, 0
        )
    ack = loop.run_until(of_type("MISSION_ACK"), 1.0)
    return ack.type


def test_mission_upload_download_and_auto(loop: Loop) -> None:
    assert loop.run_until(of_type("GPS_GLOBAL_ORIGIN"), 6.0) is not None
    assert command(loop, SET_MODE, 1, AUTO, target_system=2).result == 4
    assert texts(loop.received)[-2:] == ["No Mission. Can't set AUTO.", "Flight mode change failed"]
    assert _upload(loop, [(10.0, 0.0), (10.0, 10.0)]) == 0
    loop.client.mav.mission_request_list_send(2, 1, 0)
    assert loop.run_until(of_type("MISSION_COUNT"), 1.0).count == 3
    loop.client.mav.mission_request_int_send(2, 1, 2, 0)
    item = loop.run_until(of_type("MISSION_ITEM_INT", seq=2), 1.0)
    assert item.command == 16 and item.x != 0
    _ready_auto(loop)
    assert loop.run_until(of_type("MISSION_ITEM_REACHED", seq=1), 20.0) is not None
    assert loop.run_until(of_type("MISSION_ITEM_REACHED", seq=2), 20.0) is not None
    assert any(t.startswith("Reached waypoint #2 dist") for t in texts(loop.received))
    # a boat's MIS_DONE_BEHAVE defaults to 1: it loiters at the end (real ArduRover 4.7 reads 1)
    assert loop.run_until(of_type("HEARTBEAT", custom_mode=LOITER), 2.0) is not None


def _ready_auto(loop: Loop) -> None:
    assert loop.run_until(of_type("GPS_GLOBAL_ORIGIN"), 6.0, since=0) is not None
    loop.collect(0.5)
    assert command(loop, SET_MODE, 1, AUTO, target_system=2).result == 0
    assert command(loop, ARM, 1, target_system=2).result == 0


def test_mission_protocol_errors(loop: Loop) -> None:
    mav = loop.client.mav
    mav.mission_count_send(2, 1, 3, 0)
    assert loop.run_until(of_type("MISSION_REQUEST_INT", seq=0), 1.0) is not None
    mav.mission_item_int_send(2, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, 1, 1, 0.0, 0)  # out of order
    assert loop.run_until(of_type("MISSION_ACK"), 1.0).type == 13  # INVALID_SEQUENCE
    mav.mission_count_send(2, 1, 5, 1)  # a fence: not stored here
    assert loop.run_until(of_type("MISSION_ACK"), 1.0).type == 3
    mav.mission_count_send(2, 1, 10_000, 0)
    assert loop.run_until(of_type("MISSION_ACK"), 1.0).type == 4  # NO_SPACE


def test_gcs_failsafe_holds_the_boat(loop: Loop) -> None:
    loop.client.mav.param_set_send(2, 1, b"FS_GCS_ENABLE", 1, 2)
    stop = stream_heartbeats(loop)
    _ready(loop)
    loop.collect(2.0)
    stop()
    # FS_THR_ENABLE is on (the default): the radio check runs first and names the failsafe
    msg = loop.run_until(lambda m: m.get_type() == "STATUSTEXT" and m.text == "Radio Failsafe", 10.0)
    assert msg is not None
    assert loop.run_until(of_type("HEARTBEAT", custom_mode=HOLD), 1.5).system_status == 5
    stream_heartbeats(loop)
    assert loop.run_until(lambda m: m.get_type() == "STATUSTEXT" and m.text == "GCS Failsafe Cleared", 3.0)


def test_manual_control_drives_the_boat_from_the_gcs_only(loop: Loop) -> None:
    assert loop.run_until(of_type("GPS_GLOBAL_ORIGIN"), 6.0) is not None  # arming waits for home
    assert command(loop, ARM, 1, target_system=2).result == 0
    stranger = connect_client(loop.autopilot.channels[0].endpoint.client_url, source_system=42)
    stranger.mav.manual_control_send(2, 0, 0, 1000, 0, 0)
    loop.collect(0.2)
    assert loop.vehicle.demand.manual == (0.0, 0.0, 0.0, 0.0)
    loop.client.mav.manual_control_send(2, 0, 300, 500, 0, 0)
    loop.collect(0.2)
    assert loop.vehicle.demand.manual == pytest.approx((0.5, 0.0, 0.0, 0.3))
    loop.collect(3.5)  # RC_OVERRIDE_TIME: the override lapses
    assert loop.vehicle.demand.manual == (0.0, 0.0, 0.0, 0.0)
    stranger.close()
