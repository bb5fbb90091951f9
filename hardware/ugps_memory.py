"""A virtual-time flight's way to its simulated Underwater GPS: requests handed over in memory.

In a virtual-time flight (``hardware.virtual_time``) there is no socket: the simulator is a
thread of the flight, and its topside's request handling (``sitl.ugps_api.UgpsApi.handle``, the
same code its HTTP server runs) is handed to this transport as ``handler(method, path, body) ->
(status, JSON bytes)``. Each request then reaches the device at the flight's current time, so its
answer is the emulation's at that virtual instant, and the network's time is the flight's:
``round_trip_s`` [s] is slept on the flight's timebase (half before the device answers, half
after), and a round trip longer than the request's timeout is a timeout after ``timeout_s`` of
the flight's seconds, as over HTTP. Nothing here reads the computer's clock.
"""

from __future__ import annotations

import urllib.parse
from http import HTTPStatus
from typing import Callable

from hardware.timebase import Timebase
from hardware.ugps_transport import MAX_BODY_BYTES, UgpsReply, UgpsTransportError

UgpsHandler = Callable[[str, str, "bytes | None"], "tuple[int, bytes]"]


class MemoryUgpsTransport:
    """``UgpsTransport`` onto ``handler`` (see the module docstring), waiting on ``timebase``."""

    def __init__(self, handler: UgpsHandler, timebase: Timebase, *, round_trip_s: float = 0.0) -> None:
        if round_trip_s < 0:
            raise ValueError("round_trip_s must not be negative")
        self._handler = handler
        self._timebase = timebase
        self.round_trip_s = float(round_trip_s)
        self.requests = 0

    def exchange(self, method: str, url: str, body: bytes | None, timeout_s: float) -> UgpsReply:
        parts = urllib.parse.urlsplit(url)
        path = parts.path + (f"?{parts.query}" if parts.query else "")
        if self.round_trip_s > timeout_s:
            self._timebase.sleep(timeout_s)
            raise UgpsTransportError(TimeoutError("timed out"))
        self._half_way()  # the request on its way: the device answers at its arrival
        self.requests += 1
        status, data = self._handler(method, path, body)
        self._half_way()
        return UgpsReply(int(status), _reason(status), bytes(data[:MAX_BODY_BYTES + 1]))

    def _half_way(self) -> None:
        if self.round_trip_s > 0:  # no wait at all for an instant network: no yield to the other threads either
            self._timebase.sleep(self.round_trip_s / 2.0)


def _reason(status: int) -> str:
    try:
        return HTTPStatus(status).phrase
    except ValueError:
        return ""
