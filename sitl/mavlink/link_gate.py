"""A vehicle's link that a fault can silence, or close and reopen on the same port.

``GatedEndpoint`` wraps a ``UdpEndpoint`` or ``TcpServerEndpoint`` and is what the
autopilot talks through. ``silence(True)`` drops everything both ways while the socket
stays open and TCP clients stay connected (a radio or tether link that goes quiet);
``shut()`` closes the socket and disconnects every TCP client, ``reopen()`` listens on the
same port again (a companion computer's MAVLink router restarting). Signing set on the
link survives a reopen.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.endpoint import Peer, SigningConfig, TcpServerEndpoint, UdpEndpoint


class GatedEndpoint:
    """``inner`` behind a gate (see the module docstring); a ``MavlinkEndpoint`` itself."""

    def __init__(self, inner: UdpEndpoint | TcpServerEndpoint) -> None:
        self._inner = inner
        self._port = inner.port
        self._client_url = inner.client_url
        self._signing: SigningConfig | None = None
        self.silent = False
        self.shut_down = False
        self._closed = False

    @property
    def port(self) -> int:
        return self._port

    @property
    def client_url(self) -> str:
        return self._client_url

    @property
    def inner(self) -> UdpEndpoint | TcpServerEndpoint:
        return self._inner

    def peers(self) -> list[Peer]:
        return [] if self.shut_down else self._inner.peers()

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        if self.shut_down or self._closed:
            return []
        got = self._inner.receive()  # read even when silent, so nothing piles up to arrive later
        return [] if self.silent else got

    def send(self, packet: bytes) -> None:
        if not (self.silent or self.shut_down or self._closed):
            self._inner.send(packet)

    def set_signing(self, config: SigningConfig) -> None:
        self._signing = config
        self._inner.set_signing(config)

    def silence(self, on: bool) -> None:
        """Drop all traffic both ways (True) or let it through again."""
        self.silent = bool(on)

    def shut(self) -> None:
        """Close the socket (TCP clients are disconnected); ``reopen`` brings it back."""
        if not self.shut_down and not self._closed:
            self.shut_down = True
            self._inner.close()

    def reopen(self) -> None:
        """Listen on the same port again (OSError if another program took it meanwhile)."""
        if not self.shut_down or self._closed:
            return
        self._inner = self._inner.reopened(self._port)
        if self._signing is not None:
            self._inner.set_signing(self._signing)
        self.shut_down = False

    def close(self) -> None:
        """Close for good (the simulator stops)."""
        if not self._closed:
            self._closed = True
            if not self.shut_down:
                self._inner.close()
