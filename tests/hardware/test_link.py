"""The link against a scripted MAVLink peer on loopback UDP."""

import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fake_vehicle import FakeBehaviour, FakeVehicle
from hardware.commands import CommandClient
from hardware.link import LinkOptions, MavlinkLink
from hardware.params import ParamClient
from hardware.signing import SigningKey
from hardware.streams import StreamRequester

pytestmark = pytest.mark.timeout(60)


def wait_for(probe, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = probe()
        if value:
            return value
        time.sleep(0.01)
    return probe()


def test_vehicle_is_learnt_from_its_autopilot_not_a_companion():
    # mavlink2rest (component 194) shares the vehicle's system id and heartbeats first
    with FakeVehicle(FakeBehaviour(system_id=7, components=(194, 1))) as fake, MavlinkLink(fake.url) as link:
        assert wait_for(lambda: link.system_id == 7)
        assert wait_for(lambda: link.vehicle_type == mavlink2.MAV_TYPE_SUBMARINE)
        assert link.connected


def test_gcs_heartbeat_is_one_per_vehicle_second():
    # a simulator at 10x: the vehicle's GCS failsafe counts heartbeats per simulated second
    with FakeVehicle(FakeBehaviour(clock_rate=10.0, telemetry_hz=50.0)) as fake, MavlinkLink(fake.url) as link:
        assert wait_for(lambda: link.clock.known and link.clock.rate > 8.0, 5.0)
        before = len(fake.of_type("HEARTBEAT"))
        time.sleep(1.0)
        sent = len(fake.of_type("HEARTBEAT")) - before
        assert 7 <= sent <= 13, f"{sent} heartbeats in one wall second at 10x"
        hb = fake.of_type("HEARTBEAT")[-1]
        assert hb.get_srcSystem() == 255 and hb.type == mavlink2.MAV_TYPE_GCS


def test_subscription_queue_is_bounded_and_counts_drops():
    with FakeVehicle(FakeBehaviour(telemetry_hz=200.0)) as fake, MavlinkLink(fake.url) as link:
        sub = link.subscribe("ATTITUDE", maxlen=5)
        assert wait_for(lambda: sub.dropped > 10, 5.0)
        assert len([sub.get(0.0) for _ in range(5)]) == 5
        assert link.stats_snapshot().dropped_by_subscribers >= sub.dropped > 0


def test_commands_match_interleaved_acks_by_command_id():
    def answer(msg):
        if msg.command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            # answer this one later, together with the next, in the opposite order
            answer.held.append(msg.command)
            return []
        acks = [(msg.command, mavlink2.MAV_RESULT_DENIED)]
        acks += [(c, mavlink2.MAV_RESULT_ACCEPTED) for c in answer.held]
        answer.held.clear()
        return acks
    answer.held = []
    with FakeVehicle(FakeBehaviour(on_command=answer)) as fake, MavlinkLink(fake.url) as link:
        commands = CommandClient(link, default_timeout_s=2.0, default_retries=0)
        assert wait_for(lambda: link.system_id)
        first = commands.send(mavlink2.MAV_CMD_REQUEST_MESSAGE, 49)
        second = commands.run(mavlink2.MAV_CMD_DO_SET_MODE, 1, 4)
        assert second.result == mavlink2.MAV_RESULT_DENIED and second.result_name == "DENIED"
        assert first.wait().accepted


def test_unanswered_command_is_retried_then_times_out():
    with FakeVehicle(FakeBehaviour(on_command=lambda msg: [])) as fake, MavlinkLink(fake.url) as link:
        commands = CommandClient(link, default_timeout_s=0.2, default_retries=2)
        assert wait_for(lambda: link.system_id)
        outcome = commands.run(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert outcome.timed_out and outcome.attempts == 3
        sent = [m for m in fake.of_type("COMMAND_LONG") if m.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM]
        assert [m.confirmation for m in sent] == [0, 1, 2]


def test_parameters_read_together_missing_ones_are_none_and_set_is_confirmed():
    with FakeVehicle(FakeBehaviour(params={"MAV_GCS_SYSID": 255.0, "FS_GCS_ENABLE": 2.0})) as fake, MavlinkLink(fake.url) as link:
        params = ParamClient(link, timeout_s=0.3, retries=1)
        assert wait_for(lambda: link.system_id)
        values = params.read_many(["MAV_GCS_SYSID", "SYSID_MYGCS", "FS_GCS_ENABLE"])
        assert values["MAV_GCS_SYSID"].value == 255.0 and values["SYSID_MYGCS"] is None
        assert params.read_first(["SYSID_MYGCS", "MAV_GCS_SYSID"]).name == "MAV_GCS_SYSID"
        assert params.set("FS_GCS_ENABLE", 3.0)
        assert fake.behaviour.params["FS_GCS_ENABLE"] == 3.0
        assert not params.set("NO_SUCH_PARAM", 1.0)


def test_streams_fall_back_to_request_data_stream_and_are_asked_again_after_a_reboot():
    unsupported = lambda msg: [(msg.command, mavlink2.MAV_RESULT_UNSUPPORTED)]
    with FakeVehicle(FakeBehaviour(on_command=unsupported)) as fake, MavlinkLink(fake.url) as link:
        streams = StreamRequester(link, CommandClient(link), {mavlink2.MAVLINK_MSG_ID_ATTITUDE: 10.0})
        assert wait_for(lambda: link.system_id)
        streams.request()
        assert wait_for(lambda: fake.of_type("REQUEST_DATA_STREAM"))
        assert fake.of_type("REQUEST_DATA_STREAM")[0].req_message_rate == 10
        asked = len(fake.of_type("COMMAND_LONG"))
        assert wait_for(lambda: fake.time_boot_ms() > 2000, 5.0)  # a clock going back more than a second
        fake.reboot()
        assert wait_for(lambda: link.clock.reboots == 1)
        assert wait_for(lambda: len(fake.of_type("COMMAND_LONG")) > asked), "intervals not asked again after the reboot"


def test_silence_is_detected_and_recovery_reported():
    events = []
    with FakeVehicle(FakeBehaviour(telemetry_hz=50.0)) as fake, MavlinkLink(fake.url, options=LinkOptions(silence_timeout_s=0.5)) as link:
        link.on_event(lambda e: events.append(e.kind))
        assert wait_for(lambda: link.connected)
        fake.silent = True
        assert wait_for(lambda: not link.connected, 3.0)
        assert "lost" in events
        fake.silent = False
        assert wait_for(lambda: link.connected, 3.0)
        assert "restored" in events


def test_silence_counts_what_the_reader_has_looked_at_until_the_reader_is_stuck():
    """This process stalled (a busy host, a long garbage collection): what the vehicle sent
    meanwhile waits unread in the socket, so it is not silence; a reader stuck past
    ``reader_stuck_s`` is, and the vehicle is heard again once it reads."""
    blocked, release = threading.Event(), threading.Event()

    def stall_the_reader_once(_msg, _wall_s):
        if not blocked.is_set():
            blocked.set()
            release.wait(5.0)

    options = LinkOptions(reader_behind_s=0.1, reader_stuck_s=1.0)
    events = []
    with FakeVehicle(FakeBehaviour(telemetry_hz=50.0)) as fake, MavlinkLink(fake.url, options=options) as link:
        link.on_event(events.append)
        assert wait_for(lambda: link.connected)
        link.subscribe("ATTITUDE", callback=stall_the_reader_once, maxlen=0)
        assert blocked.wait(3.0)
        time.sleep(0.6)
        behind = link.silence_wall_s()
        time.sleep(0.8)
        stuck = link.silence_wall_s()
        release.set()
        assert wait_for(lambda: link.silence_wall_s() < 0.1, 3.0)
    assert behind < 0.1, f"{behind:.2f} s of silence while the vehicle kept sending to a stalled reader"
    assert stuck > 1.0, f"a reader stuck 1.4 s reported only {stuck:.2f} s of silence"
    stalls = [e.text for e in events if e.kind == "stalled"]
    assert len(stalls) == 1 and "stalled 1." in stalls[0], stalls


def test_garbage_and_a_second_autopilot_are_counted_not_fatal():
    events = []
    with FakeVehicle() as fake, MavlinkLink(fake.url) as link:
        link.on_event(lambda e: events.append(e))
        assert wait_for(lambda: link.system_id == 1)
        fake.send_raw(b"\xfd\x09garbage-bytes\xfe\x01\x02" * 20)
        other = mavlink2.MAVLink(None, 1, 1)  # another vehicle claiming a different id on the same link
        other.srcSystem = 9
        fake.send_raw(mavlink2.MAVLink_heartbeat_message(12, 3, 81, 19, 3, 3).pack(other))
        assert wait_for(lambda: 9 in link.foreign_autopilots)
        assert any(e.kind == "foreign_autopilot" for e in events)
        assert wait_for(lambda: link.stats_snapshot().bad_frames > 0)
        assert link.system_id == 1 and link.connected


def test_signed_link_refuses_unsigned_frames_but_accepts_signed_ones():
    key = SigningKey.from_passphrase("tether")
    with FakeVehicle() as fake, MavlinkLink(fake.url) as link:
        assert wait_for(lambda: link.system_id == 1)
        link.enable_signing(key)
        sub = link.subscribe("ATTITUDE", maxlen=100)
        time.sleep(0.3)
        while sub.get(0.0):
            pass
        assert sub.get(0.3) is None, "unsigned telemetry got through a link that requires signing"
        assert link.signing_counts["rejected"] > 0
        signer = fake.mav(1)
        signer.signing.secret_key = key.secret
        signer.signing.sign_outgoing = True
        signer.signing.timestamp = link._tx.signing.timestamp
        assert wait_for(lambda: sub.get(0.1) is not None, 3.0)
        count = len(fake.of_type("HEARTBEAT"))
        assert wait_for(lambda: len(fake.of_type("HEARTBEAT")) > count, 3.0)
        sent = fake.of_type("HEARTBEAT")[-1]
        assert sent.get_msgbuf()[2] & mavlink2.MAVLINK_IFLAG_SIGNED, "the link must sign what it sends"


class _SteppedClock:
    """A vehicle-clock estimate the test sets: VehicleClock's fit can run ahead of the vehicle
    (a simulator whose pace drops on a loaded machine) and is then corrected, stepping back."""

    known, rate, reboots, last_vehicle_s = True, 10.0, 0, None

    def __init__(self) -> None:
        self.value = 100.0

    def now_s(self, wall_s=None):
        return self.value

    def observe(self, vehicle_s, wall_s=None):
        return False


def test_a_periodic_message_does_not_wait_out_an_estimate_that_stepped_back():
    # nothing on the other side: the link only keeps its schedule
    with MavlinkLink("udpin:127.0.0.1:0") as link:
        clock = link.clock = _SteppedClock()
        fired = []
        link.add_periodic("probe", 0.25, lambda: fired.append(clock.value))
        assert wait_for(lambda: fired)
        clock.value = 104.0  # the estimate runs 4 s ahead of the vehicle ...
        assert wait_for(lambda: fired[-1] == 104.0)
        clock.value = 100.5  # ... and is corrected: pilot input is due now, not at 104.25
        assert wait_for(lambda: fired[-1] == 100.5, 2.0), "waited for the vehicle to reach the overshoot"
