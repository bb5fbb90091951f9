"""MAVLink2 signing as ArduPilot does it: SETUP_SIGNING, then unsigned commands are ignored."""

from __future__ import annotations

import hashlib

import pytest
from mavlink_fakes import ORIGIN, KinematicVehicle, Loop, command, connect_client, of_type

from sitl.mavlink import ArduSubAutopilot, AutopilotOptions, open_endpoint

pytestmark = pytest.mark.timeout(20)

REQUEST_MESSAGE = 512
KEY = hashlib.sha256(b"coralguide test passphrase").digest()


@pytest.fixture
def loop():
    endpoint = open_endpoint("udpin:127.0.0.1:0")
    autopilot = ArduSubAutopilot(KinematicVehicle(), [endpoint], system_id=1, origin=ORIGIN, options=AutopilotOptions.fast(ekf_start_s=1.0))
    client = connect_client(endpoint.client_url)
    harness = Loop(autopilot.vehicle, autopilot, client)
    harness.collect(0.5)
    yield harness
    client.close()
    autopilot.close()
    assert autopilot.handler_errors == 0


def _request_version(loop: Loop):
    return command(loop, REQUEST_MESSAGE, 148)  # AUTOPILOT_VERSION


def test_after_setup_signing_only_signed_commands_are_answered_and_replies_are_signed(loop: Loop) -> None:
    assert _request_version(loop).result == 0  # unsigned works before any key is set
    loop.client.mav.setup_signing_send(1, 1, list(KEY), 1_000_000)
    loop.collect(0.2)
    assert _request_version(loop) is None  # unsigned now dropped, as ArduPilot does

    loop.client.setup_signing(KEY, sign_outgoing=True, initial_timestamp=2_000_000)
    ack = _request_version(loop)
    assert ack is not None and ack.result == 0
    assert ack._signed, "replies must be signed once a key is set"
    hb = loop.run_until(of_type("HEARTBEAT"), 2.0)
    assert hb is not None and hb._signed


def test_an_all_zero_key_turns_signing_off(loop: Loop) -> None:
    loop.client.mav.setup_signing_send(1, 1, list(KEY), 1_000_000)
    loop.collect(0.2)
    loop.client.setup_signing(KEY, sign_outgoing=True, initial_timestamp=2_000_000)
    loop.client.mav.setup_signing_send(1, 1, [0] * 32, 0)
    loop.collect(0.2)
    loop.client.disable_signing()
    ack = _request_version(loop)
    assert ack is not None and ack.result == 0
    assert not ack._signed
