"""How a ``hardware.ugps.UgpsClient`` reaches its topside: one request, one reply.

A transport carries a request (method, URL, JSON body bytes) and gives back the reply's HTTP
status, its reason phrase and its body, or raises ``UgpsTransportError`` when no reply came (the
reason kept, so that the client can say timed out, refused or unreachable). The client turns
either into its typed answers or its ``UgpsError``; the transport knows nothing of the API.

- ``HttpTransport``: HTTP over the network with ``urllib`` (no proxy: the topside is a LAN
  device), what the client uses by default, at the tank and at sea.
- ``hardware.ugps_memory.MemoryUgpsTransport``: a virtual-time flight's, handing each request to a
  simulated topside in the same process, on the flight's clock.
"""

from __future__ import annotations

import socket
import urllib.error
import urllib.request
from dataclasses import dataclass
from typing import Protocol

MAX_BODY_BYTES = 1 << 16  # the client refuses a longer answer; a transport returns at most one byte more


@dataclass(frozen=True)
class UgpsReply:
    """A topside's answer: ``status`` (HTTP), its ``reason`` phrase, the ``body`` bytes (at most
    ``MAX_BODY_BYTES + 1``)."""

    status: int
    reason: str
    body: bytes


class UgpsTransportError(Exception):
    """No reply came. ``reason``: why (a ``TimeoutError``, ``ConnectionRefusedError``, another
    ``OSError``, or the text urllib gave)."""

    def __init__(self, reason: object) -> None:
        super().__init__(str(reason))
        self.reason = reason


class UgpsTransport(Protocol):
    def exchange(self, method: str, url: str, body: bytes | None, timeout_s: float) -> UgpsReply:
        """Send one request (``body``: JSON bytes, or None) and wait at most ``timeout_s`` [s] for its reply."""
        ...


class HttpTransport:
    """HTTP with ``urllib``, never through a proxy. Thread-safe."""

    def __init__(self) -> None:
        self._opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # a LAN device: never a proxy

    def exchange(self, method: str, url: str, body: bytes | None, timeout_s: float) -> UgpsReply:
        request = urllib.request.Request(url, data=body, method=method, headers={"Accept": "application/json"})
        if body is not None:
            request.add_header("Content-Type", "application/json")
        try:
            with self._opener.open(request, timeout=timeout_s) as response:
                return UgpsReply(int(response.status), str(response.reason), response.read(MAX_BODY_BYTES + 1))
        except urllib.error.HTTPError as exc:
            try:
                data = exc.read(MAX_BODY_BYTES + 1)
            except (OSError, ValueError):
                data = b""
            return UgpsReply(int(exc.code), str(exc.reason), data)
        except urllib.error.URLError as exc:
            raise UgpsTransportError(exc.reason) from None
        except (TimeoutError, socket.timeout, ConnectionError, OSError) as exc:
            raise UgpsTransportError(exc) from None
