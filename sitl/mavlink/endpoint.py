"""Non-blocking MAVLink transports for the simulated autopilots: UDP and a TCP server.

An endpoint owns one socket (plus accepted TCP clients), one MAVLink2 parser per peer
and nothing else: no threads, no waiting. A runner polls it with ``receive()`` from its
own loop; the personality hands it packed bytes with ``send()``. Malformed input is
dropped inside ``receive()``; socket errors on sending drop the datagram (as a full
serial port would) and never raise.

``open_endpoint`` builds one from a spec written from the simulator's side:

- ``udpin:HOST:PORT`` - the simulator listens and replies to whoever sent to it (a
  client connects with ``udpout:HOST:PORT`` and must send first, e.g. a HEARTBEAT);
- ``udpout:HOST:PORT`` - the simulator pushes to a tool listening there, as BlueOS's
  "GCS Client Link" pushes to 192.168.2.1:14550 (the tool uses ``udpin:HOST:PORT``);
- ``tcpin:HOST:PORT`` - a TCP server like SITL's tcp:5760 (client: ``tcp:HOST:PORT``).

Port 0 picks a free port; ``client_url`` tells a client what to connect to.
"""

from __future__ import annotations

import hashlib
import socket
import time
from dataclasses import dataclass
from typing import Callable, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.tcp import accept_pending

_MAX_DATAGRAM = 65535
_MAX_READS_PER_POLL = 256


@dataclass(frozen=True)
class Peer:
    """One remote end: ``transport`` is "udp" or "tcp", ``address`` the (host, port) it uses."""

    transport: str
    address: tuple[str, int]


@dataclass
class SigningConfig:
    """MAVLink2 signing of a vehicle (None key = off). ``state`` is the one pymavlink signing
    state every parser of every endpoint of the vehicle shares, as ArduPilot keeps one table of
    signing streams for all its links: a packet replayed on another connection is as old there."""

    secret_key: bytes | None = None
    initial_timestamp: int = 0
    accept_unsigned: Callable[[mavlink2.MAVLink, int], bool] | None = None
    state: mavlink2.MAVLinkSigning | None = None

    def __post_init__(self) -> None:
        if self.secret_key is not None and self.state is None:
            self.state = mavlink2.MAVLinkSigning()
            self.state.secret_key = self.secret_key
            self.state.timestamp = self.initial_timestamp
            self.state.allow_unsigned_callback = self.accept_unsigned


class _Parser(mavlink2.MAVLink):
    """pymavlink's parser with the signature checked as MAVLink's C library does it."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803 - pymavlink's names
        """The signature first, then the timestamp. pymavlink records a packet's timestamp before it
        checks the signature, so one forged packet with a late timestamp would make every genuine
        packet of that stream "old" from then on; ArduPilot (mavlink_signature_check) checks first."""
        signing = self.signing
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return False
        low, high = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = low + (high << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if (last is not None and timestamp <= last) or (last is None and timestamp + 6000 * 1000 < signing.timestamp):
            return False  # a replay, or a new stream more than a minute old
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True


class MavlinkEndpoint(Protocol):
    """What a personality needs from a transport."""

    @property
    def port(self) -> int: ...

    @property
    def client_url(self) -> str: ...

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]: ...

    def send(self, packet: bytes) -> None: ...

    def set_signing(self, config: SigningConfig) -> None: ...

    def close(self) -> None: ...


def _reachable(host: str) -> str:
    """An address a local client can connect to for a socket bound on ``host``."""
    return "127.0.0.1" if host in ("0.0.0.0", "") else host


def _new_parser(signing: SigningConfig) -> mavlink2.MAVLink:
    parser = _Parser(None, 0, 0)
    parser.robust_parsing = True
    _apply_signing(parser, signing)
    return parser


def _apply_signing(parser: mavlink2.MAVLink, signing: SigningConfig) -> None:
    parser.signing = signing.state if signing.state is not None else mavlink2.MAVLinkSigning()


def _parse(parser: mavlink2.MAVLink, data: bytes) -> list[mavlink2.MAVLink_message]:
    """Decode ``data``; bad data, unknown ids and parser faults are dropped, never raised."""
    try:
        messages = parser.parse_buffer(data) or []
    except Exception:  # noqa: BLE001 - a hostile byte stream must never stop the simulator
        parser.buf = bytearray()
        parser.buf_index = 0
        return []
    return [m for m in messages if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN_")]


class UdpEndpoint:
    """UDP socket bound on ``host:port``.

    Peers are learnt from received datagrams ("udpin"); ``send`` goes to every peer
    heard within the last ``peer_timeout_s`` and, if ``remote`` is given ("udpout"),
    always to that address too. The peer timeout is transport liveness measured on the
    wall clock (a client sends its heartbeats in wall time whatever the speed-up), not
    simulation time; the clock is injectable. Port 0 picks a free port.
    """

    def __init__(
        self,
        port: int = 0,
        *,
        host: str = "127.0.0.1",
        peer_timeout_s: float = 10.0,
        max_peers: int = 16,
        remote: tuple[str, int] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._remote = (str(remote[0]), int(remote[1])) if remote is not None else None
        self._host = host
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._sock.bind((host, port))
        self._peer_timeout_s = peer_timeout_s
        self._max_peers = max_peers
        self._clock = clock
        self._signing = SigningConfig()
        self._last_heard_s: dict[tuple[str, int], float] = {}
        self._parsers: dict[tuple[str, int], mavlink2.MAVLink] = {}
        self._closed = False

    @property
    def port(self) -> int:
        """The bound UDP port."""
        return int(self._sock.getsockname()[1])

    @property
    def client_url(self) -> str:
        """What a pymavlink/MAVProxy client passes to connect to this endpoint."""
        if self._remote is not None:
            return f"udpin:{self._remote[0]}:{self._remote[1]}"
        host = str(self._sock.getsockname()[0]) if not self._closed else "127.0.0.1"
        return f"udpout:{_reachable(host)}:{self.port}"

    def peers(self) -> list[Peer]:
        """Peers heard recently enough to receive telemetry, plus the fixed remote if any."""
        now_s = self._clock()
        live = [Peer("udp", a) for a, t in self._last_heard_s.items() if now_s - t <= self._peer_timeout_s]
        if self._remote is not None and self._remote not in self._last_heard_s:
            live.append(Peer("udp", self._remote))
        return live

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        """Read every pending datagram (bounded) and return the decoded messages with their sender."""
        out: list[tuple[Peer, mavlink2.MAVLink_message]] = []
        if self._closed:
            return out
        for _ in range(_MAX_READS_PER_POLL):
            try:
                data, address = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue  # e.g. an ICMP error reported on the socket
            address = (str(address[0]), int(address[1]))
            self._remember(address)
            peer = Peer("udp", address)
            out.extend((peer, m) for m in _parse(self._parsers[address], data))
        return out

    def send(self, packet: bytes) -> None:
        """Send one packed MAVLink packet to every live peer; errors drop it."""
        if self._closed:
            return
        for peer in self.peers():
            try:
                self._sock.sendto(packet, peer.address)
            except OSError:
                pass

    def set_signing(self, config: SigningConfig) -> None:
        """Verify signatures on all current and future peers' traffic with ``config``."""
        self._signing = config
        for parser in self._parsers.values():
            _apply_signing(parser, config)

    def close(self) -> None:
        """Close the socket; further calls do nothing."""
        if not self._closed:
            self._closed = True
            self._sock.close()

    def reopened(self, port: int) -> "UdpEndpoint":
        """A new endpoint like this one bound to ``port`` (a udpout one: a fresh local port)."""
        local = 0 if self._remote is not None else port
        return UdpEndpoint(local, host=self._host, peer_timeout_s=self._peer_timeout_s, max_peers=self._max_peers,
                           remote=self._remote, clock=self._clock)  # fmt: skip

    def _remember(self, address: tuple[str, int]) -> None:
        if address not in self._parsers:
            if len(self._parsers) >= self._max_peers:
                oldest = min(self._last_heard_s, key=self._last_heard_s.__getitem__)
                del self._last_heard_s[oldest]
                del self._parsers[oldest]
            self._parsers[address] = _new_parser(self._signing)
        self._last_heard_s[address] = self._clock()


@dataclass
class _TcpClient:
    sock: socket.socket
    peer: Peer
    parser: mavlink2.MAVLink
    pending: bytearray


class TcpServerEndpoint:
    """TCP server on ``host:port`` accepting several clients, like SITL's tcp:5760.

    Every accepted client gets all telemetry. A client that stops reading is given at
    most ``max_pending_bytes`` of backlog; beyond that new packets for it are dropped.
    """

    def __init__(
        self,
        port: int = 0,
        *,
        host: str = "127.0.0.1",
        max_clients: int = 8,
        max_pending_bytes: int = 256 * 1024,
    ) -> None:
        self._host = host
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._server.setblocking(False)
        self._server.bind((host, port))
        self._server.listen(max_clients)
        self._max_clients = max_clients
        self._max_pending = max_pending_bytes
        self._signing = SigningConfig()
        self._clients: list[_TcpClient] = []
        self._closed = False

    @property
    def port(self) -> int:
        """The listening TCP port."""
        return int(self._server.getsockname()[1])

    @property
    def client_url(self) -> str:
        """What a pymavlink/MAVProxy client passes to connect to this endpoint."""
        return f"tcp:{_reachable(str(self._server.getsockname()[0]))}:{self.port}"

    def peers(self) -> list[Peer]:
        """Currently connected clients."""
        return [c.peer for c in self._clients]

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        """Accept new clients, flush backlogs, read what arrived; dead clients are dropped."""
        out: list[tuple[Peer, mavlink2.MAVLink_message]] = []
        if self._closed:
            return out
        self._accept()
        for client in list(self._clients):
            if not self._flush(client):
                continue
            for _ in range(_MAX_READS_PER_POLL):
                try:
                    data = client.sock.recv(_MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    self._drop(client)
                    break
                if not data:
                    self._drop(client)
                    break
                out.extend((client.peer, m) for m in _parse(client.parser, data))
        return out

    def send(self, packet: bytes) -> None:
        """Queue one packed packet for every client and write as much as the sockets take."""
        if self._closed:
            return
        for client in list(self._clients):
            if len(client.pending) + len(packet) > self._max_pending:
                continue
            client.pending.extend(packet)
            self._flush(client)

    def set_signing(self, config: SigningConfig) -> None:
        """Verify signatures on all current and future clients' traffic with ``config``."""
        self._signing = config
        for client in self._clients:
            _apply_signing(client.parser, config)

    def close(self) -> None:
        """Close all clients and the listening socket; further calls do nothing."""
        if self._closed:
            return
        self._closed = True
        for client in list(self._clients):
            self._drop(client)
        self._server.close()

    def reopened(self, port: int) -> "TcpServerEndpoint":
        """A new server like this one listening on ``port`` again."""
        return TcpServerEndpoint(port, host=self._host, max_clients=self._max_clients, max_pending_bytes=self._max_pending)

    def _accept(self) -> None:
        for sock, address in accept_pending(self._server, self._max_clients - len(self._clients)):
            self._clients.append(_TcpClient(sock, Peer("tcp", address), _new_parser(self._signing), bytearray()))

    def _flush(self, client: _TcpClient) -> bool:
        """Write pending bytes; False if the client was dropped."""
        while client.pending:
            try:
                sent = client.sock.send(client.pending)
            except (BlockingIOError, InterruptedError):
                return True
            except OSError:
                self._drop(client)
                return False
            del client.pending[:sent]
        return True

    def _drop(self, client: _TcpClient) -> None:
        if client in self._clients:
            self._clients.remove(client)
        try:
            client.sock.close()
        except OSError:
            pass


def open_endpoint(spec: str) -> UdpEndpoint | TcpServerEndpoint:
    """Endpoint for ``spec`` ("udpin:HOST:PORT", "udpout:HOST:PORT" or "tcpin:HOST:PORT").

    "udp:" and "tcp:" are accepted as "udpin:" and "tcpin:". Raises ValueError on a
    malformed spec and OSError if the socket cannot be bound.
    """
    kind, sep, rest = spec.partition(":")
    host, sep2, port_text = rest.rpartition(":")
    if not sep or not sep2 or not host:
        raise ValueError(f"endpoint {spec!r}: expected KIND:HOST:PORT, e.g. udpin:127.0.0.1:14550")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"endpoint {spec!r}: port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"endpoint {spec!r}: port {port} is out of range")
    kind = kind.lower()
    if kind in ("udpin", "udp"):
        return UdpEndpoint(port, host=host)
    if kind == "udpout":
        if port == 0:
            raise ValueError(f"endpoint {spec!r}: udpout needs the port the tool listens on")
        return UdpEndpoint(0, host="127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0", remote=(host, port))
    if kind in ("tcpin", "tcp"):
        return TcpServerEndpoint(port, host=host)
    raise ValueError(f"endpoint {spec!r}: kind {kind!r} is not udpin, udpout or tcpin")
