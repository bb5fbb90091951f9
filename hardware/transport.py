"""Byte transports for a ground station's MAVLink link: TCP client, UDP in/out, serial.

A transport moves bytes and nothing else: no parsing, no threads. ``recv(timeout_s)``
waits at most ``timeout_s`` and returns what arrived (``b""`` if nothing did);
``write`` never blocks for long; a dropped TCP connection raises ``LinkClosed`` from
either, and ``reopen()`` tries once to connect again.

Connection strings are the ones MAVProxy, QGroundControl and BlueOS users already write:

- ``udpin:HOST:PORT`` (also ``udp:``): listen there and reply to whoever last sent, as a
  topside does for BlueOS's "GCS Client Link" (it pushes to 192.168.2.1:14550);
- ``udpout:HOST:PORT``: send there (and read the replies on the same socket), as for
  BlueOS's "GCS Server Link" ``udpin:0.0.0.0:14550`` on the vehicle;
- ``tcp:HOST:PORT``: a TCP client, as for ArduPilot SITL's ``tcp:127.0.0.1:5760``;
- ``DEVICE[,BAUD]`` or ``serial:DEVICE[:BAUD]``: a serial port (``/dev/ttyACM0,115200``).
"""

from __future__ import annotations

import select
import socket
from dataclasses import dataclass
from typing import Protocol

_MAX_DATAGRAM = 65535
_TCP_READ = 65536
_SEND_TIMEOUT_S = 0.2
DEFAULT_BAUD = 115200


class LinkClosed(ConnectionError):
    """The transport's connection is gone (TCP closed or reset, serial unplugged)."""


class ConnectionStringError(ValueError):
    """A connection string that cannot be used, with the fix."""


@dataclass(frozen=True)
class ConnectionSpec:
    """A parsed connection string: ``kind`` is udpin, udpout, tcp, serial, or memory (a pipe inside
    a virtual-time flight, ``hardware.memory_transport``; ``host`` its name)."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD
    text: str = ""

    @property
    def listens_on_all_interfaces(self) -> bool:
        """True for a UDP listener bound on 0.0.0.0 (reachable from any network)."""
        return self.kind == "udpin" and self.host in ("0.0.0.0", "", "::")


_EXAMPLES = "udpin:0.0.0.0:14550, udpout:192.168.2.2:14550, tcp:127.0.0.1:5760 or /dev/ttyACM0,115200"


def _host_port(text: str, rest: str) -> tuple[str, int]:
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ConnectionStringError(f"connection {text!r}: expected HOST:PORT after the prefix, e.g. {_EXAMPLES}")
    return host, int(port_text)


def parse_connection(text: str) -> ConnectionSpec:
    """Parse a connection string; ``ConnectionStringError`` names the string and the fix."""
    text = text.strip()
    prefix, sep, rest = text.partition(":")
    prefix = prefix.lower()
    if sep and prefix in ("udpin", "udp"):
        host, port = _host_port(text, rest)
        return ConnectionSpec("udpin", host, port, text=text)
    if sep and prefix == "udpout":
        host, port = _host_port(text, rest)
        return ConnectionSpec("udpout", host, port, text=text)
    if sep and prefix == "tcp":
        host, port = _host_port(text, rest)
        return ConnectionSpec("tcp", host, port, text=text)
    if sep and prefix == "serial":
        device, _, baud = rest.partition(":")
        return _serial(text, device, baud)
    if sep and prefix == "memory" and rest.isidentifier():
        return ConnectionSpec("memory", rest, text=text)
    if text.startswith("/dev/") or text.upper().startswith("COM"):
        device, _, baud = text.partition(",")
        return _serial(text, device, baud)
    raise ConnectionStringError(f"connection {text!r}: unknown kind; use {_EXAMPLES}")


def _serial(text: str, device: str, baud: str) -> ConnectionSpec:
    if not device:
        raise ConnectionStringError(f"connection {text!r}: no serial device; e.g. /dev/ttyACM0,115200")
    if baud and not baud.isdigit():
        raise ConnectionStringError(f"connection {text!r}: baud rate {baud!r} is not a number; e.g. /dev/ttyACM0,115200")
    return ConnectionSpec("serial", device=device, baud=int(baud) if baud else DEFAULT_BAUD, text=text)


class Transport(Protocol):
    """What a link needs from a byte transport."""

    spec: ConnectionSpec

    def recv(self, timeout_s: float) -> bytes: ...

    def write(self, data: bytes) -> None: ...

    def reopen(self) -> bool: ...

    def close(self) -> None: ...


class UdpTransport:
    """UDP: ``udpin`` binds and replies to the last sender; ``udpout`` sends to a fixed address."""

    def __init__(self, spec: ConnectionSpec) -> None:
        self.spec = spec
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._peer: tuple[str, int] | None = None
        if spec.kind == "udpin":
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._sock.bind((spec.host, spec.port))
        else:
            self._peer = (spec.host, spec.port)
            self._sock.bind(("127.0.0.1", 0) if spec.host in ("127.0.0.1", "localhost") else ("", 0))
        self._sock.setblocking(False)

    @property
    def local_port(self) -> int:
        """The port this socket is bound on (for ``udpin`` with port 0, the one picked)."""
        return int(self._sock.getsockname()[1])

    def recv(self, timeout_s: float) -> bytes:
        ready, _, _ = select.select([self._sock], [], [], max(0.0, timeout_s))
        if not ready:
            return b""
        chunks = []
        for _ in range(256):
            try:
                data, address = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # an ICMP "port unreachable" from an earlier send
                break
            if self.spec.kind == "udpin":
                self._peer = address
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        if self._peer is None:
            return  # udpin before anyone has spoken: nowhere to send yet
        try:
            self._sock.sendto(data, self._peer)
        except (BlockingIOError, ConnectionRefusedError, OSError):
            pass  # a lost datagram, as on a radio link

    def reopen(self) -> bool:
        return True  # UDP has no connection to lose; silence is handled by the link

    def close(self) -> None:
        self._sock.close()


class TcpTransport:
    """A TCP client (SITL's tcp:5760, mavlink-router's TCP server)."""

    def __init__(self, spec: ConnectionSpec, *, connect_timeout_s: float = 2.0) -> None:
        self.spec = spec
        self._connect_timeout_s = connect_timeout_s
        self._sock: socket.socket | None = None
        self._connect()

    def _connect(self) -> None:
        sock = socket.create_connection((self.spec.host, self.spec.port), timeout=self._connect_timeout_s)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # reads wait in select(); a write may wait this long for a full send buffer, so a frame is
        # never cut in half on the wire (a non-blocking sendall can send part of it and give up)
        sock.settimeout(_SEND_TIMEOUT_S)
        self._sock = sock

    @property
    def connected(self) -> bool:
        return self._sock is not None

    def recv(self, timeout_s: float) -> bytes:
        sock = self._sock
        if sock is None:
            raise LinkClosed(f"{self.spec.text}: not connected")
        ready, _, _ = select.select([sock], [], [], max(0.0, timeout_s))
        if not ready:
            return b""
        try:
            data = sock.recv(_TCP_READ)
        except (BlockingIOError, InterruptedError, socket.timeout):
            return b""
        except OSError as exc:
            self._drop()
            raise LinkClosed(f"{self.spec.text}: {exc}") from None
        if not data:
            self._drop()
            raise LinkClosed(f"{self.spec.text}: closed by the peer")
        return data

    def write(self, data: bytes) -> None:
        sock = self._sock
        if sock is None:
            raise LinkClosed(f"{self.spec.text}: not connected")
        try:
            sock.sendall(data)
        except (BlockingIOError, socket.timeout):
            # the peer has not read for a while: the frame may be cut, and the peer's parser resyncs
            pass
        except OSError as exc:
            self._drop()
            raise LinkClosed(f"{self.spec.text}: {exc}") from None

    def _drop(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            finally:
                self._sock = None

    def reopen(self) -> bool:
        self._drop()
        try:
            self._connect()
        except OSError:
            return False
        return True

    def close(self) -> None:
        self._drop()


class SerialTransport:
    """A serial port through pyserial (pymavlink's own dependency)."""

    def __init__(self, spec: ConnectionSpec) -> None:
        import serial  # pyserial; imported here so that network-only users never need it

        self.spec = spec
        self._serial_module = serial
        self._port = serial.Serial(spec.device, spec.baud, timeout=0, write_timeout=0.1)

    def recv(self, timeout_s: float) -> bytes:
        try:
            ready, _, _ = select.select([self._port.fileno()], [], [], max(0.0, timeout_s))
            return self._port.read(self._port.in_waiting or 1) if ready else b""
        except (OSError, self._serial_module.SerialException) as exc:
            raise LinkClosed(f"{self.spec.text}: {exc}") from None

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except self._serial_module.SerialTimeoutException:
            pass
        except (OSError, self._serial_module.SerialException) as exc:
            raise LinkClosed(f"{self.spec.text}: {exc}") from None

    def reopen(self) -> bool:
        try:
            self._port.close()
            self._port.open()
        except (OSError, self._serial_module.SerialException):
            return False
        return True

    def close(self) -> None:
        self._port.close()


def open_transport(spec: ConnectionSpec | str) -> Transport:
    """Open the transport a connection string names. OSError if it cannot be opened."""
    if isinstance(spec, str):
        spec = parse_connection(spec)
    if spec.kind in ("udpin", "udpout"):
        return UdpTransport(spec)
    if spec.kind == "tcp":
        return TcpTransport(spec)
    if spec.kind == "memory":
        raise OSError(f"connection {spec.text!r}: a memory pipe exists only inside a virtual-time flight "
                      "(coralguide demo --clock virtual, evaluate --fly)")
    return SerialTransport(spec)
