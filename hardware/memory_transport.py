"""A byte pipe between a ground station's link and a simulated vehicle in the same process.

A virtual-time flight (``hardware.virtual_time``) has no sockets: each vehicle's MAVLink
travels through a ``MemoryPipe``, still as packed bytes in both directions, parsed on each
side as over TCP. The ground side is a ``hardware.transport`` ``Transport`` (connection
``memory:NAME``, made by ``MemoryPipes.transport_factory``); the vehicle side is what the
simulator's ``sitl.mavlink.memory_endpoint.MemoryEndpoint`` reads and writes. Waits go
through the flight's timebase. A vehicle that closes its end (a simulated link cut) is a
closed connection to the ground, until it opens again.
"""

from __future__ import annotations

from hardware.timebase import Timebase
from hardware.transport import ConnectionSpec, LinkClosed, parse_connection


class MemoryPipe:
    """Two byte streams, ground to vehicle ("up") and vehicle to ground ("down")."""

    def __init__(self, name: str, timebase: Timebase) -> None:
        self.name = name
        self.spec = parse_connection(f"memory:{name}")
        self._cond = timebase.Condition()
        self._up = bytearray()
        self._down = bytearray()
        self.vehicle_open = True

    # ------------------------------------------------------------------ the vehicle's end (sitl)

    def vehicle_read(self) -> bytes:
        """Everything the ground station sent since the last read (never waits)."""
        with self._cond:
            data, self._up = bytes(self._up), bytearray()
        return data

    def vehicle_write(self, data: bytes) -> None:
        with self._cond:
            if self.vehicle_open:
                self._down += data
                self._cond.notify_all()

    def vehicle_close(self) -> None:
        with self._cond:
            self.vehicle_open = False
            self._up.clear()
            self._down.clear()
            self._cond.notify_all()

    def vehicle_reopen(self) -> None:
        with self._cond:
            self.vehicle_open = True

    # ------------------------------------------------------------------ the ground station's end

    def recv(self, timeout_s: float) -> bytes:
        with self._cond:
            if self.vehicle_open and not self._down:
                self._cond.wait(max(0.0, timeout_s))
            if not self.vehicle_open:
                raise LinkClosed(f"{self.spec.text}: closed by the vehicle")
            data, self._down = bytes(self._down), bytearray()
        return data

    def write(self, data: bytes) -> None:
        with self._cond:
            if not self.vehicle_open:
                raise LinkClosed(f"{self.spec.text}: closed by the vehicle")
            self._up += data

    def reopen(self) -> bool:
        return self.vehicle_open

    def close(self) -> None:
        """The ground station lets go (the vehicle's end stays as it is)."""


class MemoryPipes:
    """One pipe per vehicle of a virtual-time flight, and the ``transport_factory`` that finds them."""

    def __init__(self, names: tuple[str, ...], timebase: Timebase) -> None:
        self.pipes = {name: MemoryPipe(name, timebase) for name in names}

    def transport_factory(self, spec: ConnectionSpec) -> MemoryPipe:
        """The pipe a ``memory:NAME`` connection names (for ``MavlinkLink(transport_factory=...)``)."""
        pipe = self.pipes.get(spec.host) if spec.kind == "memory" else None
        if pipe is None:
            raise OSError(f"connection {spec.text!r}: this virtual-time flight has {', '.join(f'memory:{n}' for n in self.pipes)}")
        return pipe

    def url(self, name: str) -> str:
        return self.pipes[name].spec.text
