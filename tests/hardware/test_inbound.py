"""What a link lets through: the inbound screen, the signature check's order, and commands on a lossy link."""

from __future__ import annotations

import math
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.commands import attempts_for_loss
from hardware.frames import GeoPoint
from hardware.inbound import InboundScreen
from hardware.mavlink_parser import new_parser
from hardware.signing import SigningKey
from tests.support.memory_link import MAV_TYPES, VehicleVoice, memory_vehicles

ORIGIN = GeoPoint(56.55, 2.25, 0.0)


@pytest.fixture
def vehicles():
    v = memory_vehicles(ORIGIN, start=False)
    yield v
    v.close()


def test_the_screen_drops_what_cannot_be_true_and_counts_it(vehicles):
    rov = vehicles.adapters["auv"]
    voice = vehicles.voices["auv"]
    rov.link.feed(voice.local_position((1.0, 2.0, 3.0)))
    assert rov.state().local_position_ned.tolist() == [1.0, 2.0, 3.0]
    rov.link.feed(voice.local_position((math.nan, 0.0, 0.0)))
    rov.link.feed(voice.local_position((2e5, 0.0, 0.0)))
    rov.link.feed(voice.pack(mavlink2.MAVLink_attitude_message(voice.boot_ms, 0.0, 0.0, 9.0, 0, 0, 0)))
    rov.link.feed(voice.pack(mavlink2.MAVLink_gps_global_origin_message(95 * 10**7, 0, 0)))
    assert rov.state().local_position_ned.tolist() == [1.0, 2.0, 3.0], "nothing impossible reached the state"
    assert rov.state().yaw_rad is None and rov.state().ekf_origin is None
    header = struct.pack("<BBBBBBB", 0xFD, 3, 0, 0, 7, 1, 1) + (4_000_000).to_bytes(3, "little")
    rov.link.feed(header + b"abc" + b"\x00\x00")
    counts = rov.link.stats_snapshot().screened
    assert counts == {"non_finite": 1, "implausible": 3, "unknown": 1}


def test_nan_where_mavlink_means_unknown_passes_and_home_is_learnt(vehicles):
    """Real ArduPilot 4.7 sends HOME_POSITION with its quaternion (and, before an EKF origin, its
    local x, y, z) NaN: the home is still learnt; a NaN latitude-carrying field elsewhere is not."""
    boat = vehicles.adapters["asv"]
    voice = vehicles.voices["asv"]
    nan = math.nan
    home = mavlink2.MAVLink_home_position_message(565500000, 22500000, 1000, nan, nan, nan, [nan] * 4, nan, nan, nan, 0)
    boat.link.feed(voice.pack(home))
    assert boat.state().home is not None and boat.state().home.lat_deg == pytest.approx(56.55)
    boat.link.feed(voice.pack(mavlink2.MAVLink_attitude_message(voice.boot_ms, nan, 0.0, 1.0, 0, 0, 0)))
    assert boat.link.stats_snapshot().screened == {"non_finite": 1}


def test_a_second_vehicle_claiming_the_id_is_dropped_and_reported(vehicles):
    boat = vehicles.adapters["asv"]
    events = []
    boat.link.on_event(lambda ev: events.append(ev))
    impostor = VehicleVoice(2)
    boat.link.feed(impostor.heartbeat(MAV_TYPES["auv"], armed=False, mode=19))  # a submarine with the boat's id
    assert boat.state().mav_type == MAV_TYPES["asv"] and boat.state().armed, "the boat's state is the boat's"
    assert boat.link.screen.counts["conflict"] == 1
    line = boat.link.screen.due_report("asv", 100.0)
    assert line is not None and "conflict 1" in line
    assert boat.link.screen.due_report("asv", 101.0) is None, "nothing new, and not within the period"


def test_a_clock_jumping_back_and_forth_is_noticed_as_two_senders():
    screen = InboundScreen()
    genuine, impostor = VehicleVoice(1, boot_ms=100_000), VehicleVoice(1, boot_ms=5_000)
    parser = new_parser(255, 190)
    for i in range(8):
        voice = genuine if i % 2 == 0 else impostor
        msg = parser.decode(bytearray(voice.local_position((0, 0, 0))))
        screen.check(msg, msg.get_type(), 1, wall_s=float(i))
    assert screen.clock_conflicts >= 1
    assert "signing" in screen.due_report("auv", 10.0)


def test_a_forged_packet_with_a_late_timestamp_does_not_lock_out_the_vehicle():
    key = SigningKey.from_passphrase("test")
    vehicle = mavlink2.MAVLink(None, 1, 1)
    vehicle.signing.secret_key, vehicle.signing.sign_outgoing, vehicle.signing.timestamp = key.secret, True, 1_000_000
    ground = new_parser(255, 190)
    ground.signing.secret_key, ground.signing.timestamp = key.secret, 1_000_000
    first = mavlink2.MAVLink_heartbeat_message(12, 3, 0, 0, 4, 3).pack(vehicle)
    forged = bytearray(mavlink2.MAVLink_heartbeat_message(12, 3, 0, 0, 4, 3).pack(vehicle))
    forged[-12:-6] = struct.pack("<IH", 0xFFFFFFFF, 0xFFFF)
    later = mavlink2.MAVLink_heartbeat_message(12, 3, 0, 0, 4, 3).pack(vehicle)
    kinds = [m.get_type() for data in (first, bytes(forged), later, first) for m in ground.parse_buffer(data) or []]
    assert kinds == ["HEARTBEAT", "BAD_DATA", "HEARTBEAT", "BAD_DATA"], "forged refused, genuine let in, replay refused"
    stock = mavlink2.MAVLink(None, 255, 190)  # pymavlink's own order, for contrast
    stock.robust_parsing = True
    stock.signing.secret_key, stock.signing.timestamp = key.secret, 1_000_000
    kinds = [m.get_type() for data in (first, bytes(forged), later) for m in stock.parse_buffer(data) or []]
    assert kinds == ["HEARTBEAT", "BAD_DATA", "BAD_DATA"], "pymavlink alone is locked out by one forged packet"


@pytest.mark.parametrize("loss, attempts", [(0.0, 1), (0.01, 3), (0.05, 5), (0.2, 8), (0.5, 8)])
def test_a_command_is_tried_as_often_as_the_loss_needs(loss, attempts):
    assert attempts_for_loss(loss) == attempts


def test_commands_on_a_lossy_link_get_more_tries(vehicles):
    rov = vehicles.adapters["auv"]
    voice = vehicles.voices["auv"]
    for i in range(100):  # a fifth of the vehicle's packets never arrive
        if i % 5:
            rov.link.feed(voice.local_position((0, 0, 0)))
        else:
            voice.mav.seq = (voice.mav.seq + 1) % 256
    pending = rov.commands.send(mavlink2.MAV_CMD_DO_SET_MODE, 1, 4, retries=1)
    assert pending.retries == attempts_for_loss(0.2) - 1


def test_a_clock_jumping_back_and_forth_does_not_turn_into_a_flood_of_stream_requests():
    import time

    v = memory_vehicles(ORIGIN)
    try:
        rov = v.adapters["auv"]
        genuine, impostor = VehicleVoice(1, boot_ms=500_000), VehicleVoice(1, boot_ms=5_000)
        before = rov.streams.rounds
        for i in range(40):  # each jump back is a "reboot" of the ROV, as the link sees it
            rov.link.feed((genuine if i % 2 == 0 else impostor).local_position((0, 0, 0)))
        assert rov.link.clock.reboots >= 19
        assert rov.streams.rounds - before <= 1, "one round at once, the rest deferred"
        time.sleep(1.5)
        assert rov.streams.rounds - before == 2, "the deferred round went out a second later"
    finally:
        v.close()
