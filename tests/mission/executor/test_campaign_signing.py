"""MAVLink2 signing end to end: the executor sets the key up on both vehicles, signs everything
it sends and requires signed telemetry, while a rogue ground station on the ROV's own TCP port
sends unsigned and wrongly signed disarms and position targets and replays the executor's own
signed packets of earlier (old timestamps), and a stranger on the ROV's network hands the
executor unsigned telemetry. The mission goes on as if none of it happened."""

from __future__ import annotations

import hashlib
import socket
import time
from contextlib import contextmanager

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.support.campaign import SPEEDUP, STALL_TOLERANT, mean_abs_m, record
from tests.support.flight_harness import fly_on, planned, simulator, wait_for_state
from hardware.signing import SigningKey
from logs.reader import LogReader
from logs.topics import raw_topic

pytestmark = [pytest.mark.timeout(420), pytest.mark.flight, pytest.mark.wall_clock]
KEY = SigningKey.from_passphrase("coralguide campaign")
ROGUE_KEY = hashlib.sha256(b"a guess").digest()
ARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
TARGETS = ("SET_POSITION_TARGET_LOCAL_NED",)


def _packer(system: int, component: int, key: bytes | None = None, timestamp: int = 0) -> mavlink2.MAVLink:
    mav = mavlink2.MAVLink(None, system, component)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = key, True, timestamp
    return mav


def _attacks(mav: mavlink2.MAVLink) -> list[bytes]:
    """A disarm, a target far away in both frames, and signing switched off, packed by ``mav``."""
    msgs = [
        mavlink2.MAVLink_command_long_message(1, 1, ARM, 0, 0, 21196, 0, 0, 0, 0, 0),
        mavlink2.MAVLink_set_position_target_local_ned_message(0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, 0x0DF8, 9.0, 9.0, 9.0, 0, 0, 0, 0, 0, 0, 0, 0),
        mavlink2.MAVLink_set_position_target_global_int_message(0, 1, 1, mavlink2.MAV_FRAME_GLOBAL_INT, 0x0DF8, 565_500_900, 22_500_900, -9.0,
                                                               0, 0, 0, 0, 0, 0, 0, 0),
        mavlink2.MAVLink_setup_signing_message(1, 1, [0] * 32, 0),
    ]
    out = []
    for msg in msgs:
        out.append(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return out


def test_signing_end_to_end_against_a_rogue_station_and_replays(tmp_path):
    data = planned("open", "asv")
    sims: dict = {}
    seen: dict = {"sent": {"unsigned": 0, "wrong": 0, "replayed": 0, "to_executor": 0}}

    @contextmanager
    def vehicles():
        with simulator("open", speedup=SPEEDUP) as sim:
            sims["sim"] = sim
            yield {"asv": sim.endpoints.asv, "auv": sim.endpoints.auv}, lambda: sim.summary or {}

    def during(executor, proxies, snapshots):
        captured: list[tuple[float, bytes]] = []
        executor.adapters["auv"].link.add_tap(lambda d, raw, msg, ns: captured.append((ns, raw))
                                              if d == "tx" and msg is not None and msg.get_type() in TARGETS else None)
        assert wait_for_state(snapshots, "running", 150, after_plan_s=6.0)
        port = int(sims["sim"].endpoints.auv.rsplit(":", 1)[1])
        rogue = socket.create_connection(("127.0.0.1", port), timeout=5)  # another client of the ROV's own port
        stranger = _packer(1, 1)  # telemetry as if from the ROV, unsigned, handed to the executor
        try:
            old = [raw for _, raw in captured[:20]]  # the executor's own signed targets of the approach
            assert old and all(raw[2] & 0x01 for raw in old), "the executor signs its targets"
            for _ in range(10):
                for packet in _attacks(_packer(255, 190)):
                    rogue.sendall(packet)
                    seen["sent"]["unsigned"] += 1
                for packet in _attacks(_packer(255, 190, ROGUE_KEY, 2**47)):
                    rogue.sendall(packet)
                    seen["sent"]["wrong"] += 1
                for packet in old:
                    rogue.sendall(packet)
                    seen["sent"]["replayed"] += 1
                proxies["auv"].inject(mavlink2.MAVLink_heartbeat_message(12, 3, 0, 19, 4, 3).pack(stranger))  # "disarmed, MANUAL"
                proxies["auv"].inject(mavlink2.MAVLink_local_position_ned_message(10**7, 40.0, 40.0, 9.0, 0, 0, 0).pack(stranger))
                seen["sent"]["to_executor"] += 2
                time.sleep(0.2)
        finally:
            rogue.close()

    log = tmp_path / "signed.mcap"
    flight = fly_on(vehicles, data, proxied=("auv",), during=during, timeout_s=300, log_path=log, options=STALL_TOLERANT,
                    session={"signing_key": KEY})
    assert flight.result.completed, flight.result.reason
    running = [s for s in flight.snapshots if s.state.value == "running"]
    assert running and all(s.vehicles["auv"].armed for s in running), "the ROV stayed armed while the plan ran"
    assert not [t for t in flight.result.failsafes], flight.result.failsafes
    for vehicle in ("asv", "auv"):
        assert max(mean_abs_m(flight, vehicle)) <= 0.3, f"{vehicle} was pulled off its plan: {mean_abs_m(flight, vehicle)}"
    signing = flight.sim_summary["signing"]["auv"]
    sent = seen["sent"]
    assert signing["rejected"] >= sent["unsigned"] + sent["wrong"], (signing, sent)
    assert signing["bad"] >= sent["wrong"] + sent["replayed"], (signing, sent)
    assert signing["good"] > 0 and flight.sim_summary["signing"]["asv"]["good"] > 0, "both vehicles were given the key"
    executor_link = flight.executor.adapters["auv"].link
    assert executor_link.signing_counts["rejected"] >= sent["to_executor"], executor_link.signing_counts
    with LogReader(log) as reader:
        for vehicle in ("asv", "auv"):
            tx = [m.data for m in reader.messages([raw_topic(vehicle, "tx")])]
            assert tx and all(frame[0] == 0xFD and frame[2] & 0x01 for frame in tx), f"every frame sent to {vehicle} is signed"
    record("MAVLink2 signing", f"mission {flight.result.state.value}; ROV armed throughout; rogue on the ROV's port: "
           f"{sent['unsigned']} unsigned, {sent['wrong']} wrongly signed, {sent['replayed']} replayed -> the ROV rejected "
           f"{signing['rejected']} (bad signatures or replays {signing['bad']}); {sent['to_executor']} unsigned frames to the "
           f"executor -> rejected {executor_link.signing_counts['rejected']}; every frame sent signed; mean |dev| "
           + ", ".join(f"{v} {mean_abs_m(flight, v)} m" for v in ("asv", "auv")))
