"""Connection strings and the byte transports, on real loopback sockets."""

import socket
import threading
import time

import pytest
from hypothesis import given, strategies as st

from hardware.transport import ConnectionStringError, LinkClosed, TcpTransport, UdpTransport, open_transport, parse_connection


@pytest.mark.parametrize("text, kind, host, port", [
    ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0", 14550),
    ("udp:0.0.0.0:14550", "udpin", "0.0.0.0", 14550),
    ("udpout:192.168.2.2:14550", "udpout", "192.168.2.2", 14550),
    ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1", 5760),
    ("TCP:localhost:5770", "tcp", "localhost", 5770),
])
def test_network_connection_strings(text, kind, host, port):
    spec = parse_connection(text)
    assert (spec.kind, spec.host, spec.port) == (kind, host, port)


def test_serial_connection_strings():
    assert parse_connection("/dev/ttyACM0,115200").device == "/dev/ttyACM0"
    assert parse_connection("/dev/ttyACM0,57600").baud == 57600
    assert parse_connection("/dev/ttyUSB1").baud == 115200
    assert parse_connection("serial:/dev/ttyS0:921600").baud == 921600


def test_udpin_on_all_interfaces_is_flagged():
    assert parse_connection("udpin:0.0.0.0:14550").listens_on_all_interfaces
    assert not parse_connection("udpin:127.0.0.1:14550").listens_on_all_interfaces


@pytest.mark.parametrize("text", ["tcp:127.0.0.1", "udpin:host:port", "ftp:x:1", "udpout::14550", "", "tcp:1.2.3.4:99999", "/dev/tty,fast"])
def test_bad_connection_strings_say_what_to_write(text):
    with pytest.raises(ConnectionStringError, match="connection|e.g."):
        parse_connection(text)


@given(st.text(max_size=40))
def test_any_text_parses_or_gives_a_connection_error(text):
    try:
        parse_connection(text)
    except ConnectionStringError:
        pass


def test_udpin_replies_to_whoever_sent_last():
    listener = UdpTransport(parse_connection("udpin:127.0.0.1:0"))
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.settimeout(2)
    try:
        listener.write(b"nobody yet")  # dropped: no peer known
        peer.sendto(b"hello", ("127.0.0.1", listener.local_port))
        assert listener.recv(2.0) == b"hello"
        listener.write(b"reply")
        assert peer.recvfrom(100)[0] == b"reply"
    finally:
        listener.close()
        peer.close()


def test_udpout_sends_to_its_address_and_reads_replies():
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    vehicle.settimeout(2)
    out = open_transport(f"udpout:127.0.0.1:{vehicle.getsockname()[1]}")
    try:
        out.write(b"ping")
        data, address = vehicle.recvfrom(100)
        assert data == b"ping"
        vehicle.sendto(b"pong", address)
        assert out.recv(2.0) == b"pong"
        assert out.recv(0.01) == b""
    finally:
        out.close()
        vehicle.close()


def _server():
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    server.settimeout(5)
    return server


def test_tcp_close_raises_link_closed_and_reopen_connects_again():
    server = _server()
    port = server.getsockname()[1]
    client = TcpTransport(parse_connection(f"tcp:127.0.0.1:{port}"))
    conn, _ = server.accept()
    conn.sendall(b"abc")
    assert client.recv(2.0) == b"abc"
    conn.close()
    with pytest.raises(LinkClosed):
        deadline = time.monotonic() + 2
        while time.monotonic() < deadline:
            client.recv(0.1)
    accepted = []
    t = threading.Thread(target=lambda: accepted.append(server.accept()[0]))
    t.start()
    assert client.reopen()
    t.join(5)
    accepted[0].sendall(b"again")
    assert client.recv(2.0) == b"again"
    client.close()
    accepted[0].close()
    server.close()


def test_tcp_to_a_closed_port_fails_to_open():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(OSError):
        open_transport(f"tcp:127.0.0.1:{port}")
