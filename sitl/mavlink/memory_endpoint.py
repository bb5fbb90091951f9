"""A simulated autopilot's end of an in-process byte pipe, for flights in virtual time.

``MemoryEndpoint`` is a ``MavlinkEndpoint`` like the UDP and TCP ones, with one peer: the
ground station at the other end of a pipe (``hardware.memory_transport.MemoryPipe``, which
the simulator never imports: it needs only the pipe's four vehicle-side calls,
``PipeEnd``). The bytes are the same packed MAVLink2 as over a socket, parsed the same way.
"""

from __future__ import annotations

from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.endpoint import Peer, SigningConfig, _apply_signing, _new_parser, _parse


class PipeEnd(Protocol):
    """The vehicle's side of a pipe."""

    name: str

    def vehicle_read(self) -> bytes: ...
    def vehicle_write(self, data: bytes) -> None: ...
    def vehicle_close(self) -> None: ...
    def vehicle_reopen(self) -> None: ...


class MemoryEndpoint:
    """One vehicle's endpoint on ``pipe`` (``client_url``: ``memory:NAME``)."""

    def __init__(self, pipe: PipeEnd) -> None:
        self._pipe = pipe
        self._signing = SigningConfig()
        self._parser = _new_parser(self._signing)
        self._peer = Peer("memory", ("memory", 0))
        self._closed = False

    @property
    def port(self) -> int:
        return 0

    @property
    def client_url(self) -> str:
        return f"memory:{self._pipe.name}"

    def peers(self) -> list[Peer]:
        return [] if self._closed else [self._peer]

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        if self._closed:
            return []
        data = self._pipe.vehicle_read()
        return [(self._peer, m) for m in _parse(self._parser, data)] if data else []

    def send(self, packet: bytes) -> None:
        if not self._closed:
            self._pipe.vehicle_write(packet)

    def set_signing(self, config: SigningConfig) -> None:
        self._signing = config
        _apply_signing(self._parser, config)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._pipe.vehicle_close()

    def reopened(self, _port: int) -> "MemoryEndpoint":
        """The same pipe open again (a link cut ending), with a fresh parser."""
        self._pipe.vehicle_reopen()
        return MemoryEndpoint(self._pipe)
