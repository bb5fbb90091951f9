"""Transports: udpin (reply to senders), udpout (push to a listening tool), TCP server; specs."""

from __future__ import annotations

import socket

import pytest
from mavlink_fakes import ORIGIN, KinematicVehicle, Loop, command, connect_client, of_type
from pymavlink import mavutil

from sitl.mavlink import ArduSubAutopilot, AutopilotOptions, TcpServerEndpoint, UdpEndpoint, open_endpoint

pytestmark = pytest.mark.timeout(20)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _sub(endpoint) -> ArduSubAutopilot:
    return ArduSubAutopilot(KinematicVehicle(), [endpoint], origin=ORIGIN, options=AutopilotOptions.fast(ekf_start_s=0.5))


@pytest.mark.parametrize(
    "spec, message",
    [
        ("udpin:127.0.0.1", "KIND:HOST:PORT"),
        ("udpin:127.0.0.1:x", "not a number"),
        ("udpin:127.0.0.1:70000", "out of range"),
        ("serial:127.0.0.1:5", "is not udpin"),
        ("udpout:127.0.0.1:0", "needs the port"),
    ],
)
def test_bad_specs_say_what_is_wrong(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        open_endpoint(spec)


def test_specs_build_the_right_endpoints() -> None:
    udp = open_endpoint("udpin:127.0.0.1:0")
    tcp = open_endpoint("tcpin:127.0.0.1:0")
    out = open_endpoint("udpout:127.0.0.1:14550")
    try:
        assert isinstance(udp, UdpEndpoint) and udp.port > 0 and udp.client_url == f"udpout:127.0.0.1:{udp.port}"
        assert isinstance(tcp, TcpServerEndpoint) and tcp.client_url == f"tcp:127.0.0.1:{tcp.port}"
        assert out.client_url == "udpin:127.0.0.1:14550"
    finally:
        for e in (udp, tcp, out):
            e.close()
            e.close()  # closing twice is harmless


def test_udpout_pushes_to_a_listening_tool_without_being_asked() -> None:
    port = _free_udp_port()
    tool = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    endpoint = open_endpoint(f"udpout:127.0.0.1:{port}")
    autopilot = _sub(endpoint)
    loop = Loop(KinematicVehicle(), autopilot, tool)
    try:
        hb = loop.run_until(of_type("HEARTBEAT"), 2.0)
        assert hb is not None and hb.type == 12
        tool.mav.command_long_send(1, 1, 176, 0, 1, 0, 0, 0, 0, 0, 0)  # replies reach the tool too
        assert loop.run_until(of_type("COMMAND_ACK", command=176), 1.0).result == 0
    finally:
        tool.close()
        autopilot.close()


def test_tcp_server_serves_a_pymavlink_client() -> None:
    endpoint = open_endpoint("tcpin:127.0.0.1:0")
    vehicle = KinematicVehicle()
    autopilot = _sub(endpoint)
    autopilot.update(0.0)  # nothing connected yet: nothing to do, nothing breaks
    client = mavutil.mavlink_connection(endpoint.client_url, source_system=255, autoreconnect=False)
    loop = Loop(vehicle, autopilot, client)
    try:
        hb = loop.run_until(of_type("HEARTBEAT"), 2.0)
        assert hb is not None and mavutil.mode_string_v10(hb) == "MANUAL"
        assert command(loop, 176, 1, 0).result == 0
        assert loop.run_until(of_type("HEARTBEAT", custom_mode=0), 1.5) is not None
        assert len(endpoint.peers()) == 1
    finally:
        client.close()
    for i in range(10):
        autopilot.update(loop.now_s + 0.02 * (i + 1))
    assert endpoint.peers() == []  # a client that hung up is dropped
    autopilot.close()


def test_two_udp_clients_both_get_telemetry() -> None:
    endpoint = open_endpoint("udpin:127.0.0.1:0")
    autopilot = _sub(endpoint)
    first = connect_client(endpoint.client_url)
    second = connect_client(endpoint.client_url, source_system=254)
    loop = Loop(KinematicVehicle(), autopilot, first)
    try:
        loop.collect(1.5)
        assert any(m.get_type() == "HEARTBEAT" for m in loop.received)
        got = []
        while (m := second.recv_match(blocking=False)) is not None:
            got.append(m.get_type())
        assert "HEARTBEAT" in got and "ATTITUDE" in got
    finally:
        first.close()
        second.close()
        autopilot.close()


def test_more_endpoints_than_stream_parameters_is_refused() -> None:
    endpoints = [open_endpoint("udpin:127.0.0.1:0") for _ in range(5)]
    try:
        with pytest.raises(ValueError, match="at most 4"):
            ArduSubAutopilot(KinematicVehicle(), endpoints, origin=ORIGIN)
        with pytest.raises(ValueError, match="unknown parameter"):
            ArduSubAutopilot(KinematicVehicle(), endpoints[:1], origin=ORIGIN, params={"NOPE": 1})
        with pytest.raises(ValueError, match="system_id"):
            ArduSubAutopilot(KinematicVehicle(), endpoints[:1], origin=ORIGIN, system_id=0)
    finally:
        for e in endpoints:
            e.close()


def test_each_channel_has_its_own_rates() -> None:
    a, b = open_endpoint("udpin:127.0.0.1:0"), open_endpoint("udpin:127.0.0.1:0")
    autopilot = ArduSubAutopilot(KinematicVehicle(), [a, b], origin=ORIGIN, params={"SR1_EXTRA1": 2})
    fast, slow = connect_client(a.client_url), connect_client(b.client_url)
    loop = Loop(KinematicVehicle(), autopilot, fast)
    try:
        loop.collect(3.0)
        n_fast = sum(m.get_type() == "ATTITUDE" for m in loop.received)
        n_slow = 0
        while (m := slow.recv_match(blocking=False)) is not None:
            n_slow += m.get_type() == "ATTITUDE"
        assert 28 <= n_fast <= 32 and 5 <= n_slow <= 7
    finally:
        fast.close()
        slow.close()
        autopilot.close()
