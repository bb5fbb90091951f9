"""One MAVLink channel of a simulated autopilot: an endpoint plus its own encoder and streams.

As in ArduPilot each channel (serial port / network link) has its own sequence numbers,
its own stream rates (``SR<index>_*``), message-interval overrides and its own queue of
parameters still to send for a PARAM_REQUEST_LIST.
"""

from __future__ import annotations

import struct
from collections import deque
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.endpoint import MavlinkEndpoint, TcpServerEndpoint
from sitl.mavlink.packing import Outgoing, as_message, pack_unsigned
from sitl.mavlink.streams import MessageScheduler, StreamGroup

AUTOPILOT_COMPONENT_ID = 1
# Packets of one loop are sent together, in datagrams no larger than an Ethernet MTU allows.
MAX_DATAGRAM_BYTES = 1400
# GCS::StatusTextQueue: a STATUSTEXT waits for a channel that cannot send; older than this it
# is pruned (GCS_Common.cpp StatusTextQueue::prune), and the queue holds this many.
TEXT_HOLD_S = 5.0
TEXT_QUEUE_LENGTH = 30


class Channel:
    """Endpoint ``index`` of a vehicle, sending as (system_id, component 1)."""

    def __init__(
        self,
        endpoint: MavlinkEndpoint,
        index: int,
        system_id: int,
        rate_hz: Callable[[StreamGroup], float],
        default_intervals_s: dict[int, float],
    ) -> None:
        self.endpoint = endpoint
        self.index = index
        self.scheduler = MessageScheduler(rate_hz, default_intervals_s)
        self.param_queue: deque[int] = deque()
        self.dropped_packets = 0
        self._encoder = mavlink2.MAVLink(None, system_id, AUTOPILOT_COMPONENT_ID)
        self._queue: list[bytes] = []
        self._queued_bytes = 0
        self._held_texts: deque[tuple[float, mavlink2.MAVLink_message | Outgoing]] = deque(maxlen=TEXT_QUEUE_LENGTH)

    def set_system_id(self, system_id: int) -> None:
        """Send as ``system_id`` from now on."""
        self._encoder.srcSystem = system_id

    def enable_signing(self, secret_key: bytes, initial_timestamp: int) -> None:
        """Sign every outgoing packet with ``secret_key`` (link id = channel index)."""
        signing = self._encoder.signing
        signing.secret_key = secret_key
        signing.sign_outgoing = True
        signing.link_id = self.index & 0xFF
        signing.timestamp = max(signing.timestamp, initial_timestamp)

    def disable_signing(self) -> None:
        """Stop signing outgoing packets."""
        self._encoder.signing.secret_key = None
        self._encoder.signing.sign_outgoing = False

    def send(self, msg: mavlink2.MAVLink_message | Outgoing) -> None:
        """Pack ``msg`` with this channel's sequence number and queue it for ``flush``."""
        encoder = self._encoder
        try:
            if encoder.signing.sign_outgoing:
                packet = as_message(msg).pack(encoder)
            else:
                packet = pack_unsigned(msg, encoder.seq, encoder.srcSystem, encoder.srcComponent)
        except (struct.error, ValueError, OverflowError, TypeError):
            self.dropped_packets += 1
            return
        self._encoder.seq = (self._encoder.seq + 1) % 256
        if self._queued_bytes + len(packet) > MAX_DATAGRAM_BYTES:
            self.flush()
        self._queue.append(packet)
        self._queued_bytes += len(packet)

    def can_send(self) -> bool:
        """Whether a packet sent now reaches anyone: a TCP server with no client connected has
        no room (SITL's UARTDriver::txspace is 0 while no client is connected)."""
        endpoint = getattr(self.endpoint, "inner", self.endpoint)
        return not isinstance(endpoint, TcpServerEndpoint) or bool(endpoint.peers())

    def send_text(self, msg: mavlink2.MAVLink_message | Outgoing, now_s: float) -> None:
        """A STATUSTEXT: sent now, or held (after any held before it) until the channel can send."""
        if self._held_texts or not self.can_send():
            self._held_texts.append((now_s, msg))
            self.release_texts(now_s)
            return
        self.send(msg)

    def release_texts(self, now_s: float) -> None:
        """Send the held STATUSTEXTs younger than ``TEXT_HOLD_S`` once the channel can send
        (a client reconnecting gets what was said in the last seconds); drop older ones."""
        while self._held_texts and now_s - self._held_texts[0][0] > TEXT_HOLD_S:
            self._held_texts.popleft()
        if not self._held_texts or not self.can_send():
            return
        while self._held_texts:
            self.send(self._held_texts.popleft()[1])

    def flush(self) -> None:
        """Hand the queued packets to the endpoint as one write (one UDP datagram).

        ArduPilot's network links do the same: a UDP datagram carries whatever the
        port's buffer holds, often several MAVLink packets, and every MAVLink parser
        reads them in turn. One send per loop instead of one per message is most of
        the simulator's speed at high speed-ups.
        """
        if self._queue:
            self.endpoint.send(b"".join(self._queue))
            self._queue.clear()
            self._queued_bytes = 0
