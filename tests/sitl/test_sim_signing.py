"""MAVLink2 signing on the simulated vehicles against a rogue ground station on the same TCP port:
unsigned, wrongly signed and replayed packets are ignored, and a forged packet with a late
timestamp cannot lock the genuine ground station out (pymavlink's parser alone would)."""

from __future__ import annotations

import hashlib
import struct

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from stepped_sim import SYSIDS, SteppedSim

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight]

KEY = hashlib.sha256(b"coralguide signing test").digest()
OTHER_KEY = hashlib.sha256(b"not the key").digest()
ARM = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SUB_GUIDED = 4


def _signed(mav: mavlink2.MAVLink, msg: mavlink2.MAVLink_message) -> bytes:
    packet = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return packet


def _disarm(force: bool = True) -> mavlink2.MAVLink_command_long_message:
    return mavlink2.MAVLink_command_long_message(SYSIDS["auv"], 1, ARM, 0, 0, 21196 if force else 0, 0, 0, 0, 0, 0)


class _Station:
    """A ground station signing with ``key`` over ``conn``'s socket (pymavlink's MAVLink2 encoder)."""

    def __init__(self, conn, key: bytes, timestamp: int) -> None:
        self.conn = conn
        self.mav = mavlink2.MAVLink(None, 255, 190)
        self.mav.signing.secret_key, self.mav.signing.sign_outgoing, self.mav.signing.timestamp = key, True, timestamp

    def packet(self, msg: mavlink2.MAVLink_message) -> bytes:
        return _signed(self.mav, msg)

    def send(self, msg: mavlink2.MAVLink_message) -> bytes:
        packet = self.packet(msg)
        self.conn.write(packet)
        return packet

    def command(self, sim: SteppedSim, cmd: int, *params: float):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink2.MAVLink_command_long_message(SYSIDS["auv"], 1, cmd, 0, *p))
        return sim.run_until("auv", lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, 2.0)


@pytest.fixture
def signed_sim():
    params = {"auv": {"FS_PILOT_INPUT": 0, "FS_GCS_ENABLE": 0}}  # the test's station sends no heartbeats once signing is on
    with SteppedSim("open", fast_boot=True, tcp=True, params=params) as sim:
        sim.ready("auv", SUB_GUIDED)
        conn = sim.client["auv"]
        conn.write(_signed(mavlink2.MAVLink(None, 255, 190), mavlink2.MAVLink_setup_signing_message(SYSIDS["auv"], 1, list(KEY), 1_000_000_000)))
        sim.run(0.2)
        gcs = _Station(conn, KEY, 1_000_000_100)
        port = sim.runner.endpoints["auv"][0].port
        rogue = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, source_component=190, autoreconnect=False)
        sim.run(0.5)
        assert len(sim.runner.endpoints["auv"][0].peers()) == 2, "the rogue is a second client of the same port"
        try:
            yield sim, gcs, rogue
        finally:
            rogue.close()


def _armed(sim: SteppedSim) -> bool:
    sim.run(1.2)  # a HEARTBEAT a second
    return sim.heartbeat_mode("auv")[1]


def test_unsigned_and_wrongly_signed_disarms_and_targets_from_a_rogue_are_ignored(signed_sim):
    sim, gcs, rogue = signed_sim
    before = sim.runner.signing_stats()["auv"]
    unsigned = mavlink2.MAVLink(None, 255, 190)  # claiming to be the station's system 255
    rogue.write(_signed(unsigned, _disarm()))
    rogue.write(_signed(unsigned, mavlink2.MAVLink_set_position_target_local_ned_message(
        0, SYSIDS["auv"], 1, 1, 0x0DF8, 9.0, 9.0, 9.0, 0, 0, 0, 0, 0, 0, 0, 0)))
    rogue.write(_signed(unsigned, mavlink2.MAVLink_set_position_target_global_int_message(
        0, SYSIDS["auv"], 1, 6, 0x0DF8, 0, 0, -9.0, 0, 0, 0, 0, 0, 0, 0, 0)))
    rogue.write(_signed(unsigned, mavlink2.MAVLink_setup_signing_message(SYSIDS["auv"], 1, [0] * 32, 0)))  # switch signing off?
    rogue.write(_Station(rogue, OTHER_KEY, 2_000_000_000).packet(_disarm()))
    assert _armed(sim), "nothing the rogue sent disarmed the ROV"
    target = sim.runner.autopilots["auv"]
    assert target.mode_name == "GUIDED"
    after = sim.runner.signing_stats()["auv"]
    assert after["rejected"] - before["rejected"] >= 5 and after["bad"] - before["bad"] >= 1
    assert sim.runner.autopilots["auv"].signing_counts["good"] == after["good"]
    # the genuine station is still obeyed, signed
    ack = gcs.command(sim, ARM, 0, 21196)
    assert ack is not None and ack.result == 0 and not _armed(sim)


def test_a_replayed_signed_disarm_is_rejected_on_another_connection(signed_sim):
    sim, gcs, rogue = signed_sim
    captured = gcs.send(_disarm())  # the station disarms, a sniffer keeps the packet
    assert not _armed(sim)
    ack = gcs.command(sim, ARM, 1)
    assert ack is not None and ack.result == 0 and _armed(sim), "armed again by the station (a newer timestamp)"
    rogue.write(captured)  # replayed later, on the rogue's own TCP connection
    assert _armed(sim), "a replayed disarm (old timestamp) must not act"
    assert sim.runner.signing_stats()["auv"]["bad"] >= 1


def test_a_forged_packet_with_a_late_timestamp_does_not_lock_the_station_out(signed_sim):
    sim, gcs, rogue = signed_sim
    forged = bytearray(gcs.packet(_disarm()))  # the station's stream (link 0, 255, 190) ...
    forged[-12:-6] = struct.pack("<IH", 0xFFFFFFFF, 0xFFFF)  # ... with the last timestamp there is; signature now wrong
    rogue.write(bytes(forged))
    sim.run(0.3)
    assert _armed(sim)
    ack = gcs.command(sim, ARM, 0, 21196)
    assert ack is not None and ack.result == 0, "the genuine station's next command is accepted"
    assert not _armed(sim)
