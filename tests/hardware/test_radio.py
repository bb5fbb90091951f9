"""One radio for the pair (hardware.radio): one TCP connection on 127.0.0.1 carrying several scripted
autopilots, as a boat's router serves them; the vehicles found by MAV_TYPE or named by system id,
each link seeing only its own vehicle, both links' frames on the one socket, the set-ups that
cannot work (one id claimed twice, a third autopilot) said with the fix, and the radio's loss."""

from __future__ import annotations

import socket
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.link import LinkOptions
from hardware.radio import RadioOptions, SharedRadio, radio_of
from hardware.signing import SigningKey, signing_timestamp

BOAT, SUB, ROVER = mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_TYPE_GROUND_ROVER


class FakeRouter:
    """A TCP server on 127.0.0.1 that, for one client, merges the HEARTBEAT and ATTITUDE of every
    scripted autopilot ``(system id, MAV_TYPE)``; what the client sends is kept in ``received``."""

    def __init__(self, autopilots: list[tuple[int, int]], *, key: SigningKey | None = None) -> None:
        self.autopilots = autopilots
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._server.bind(("127.0.0.1", 0))
        self._server.listen(1)
        self._server.settimeout(0.05)
        self.port = self._server.getsockname()[1]
        self.url = f"tcp:127.0.0.1:{self.port}"
        self.received: list[mavlink2.MAVLink_message] = []
        self._mavs = {}
        for sysid, _ in autopilots:
            mav = mavlink2.MAVLink(None, sysid, 1)
            if key is not None:
                mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = key.secret, True, 0
                mav.signing.timestamp = signing_timestamp(time.time())
            self._mavs[sysid] = mav
        self._parser = mavlink2.MAVLink(None, 0, 0)
        self._parser.robust_parsing = True
        self._stop = threading.Event()
        self._client: socket.socket | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _frames(self, t0: float) -> bytes:
        out = b""
        boot_ms = int((time.monotonic() - t0) * 1000)
        for sysid, mav_type in self.autopilots:
            mav = self._mavs[sysid]
            out += mav.heartbeat_encode(mav_type, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, mavlink2.MAV_STATE_STANDBY).pack(mav)
            out += mav.attitude_encode(boot_ms, 0.0, 0.0, 0.1 * sysid, 0.0, 0.0, 0.0).pack(mav)
        return out

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.is_set():
            if self._client is None:
                try:
                    self._client, _ = self._server.accept()
                    self._client.settimeout(0.05)
                except OSError:
                    continue
            try:
                self._client.sendall(self._frames(t0))
                data = self._client.recv(65536)
                self.received.extend(m for m in (self._parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")
            except socket.timeout:
                pass
            except OSError:
                self._client = None

    def drop_client(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.drop_client()
        self._server.close()


def _until(predicate, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def _open(router: FakeRouter, options: RadioOptions = RadioOptions()):
    radio = SharedRadio(router.url, options)
    links = {v: radio.link(v, LinkOptions()) for v in ("asv", "auv")}
    radio.start()
    for link in links.values():
        link.start()
    return radio, links


def _close(radio, links) -> None:
    for link in links.values():
        link.close()
    radio.close()


def test_each_vehicle_found_by_its_type_and_sees_only_its_own_messages():
    router = FakeRouter([(7, BOAT), (3, SUB)])
    radio, links = _open(router)
    try:
        assert _until(lambda: links["asv"].system_id == 7 and links["auv"].system_id == 3)
        assert radio_of(links.values()) is radio
        yaws = {v: [] for v in links}
        for v, link in links.items():
            link.subscribe("ATTITUDE", callback=lambda msg, _w, v=v: yaws[v].append((msg.get_srcSystem(), round(msg.yaw, 2))), maxlen=0)
        assert _until(lambda: len(yaws["asv"]) > 5 and len(yaws["auv"]) > 5)
        assert {s for s, _ in yaws["asv"]} == {7} and {s for s, _ in yaws["auv"]} == {3}
        assert not links["asv"].foreign_autopilots and not links["auv"].foreign_autopilots
        # both links' frames go out on the one socket, each to its own vehicle
        for v, target in (("asv", 7), ("auv", 3)):
            assert links[v].send(mavlink2.MAVLink_command_long_message(target, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, 33, 0, 0, 0, 0, 0, 0))
        assert _until(lambda: {m.target_system for m in router.received if m.get_type() == "COMMAND_LONG"} == {3, 7})
        assert _until(lambda: {m.get_type() for m in router.received} >= {"HEARTBEAT", "COMMAND_LONG"})
        snap = radio.snapshot()
        assert snap.connected and radio.problems() == []
        assert snap.share_rx["asv"] > 0.3 and snap.share_rx["auv"] > 0.3
        assert snap.share_tx["asv"] > 0 and snap.share_tx["auv"] > 0
        assert snap.bytes_received >= links["asv"].stats.bytes_received + links["auv"].stats.bytes_received
        assert "loss" in snap.describe()
    finally:
        _close(radio, links)
        router.close()


def test_system_ids_given_pick_the_vehicles_and_an_unnamed_autopilot_is_a_problem():
    router = FakeRouter([(2, ROVER), (4, BOAT), (1, SUB)])
    radio, links = _open(router, RadioOptions(system_ids={"asv": 4}))
    try:
        assert _until(lambda: links["asv"].system_id == 4 and links["auv"].system_id == 1)
        assert _until(lambda: len(radio.autopilots) == 3)
        problems = radio.problems()
        assert len(problems) == 1 and "a third autopilot, system 2 (GROUND_ROVER)" in problems[0], problems
        assert "switch it off" in problems[0]
    finally:
        _close(radio, links)
        router.close()


def test_two_vehicles_claiming_one_id_is_a_problem_naming_it():
    router = FakeRouter([(1, SUB), (1, BOAT)])
    radio, links = _open(router)
    try:
        assert _until(lambda: any("two vehicles claim system id 1" in p for p in radio.problems()))
        assert "MAV_SYSID" in radio.problems()[0]
    finally:
        _close(radio, links)
        router.close()


def test_the_same_id_given_for_both_vehicles_is_refused():
    with pytest.raises(ValueError, match="two system ids"):
        RadioOptions(system_ids={"asv": 5, "auv": 5})


def test_signed_vehicles_over_one_radio_each_judged_by_its_own_link():
    key = SigningKey.from_passphrase("one radio")
    router = FakeRouter([(2, BOAT), (1, SUB)], key=key)
    radio, links = _open(router)
    try:
        assert _until(lambda: links["asv"].system_id == 2 and links["auv"].system_id == 1)
        for link in links.values():
            link.enable_signing(key, require=True)
        assert _until(lambda: all(link.signing_counts["good"] > 5 for link in links.values()))
        assert all(link.signing_counts["rejected"] == 0 for link in links.values())
    finally:
        _close(radio, links)
        router.close()


def test_the_radio_lost_is_both_links_lost_and_both_come_back():
    router = FakeRouter([(2, BOAT), (1, SUB)])
    radio, links = _open(router)
    events = []
    for link in links.values():
        link.on_event(lambda e: events.append((e.kind, e.text)))
    said = []
    radio.on_report(lambda kind, text: said.append(kind))
    try:
        assert _until(lambda: all(link.connected for link in links.values()))
        router.drop_client()
        assert _until(lambda: "lost" in said and sum(k == "lost" for k, _ in events) >= 2)
        assert _until(lambda: radio.connected and all(link.connected for link in links.values()), 10.0)
        assert sum(k == "reconnected" for k, _ in events) >= 2
    finally:
        _close(radio, links)
        router.close()


def test_the_radios_roles_are_the_pairs_names():
    """hardware imports nothing of ours: its roles name the pair again, held here to coralguide's."""
    from coralguide.vehicles import VEHICLES as PAIR
    from hardware.radio import ROLE_TYPES, ROLE_WORDS, VEHICLES

    assert VEHICLES == tuple(ROLE_TYPES) == tuple(ROLE_WORDS) == PAIR
