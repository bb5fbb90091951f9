"""The boat's radio in the simulator: both vehicles served on one endpoint, as the boat's router would.

At sea the ROV's tether ends on the boat, and a router there (mavlink-router, BlueOS's
mavlink-server) merges both autopilots' MAVLink onto the one radio link to shore. ``RadioHub``
does the same for the simulated pair: it owns one endpoint (``sitl.mavlink.endpoint``, optionally
behind one ``ImpairedEndpoint``, so that ``--link`` is the radio's loss, delay and capacity, shared
by both vehicles' traffic) and hands each autopilot a ``RadioTap``, a ``MavlinkEndpoint`` of its own:

- what either vehicle sends goes out on the one endpoint (merged, each frame stamped with its own
  system id, as the autopilots stamp it);
- what arrives is routed as mavlink-router routes it: a message with a ``target_system`` goes to
  that vehicle only, one without (HEARTBEAT, broadcasts) to both;
- each tap checks MAVLink2 signing with its own vehicle's keys and stream timestamps (the hub's
  parser only frames and routes: it has no key).

A tap closed (the ``link-close`` fault) stops that vehicle's traffic only; ``close()`` of the hub
closes the endpoint. Nothing here blocks or starts a thread: the runner polls, as for any endpoint.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.endpoint import MavlinkEndpoint, Peer, SigningConfig, _new_parser

_BROADCAST = (None, 0)


class RadioHub:
    """One endpoint shared by both simulated vehicles (see the module docstring)."""

    def __init__(self, endpoint: MavlinkEndpoint) -> None:
        self.endpoint = endpoint
        self._taps: list["RadioTap"] = []
        self._closed = False
        self.routed = {"targeted": 0, "broadcast": 0}

    @property
    def client_url(self) -> str:
        return self.endpoint.client_url

    def tap(self, system_id: int) -> "RadioTap":
        """The endpoint of the vehicle with ``system_id`` on this radio."""
        tap = RadioTap(self, system_id)
        self._taps.append(tap)
        return tap

    def send(self, packet: bytes) -> None:
        if not self._closed:
            self.endpoint.send(packet)

    def poll(self) -> None:
        """Read the endpoint and route what arrived to the taps' inboxes."""
        if self._closed:
            return
        for peer, msg in self.endpoint.receive():
            target = getattr(msg, "target_system", None)
            if target in _BROADCAST:
                self.routed["broadcast"] += 1
                receivers = self._taps
            else:
                self.routed["targeted"] += 1
                receivers = [t for t in self._taps if t.system_id == target]
            for tap in receivers:
                tap.deliver(peer, msg)

    def drop(self, tap: "RadioTap") -> None:
        if tap in self._taps:
            self._taps.remove(tap)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._taps.clear()
            self.endpoint.close()


class RadioTap:
    """One vehicle's endpoint on a ``RadioHub``; a ``MavlinkEndpoint`` itself."""

    def __init__(self, hub: RadioHub, system_id: int) -> None:
        self.hub = hub
        self.system_id = system_id
        self._inbox: list[tuple[Peer, mavlink2.MAVLink_message]] = []
        self._signing: SigningConfig | None = None
        self._parser: mavlink2.MAVLink | None = None
        self._closed = False

    @property
    def port(self) -> int:
        return self.hub.endpoint.port

    @property
    def client_url(self) -> str:
        return self.hub.endpoint.client_url

    def peers(self) -> list[Peer]:
        peers = getattr(self.hub.endpoint, "peers", None)
        return list(peers()) if peers is not None else []

    def deliver(self, peer: Peer, msg: mavlink2.MAVLink_message) -> None:
        if self._closed:
            return
        if self._parser is not None:  # signed: this vehicle's own keys and stream timestamps judge it
            try:
                parsed = self._parser.parse_buffer(bytes(msg.get_msgbuf())) or []
            except Exception:  # noqa: BLE001 - a hostile frame must never stop the simulator
                self._parser.buf, self._parser.buf_index = bytearray(), 0
                return
            self._inbox.extend((peer, m) for m in parsed if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN_"))
            return
        self._inbox.append((peer, msg))

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        if self._closed:
            return []
        self.hub.poll()
        out, self._inbox = self._inbox, []
        return out

    def send(self, packet: bytes) -> None:
        if not self._closed:
            self.hub.send(packet)

    def set_signing(self, config: SigningConfig) -> None:
        self._signing = config
        self._parser = _new_parser(config) if config.secret_key is not None or config.state is not None else None

    def close(self) -> None:
        """This vehicle's traffic stops (the hub and the other vehicle go on)."""
        self._closed = True
        self._inbox.clear()
        self.hub.drop(self)

    def reopened(self, _port: int) -> "RadioTap":
        """This vehicle back on the radio (after the ``link-close`` fault)."""
        tap = self.hub.tap(self.system_id)
        if self._signing is not None:
            tap.set_signing(self._signing)
        return tap
