"""ArduSub personality against a real pymavlink client over UDP, on a simulated clock."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mavlink_fakes import (
    ORIGIN, KinematicVehicle, Loop, ack_for, command, connect_client, of_type, stream_heartbeats,
    stream_manual_control, texts,
)  # fmt: skip
from pymavlink import mavutil

from sitl.interface import ControlKind, SimEvent
from sitl.mavlink import ArduSubAutopilot, AutopilotOptions, open_endpoint

pytestmark = pytest.mark.timeout(20)

GUIDED, MANUAL, ALT_HOLD, POSHOLD = 4, 19, 2, 16
ARM, SET_MODE = 400, 176
ORIGIN_LAT_E7, ORIGIN_LON_E7 = 470001000, 80002000


@pytest.fixture
def loop():
    endpoint = open_endpoint("udpin:127.0.0.1:0")
    vehicle = KinematicVehicle()
    autopilot = ArduSubAutopilot(vehicle, [endpoint], system_id=1, origin=ORIGIN, options=AutopilotOptions.fast(ekf_start_s=1.0))
    client = connect_client(endpoint.client_url)
    harness = Loop(vehicle, autopilot, client)
    yield harness
    client.close()
    autopilot.close()
    assert autopilot.handler_errors == 0


def _origin_and_guided(loop: Loop) -> None:
    loop.collect(1.5)
    loop.client.mav.set_gps_global_origin_send(1, ORIGIN_LAT_E7, ORIGIN_LON_E7, 0)
    assert loop.run_until(of_type("GPS_GLOBAL_ORIGIN"), 1.0) is not None
    assert command(loop, SET_MODE, 1, GUIDED).result == 0


def _armed_in_guided(loop: Loop) -> None:
    stream_manual_control(loop)
    _origin_and_guided(loop)
    assert command(loop, ARM, 1).result == 0
    assert loop.autopilot.armed


def test_heartbeat_is_an_ardusub_in_manual(loop: Loop) -> None:
    hb = loop.run_until(of_type("HEARTBEAT"), 2.0)
    assert (hb.type, hb.autopilot, hb.custom_mode, hb.base_mode, hb.mavlink_version) == (12, 3, 19, 81, 3)
    assert mavutil.mode_string_v10(hb) == "MANUAL"
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.system_status == 3
    later = [m for m in loop.collect(4.0) if m.get_type() == "HEARTBEAT"]
    assert 3 <= len(later) <= 5  # 1 Hz on the simulated clock
    assert later[-1].system_status == 5  # no pilot input since boot: CRITICAL, as ArduSub reports it
    assert "Lost manual control" in texts(loop.received)


def test_telemetry_of_a_submarine(loop: Loop) -> None:
    loop.vehicle.position[:] = [0.0, 0.0, 3.0]
    got = {m.get_type() for m in loop.collect(2.0)}
    for name in ("ATTITUDE", "GLOBAL_POSITION_INT", "RAW_IMU", "SCALED_IMU2", "SCALED_PRESSURE2", "VFR_HUD",
                 "SYS_STATUS", "BATTERY_STATUS", "EKF_STATUS_REPORT", "SYSTEM_TIME", "SIM_STATE", "SIMSTATE"):
        assert name in got, name
    assert "GPS_RAW_INT" not in got  # no GPS on the submerged vehicle
    assert "LOCAL_POSITION_NED" not in got  # no EKF origin yet
    depth = [m for m in loop.received if m.get_type() == "SCALED_PRESSURE2"][-1]
    assert depth.press_abs == pytest.approx((101325.0 + 9800.0 * 3.0) / 100.0, rel=1e-3)
    gpi = [m for m in loop.received if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    assert (gpi.lat, gpi.alt, gpi.relative_alt) == (0, 0, -3000)
    truth = [m for m in loop.received if m.get_type() == "SIM_STATE"][-1]
    assert truth.lat == pytest.approx(ORIGIN[0]) and truth.lon == pytest.approx(ORIGIN[1])


def test_guided_needs_an_origin_and_arming_without_one_fails(loop: Loop) -> None:
    stream_manual_control(loop)
    loop.collect(1.5)
    ack = command(loop, SET_MODE, 1, GUIDED)
    assert ack.result == 4 and (ack.target_system, ack.target_component) == (255, 190)
    assert "Mode change failed: GUIDED requires position" in texts(loop.received)
    ack = command(loop, ARM, 1)
    assert ack.result == 4
    # the firmware's 50-character buffer cuts the reason short
    assert "PreArm: No world position, check ORIGIN_* paramete" in texts(loop.received)
    assert loop.autopilot.armed  # ArduSub 4.5 arms the motors before this check and leaves them armed
    assert command(loop, ARM, 0).result == 0 and not loop.autopilot.armed
    loop.client.mav.set_gps_global_origin_send(1, ORIGIN_LAT_E7, ORIGIN_LON_E7, 2500)
    origin = loop.run_until(of_type("GPS_GLOBAL_ORIGIN"), 1.0)
    assert (origin.latitude, origin.longitude, origin.altitude) == (ORIGIN_LAT_E7, ORIGIN_LON_E7, 2500)
    loop.client.mav.set_gps_global_origin_send(1, 10, 10, 0)  # only once per boot
    loop.collect(0.5)
    assert loop.autopilot.ekf_origin.lat_deg == pytest.approx(ORIGIN_LAT_E7 * 1e-7)
    assert command(loop, SET_MODE, 1, GUIDED).result == 0
    hb = loop.run_until(of_type("HEARTBEAT", custom_mode=GUIDED), 1.0)
    assert mavutil.mode_string_v10(hb) == "GUIDED" and hb.base_mode & 8
    assert command(loop, ARM, 1).result == 0
    hb = loop.run_until(of_type("HEARTBEAT"), 1.5)
    assert hb.base_mode & 128 and hb.system_status == 4


def test_position_target_is_approached_not_jumped_to(loop: Loop) -> None:
    _armed_in_guided(loop)
    start = loop.vehicle.position.copy()
    loop.client.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DF8, 5.0, 3.0, 2.0, 0, 0, 0, 0, 0, 0, 0, 0)
    first = loop.collect(1.0)
    ekf_shift = loop.autopilot.ekf_origin
    assert ekf_shift is not None
    local = [m for m in first if m.get_type() == "LOCAL_POSITION_NED"]
    assert local, "LOCAL_POSITION_NED appears once the EKF has an origin"
    target_local = np.array([5.0, 3.0, 2.0])
    distance = lambda m: float(np.linalg.norm(np.array([m.x, m.y, m.z]) - target_local))  # noqa: E731
    assert distance(local[-1]) > 2.0  # it takes time
    reached = loop.run_until(lambda m: m.get_type() == "LOCAL_POSITION_NED" and distance(m) < 0.2, 30.0)
    assert reached is not None
    moved = float(np.linalg.norm(loop.vehicle.position - start))
    assert moved > 5.0
    pos_target = loop.run_until(of_type("POSITION_TARGET_GLOBAL_INT"), 1.0)
    assert pos_target is not None and pos_target.lat_int != 0


def test_targets_outside_guided_or_malformed_are_dropped(loop: Loop) -> None:
    stream_manual_control(loop)
    loop.collect(1.5)
    loop.client.mav.set_gps_global_origin_send(1, ORIGIN_LAT_E7, ORIGIN_LON_E7, 0)
    assert command(loop, ARM, 1).result == 0
    loop.client.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DF8, 5.0, 3.0, 2.0, 0, 0, 0, 0, 0, 0, 0, 0)
    loop.collect(0.3)
    assert loop.vehicle.demand.kind is ControlKind.MANUAL  # MANUAL ignores targets
    assert command(loop, SET_MODE, 1, GUIDED).result == 0
    for frame, mask in ((0, 0x0DF8), (1, 0x0038), (21, 0x0DF8)):  # wrong frame, accel not ignored, bogus frame
        loop.client.mav.set_position_target_local_ned_send(0, 1, 1, frame, mask, 5.0, 3.0, 2.0, 0, 0, 0, 0, 0, 0, 0, 0)
    loop.client.mav.set_position_target_local_ned_send(0, 7, 1, 1, 0x0DF8, 5.0, 3.0, 2.0, 0, 0, 0, 0, 0, 0, 0, 0)
    loop.collect(0.3)
    assert loop.vehicle.demand.kind is ControlKind.HOLD_POSITION  # GUIDED holds; nothing was accepted
    assert not [m for m in loop.received if m.get_type() == "COMMAND_ACK" and m.command == 84]


def test_velocity_target_lapses_after_three_seconds(loop: Loop) -> None:
    _armed_in_guided(loop)
    loop.client.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DC7, 0, 0, 0, 0.5, 0.0, 0.0, 0, 0, 0, 0, 0)
    loop.collect(2.0)
    assert loop.vehicle.demand.kind is ControlKind.VELOCITY
    assert loop.vehicle.velocity[0] == pytest.approx(0.5, abs=0.05)
    loop.collect(2.5)
    np.testing.assert_allclose(loop.vehicle.demand.target_velocity_ned, [0.0, 0.0, 0.0])
    assert abs(loop.vehicle.velocity[0]) < 0.05


def test_alt_hold_takes_a_depth_from_global_int(loop: Loop) -> None:
    stream_manual_control(loop)
    loop.collect(1.5)
    assert command(loop, SET_MODE, 1, ALT_HOLD).result == 0  # needs no position
    loop.client.mav.param_set_send(1, 1, b"ORIGIN_LAT", 47.0, 9)
    loop.client.mav.param_set_send(1, 1, b"ORIGIN_LON", 8.0, 9)
    assert command(loop, ARM, 1).result == 0  # the backup origin is applied at arming
    assert loop.autopilot.ekf_origin.lat_deg == pytest.approx(47.0)
    loop.client.mav.set_position_target_global_int_send(0, 1, 1, 5, 0x0DFB, 0, 0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0)
    loop.collect(0.2)
    assert loop.vehicle.demand.kind is ControlKind.DEPTH_HOLD and loop.vehicle.demand.depth_target_m == pytest.approx(4.0)
    loop.collect(8.0)
    assert loop.vehicle.position[2] == pytest.approx(4.0, abs=0.1)
    vfr = [m for m in loop.received if m.get_type() == "VFR_HUD"][-1]
    assert vfr.alt == pytest.approx(-4.0, abs=0.1)  # negative underwater


def test_arming_rules(loop: Loop) -> None:
    stream_manual_control(loop)
    ack = command(loop, ARM, 1)
    assert ack.result == 4 and "Arm: AHRS: EKF3 not started" in texts(loop.received)
    assert command(loop, ARM, 2).result == 3  # neither arm nor disarm: UNSUPPORTED
    assert command(loop, ARM, 0).result == 0  # already disarmed: ACCEPTED
    assert command(loop, ARM, 1, 2989).result == 4  # forced, yet the origin check still answers FAILED
    assert loop.autopilot.armed
    assert command(loop, ARM, 1).result == 0  # already armed: ACCEPTED
    assert command(loop, ARM, 0, 21196).result == 0 and not loop.autopilot.armed
    assert "Disarming motors" in texts(loop.received)
    assert command(loop, ARM, 1, target_system=9) is None  # another system's command: not ours


def test_mode_changes_by_message_and_command(loop: Loop) -> None:
    loop.collect(1.5)
    loop.client.mav.set_mode_send(1, 1, ALT_HOLD)
    got = loop.step()
    ack = next(m for m in got if ack_for(11)(m))
    assert ack.result == 0 and loop.autopilot.mode_name == "ALT_HOLD"
    assert any(of_type("HEARTBEAT", custom_mode=ALT_HOLD)(m) for m in got)  # sent at once, not at the next 1 Hz tick
    loop.client.set_mode("STABILIZE")  # pymavlink's own mode mapping
    assert loop.run_until(of_type("HEARTBEAT", custom_mode=0), 1.0) is not None
    assert command(loop, SET_MODE, 1, 55).result == 4 and "No such mode 55" in texts(loop.received)
    assert command(loop, SET_MODE, 0, MANUAL).result == 2  # no custom-mode flag: DENIED
    assert command(loop, SET_MODE, 1, 7).result == 4  # CIRCLE needs a position first
    assert command(loop, SET_MODE, 1, 3).result == 4  # AUTO too


def test_parameters_get_and_set(loop: Loop) -> None:
    mav = loop.client.mav
    mav.param_request_read_send(1, 1, b"SYSID_MYGCS", -1)
    value = loop.run_until(of_type("PARAM_VALUE", param_id="SYSID_MYGCS"), 1.0)
    assert value.param_value == 255.0 and value.param_index == 65535
    mav.param_set_send(1, 1, b"FS_PILOT_TIMEOUT", 1.5, 9)
    echo = loop.run_until(of_type("PARAM_VALUE", param_id="FS_PILOT_TIMEOUT"), 1.0)
    assert echo.param_value == 1.5
    mav.param_set_send(1, 1, b"FRAME_CONFIG", 2.7, 2)
    assert loop.run_until(of_type("PARAM_VALUE", param_id="FRAME_CONFIG"), 1.0).param_value == 2.0
    mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, 9)
    assert loop.run_until(of_type("PARAM_VALUE", param_id="NO_SUCH_PARAM"), 1.0) is None
    mav.param_request_list_send(1, 1)
    got = loop.collect(3.0)
    listed = [m for m in got if m.get_type() == "PARAM_VALUE" and m.param_index != 65535]
    count = listed[0].param_count
    assert sorted(m.param_index for m in listed) == list(range(count))
    assert any(t.startswith("ArduSub V4.") for t in texts(got)) and "Frame: VECTORED_6DOF" in texts(got)


def test_message_rates(loop: Loop) -> None:
    loop.collect(0.5)
    assert command(loop, 511, 30, 200_000).result == 0  # ATTITUDE at 5 Hz
    n = sum(m.get_type() == "ATTITUDE" for m in loop.collect(4.0))
    assert 18 <= n <= 22
    assert command(loop, 511, 30, -1).result == 0
    assert sum(m.get_type() == "ATTITUDE" for m in loop.collect(2.0)) == 0
    assert command(loop, 511, 30, 0).result == 0  # back to SR0_EXTRA1 = 10 Hz
    assert 18 <= sum(m.get_type() == "ATTITUDE" for m in loop.collect(2.0)) <= 22
    assert command(loop, 511, 9999, 100_000).result == 4
    assert command(loop, 510, 30).result == 0
    interval = loop.run_until(of_type("MESSAGE_INTERVAL", message_id=30), 0.5, since=loop.last_command_mark)
    assert interval is not None and interval.interval_us == 100_000
    assert command(loop, 512, 148).result == 0
    version = loop.run_until(of_type("AUTOPILOT_VERSION"), 0.5, since=loop.last_command_mark)
    assert version is not None and version.flight_sw_version >> 24 == 4
    assert command(loop, 512, 49).result == 0  # no origin yet: accepted, nothing to send
    assert command(loop, 512, 54321).result == 4
    loop.client.mav.request_data_stream_send(1, 1, 6, 1, 1)  # POSITION at 1 Hz
    loop.collect(0.5)
    assert loop.autopilot.params.get("SR0_POSITION") == 1.0
    assert 3 <= sum(m.get_type() == "GLOBAL_POSITION_INT" for m in loop.collect(4.0)) <= 5
    assert command(loop, 511, 85, 500_000).result == 0  # POSITION_TARGET_LOCAL_NED only on request
    assert loop.run_until(of_type("POSITION_TARGET_LOCAL_NED"), 1.0) is None  # nothing before an origin


def test_pilot_input_failsafe_disarms(loop: Loop) -> None:
    stop = stream_manual_control(loop)
    _origin_and_guided(loop)
    assert command(loop, ARM, 1).result == 0
    loop.collect(5.0)
    assert loop.autopilot.armed  # pilot input keeps coming
    stop()
    lost_at = loop.now_s
    assert loop.run_until(lambda m: m.get_type() == "STATUSTEXT" and m.text == "Lost manual control", 5.0)
    assert loop.now_s - lost_at == pytest.approx(3.0, abs=0.3)
    loop.collect(0.2)
    assert not loop.autopilot.armed and "Disarming motors" in texts(loop.received)


def test_arming_with_stale_pilot_input_disarms_soon(loop: Loop) -> None:
    loop.collect(4.0)  # the loss began while disarmed
    assert texts(loop.received).count("Lost manual control") == 1
    _origin_and_guided(loop)
    assert command(loop, ARM, 1).result == 0
    loop.collect(0.2)
    assert not loop.autopilot.armed
    assert texts(loop.received).count("Lost manual control") == 2


def test_pilot_input_failsafe_can_be_turned_off(loop: Loop) -> None:
    loop.client.mav.param_set_send(1, 1, b"FS_PILOT_INPUT", 0, 2)
    stream_heartbeats(loop)  # or the GCS failsafe disarms it
    _origin_and_guided(loop)
    assert command(loop, ARM, 1).result == 0
    loop.collect(6.0)
    assert loop.autopilot.armed


def test_gcs_failsafe_disarms_and_counts_only_the_gcs_sysid(loop: Loop) -> None:
    loop.client.mav.param_set_send(1, 1, b"FS_PILOT_INPUT", 0, 2)
    stop = stream_heartbeats(loop)
    _origin_and_guided(loop)
    assert command(loop, ARM, 1).result == 0
    loop.collect(6.0)
    assert loop.autopilot.armed
    stop()
    stranger = connect_client(loop.autopilot.channels[0].endpoint.client_url, source_system=200)
    loop.on_step.append(lambda now: stranger.mav.heartbeat_send(6, 8, 0, 0, 0) if int(now * 50) % 25 == 0 else None)
    lost_at = loop.now_s
    assert loop.step_until(lambda: not loop.autopilot.armed, 8.0)
    assert loop.now_s - lost_at == pytest.approx(5.0, abs=1.1)  # FS_GCS_TIMEOUT after the last heartbeat
    assert "Disarming motors" in texts(loop.received)
    assert loop.run_until(of_type("HEARTBEAT"), 1.5).system_status == 5
    # ArduSub repeats "MYGCS: <id>, heartbeat lost" every 30 s of uptime
    warning = loop.run_until(lambda m: m.get_type() == "STATUSTEXT" and "heartbeat lost" in m.text, 20.0)
    assert warning.text == "MYGCS: 255, heartbeat lost" and loop.now_s > 30.0
    stranger.close()


def test_timesync_system_time_and_events(loop: Loop) -> None:
    loop.collect(1.0)
    loop.client.mav.timesync_send(0, 123456789)
    reply = loop.run_until(of_type("TIMESYNC", ts1=123456789), 0.5)
    assert reply is not None and reply.tc1 == pytest.approx(loop.now_s * 1e9, rel=0.05)
    st = loop.run_until(of_type("SYSTEM_TIME"), 1.0)
    assert st.time_boot_ms == pytest.approx(loop.now_s * 1000.0, abs=50) and st.time_unix_usec == 0
    loop.autopilot.report_event(SimEvent(loop.now_s, "auv", "collision", "Collision: auv hit rock_1"))
    loop.autopilot.report_event(SimEvent(loop.now_s, "tether", "tether_taut", "Tether taut " + "x" * 60))
    got = loop.collect(0.1)
    status = [m for m in got if m.get_type() == "STATUSTEXT"]
    assert status[0].text == "Collision: auv hit rock_1" and status[0].severity == 2
    chunks = [m for m in status[1:] if m.id != 0]
    assert len(chunks) == 2 and "".join(m.text for m in chunks) == "Tether taut " + "x" * 60


def test_reboot_applies_a_new_system_id(loop: Loop) -> None:
    loop.client.mav.param_set_send(1, 1, b"SYSID_THISMAV", 7, 4)
    assert loop.run_until(of_type("PARAM_VALUE", param_id="SYSID_THISMAV"), 1.0).get_srcSystem() == 1
    assert command(loop, 246, 1).result == 0
    hb = loop.run_until(of_type("HEARTBEAT"), 2.0)
    assert hb.get_srcSystem() == 7 and loop.autopilot.system_id == 7
    assert command(loop, ARM, 1, 2989, target_system=7) is not None


def test_depth_and_altitude_conventions_with_an_origin(loop: Loop) -> None:
    stream_manual_control(loop)
    loop.collect(1.5)
    loop.client.mav.set_gps_global_origin_send(1, ORIGIN_LAT_E7, ORIGIN_LON_E7, 0)
    loop.collect(0.5)
    loop.vehicle.position[:] = [2.0, -1.0, 6.0]
    got = loop.collect(1.0)
    gpi = [m for m in got if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    lpn = [m for m in got if m.get_type() == "LOCAL_POSITION_NED"][-1]
    hud = [m for m in got if m.get_type() == "VFR_HUD"][-1]
    assert gpi.alt == pytest.approx(-6000, abs=5) and hud.alt == pytest.approx(-6.0, abs=0.01)
    assert lpn.z == pytest.approx(6.0, abs=0.01)
    # the EKF origin is 11 m north / 15 m east of the simulator origin: local x,y shift accordingly
    assert lpn.x == pytest.approx(2.0 - 11.1, abs=0.2) and lpn.y == pytest.approx(-1.0 - 15.2, abs=0.3)
    assert math.isclose(gpi.lat * 1e-7, 47.0 + 2.0 / 111_200, abs_tol=2e-6)
