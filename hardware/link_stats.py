"""What a link can tell about its own health: bytes, packet loss, heartbeat age, round trip.

Packet loss is counted from MAVLink sequence numbers, per sending (system, component):
each sender numbers its packets 0..255 and wraps, so a gap of ``g`` between two
consecutive numbers means ``g - 1`` lost packets. A jump backwards of more than half the
range is taken as the next lap, a small one as a duplicate or reordered packet (counted
apart, never as loss).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class _SenderSeq:
    last: int
    received: int = 1
    lost: int = 0
    duplicates: int = 0


@dataclass(frozen=True)
class LinkStatsSnapshot:
    """A copy of a link's counters at one moment (wall-clock ages in seconds)."""

    connected: bool
    heartbeat_age_s: float | None
    packets_received: int
    packets_lost: int
    loss_pct: float
    bytes_received: int
    bytes_sent: int
    packets_sent: int
    bad_frames: int
    unsigned_rejected: int
    rtt_ms: float | None
    reconnects: int
    dropped_by_subscribers: int
    refused: int = 0  # messages a send guard kept from being sent
    screened: dict[str, int] | None = None  # inbound messages dropped by the link's screen, by reason (hardware.inbound)


@dataclass
class LinkStats:
    """Counters one link updates as it runs (one writer: the link's thread)."""

    bytes_received: int = 0
    bytes_sent: int = 0
    packets_sent: int = 0
    bad_frames: int = 0
    unsigned_rejected: int = 0
    reconnects: int = 0
    refused: int = 0
    rtt_ms: float | None = None
    last_heartbeat_wall_s: float | None = None
    _senders: dict[tuple[int, int], _SenderSeq] = field(default_factory=dict)

    def count_sequence(self, system_id: int, component_id: int, seq: int) -> None:
        """Account for one received packet's sequence number."""
        key = (system_id, component_id)
        sender = self._senders.get(key)
        if sender is None:
            self._senders[key] = _SenderSeq(seq)
            return
        gap = (seq - sender.last) % 256
        if gap == 0 or gap > 128:
            sender.duplicates += 1  # same number again, or an old packet arriving late
            return
        sender.lost += gap - 1
        sender.received += 1
        sender.last = seq

    def loss_of(self, system_id: int | None) -> tuple[int, int]:
        """(received, lost) over every component of ``system_id`` (all systems if None)."""
        received = lost = 0
        for (sysid, _), sender in self._senders.items():
            if system_id is None or sysid == system_id:
                received += sender.received
                lost += sender.lost
        return received, lost

    def snapshot(self, *, connected: bool, now_wall_s: float, system_id: int | None, dropped: int,
                 screened: dict[str, int] | None = None) -> LinkStatsSnapshot:
        """The counters now; loss and heartbeat age are about ``system_id`` (the vehicle)."""
        received, lost = self.loss_of(system_id)
        total = received + lost
        age = None if self.last_heartbeat_wall_s is None else max(0.0, now_wall_s - self.last_heartbeat_wall_s)
        return LinkStatsSnapshot(
            connected=connected,
            heartbeat_age_s=age,
            packets_received=received,
            packets_lost=lost,
            loss_pct=100.0 * lost / total if total else 0.0,
            bytes_received=self.bytes_received,
            bytes_sent=self.bytes_sent,
            packets_sent=self.packets_sent,
            bad_frames=self.bad_frames,
            unsigned_rejected=self.unsigned_rejected,
            rtt_ms=self.rtt_ms,
            reconnects=self.reconnects,
            dropped_by_subscribers=dropped,
            refused=self.refused,
            screened=screened,
        )
