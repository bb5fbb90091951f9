"""Impaired links: packet loss, delay and jitter, duplication, reordering, bit corruption and a
bandwidth cap between a simulated vehicle and whoever talks to it, both directions, seeded.

A link is written ``loss=0.2,delay=0.1,jitter=0.05,dup=0.01,reorder=0.01,corrupt=0.001,rate=57600``
(any subset, any order; ``coralguide sitl --link [VEHICLE:]SPEC``):

=============  ===============================================================================
``loss``       probability a MAVLink packet is lost (``0.2`` or ``20%``)
``delay``      one-way latency, simulated seconds (``0.1`` or ``100ms``)
``jitter``     the latency varies uniformly within ``delay ± jitter``; packets keep their order
``dup``        probability a packet arrives twice
``reorder``    probability a packet is held back behind the ones sent after it
``corrupt``    probability one bit of a packet is flipped (the receiver's CRC then drops it)
``rate``       a serial radio's cap in baud (10 bits a byte: 57600 carries 5760 bytes/s); packets
               queue behind each other and one that would wait more than ``buffer`` is dropped
``buffer``     how long the radio's buffer holds packets at ``rate``, seconds (default 1)
=============  ===============================================================================

Times and rates are **simulated** time: a run at ``--speedup K`` sees the same link as at 1x (a
57 600 baud radio carries 5760 bytes per simulated second). Each direction has its own queue and
its own random stream, seeded from the simulator's seed, the vehicle and the endpoint.

``ImpairedEndpoint`` wraps an endpoint (``sitl.mavlink.endpoint``) and is one itself: packets the
vehicle sends are split into MAVLink frames and each frame is impaired on its way out; messages
received are impaired on their way in (a corrupted one is re-parsed from its flipped bytes, so it
arrives only if the CRC lets it through). Held packets are released when the autopilot next polls
or sends (every control tick). ``stats`` counts everything per direction.
"""

from __future__ import annotations

import heapq
import random
import re
from dataclasses import asdict, dataclass, field, fields
from typing import Callable, Mapping, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.vehicles import ROV_FIRST
from sitl.mavlink.endpoint import Peer, SigningConfig, TcpServerEndpoint, UdpEndpoint

BITS_PER_BYTE = 10  # start + 8 data + stop bits on a serial radio
_STX_V2, _STX_V1 = 0xFD, 0xFE
_SIGNATURE_LEN = 13
_REORDER_HOLD_S = 0.05  # a reordered packet arrives at least this much later than it would have


@dataclass(frozen=True)
class LinkImpairment:
    """What a link does to the packets crossing it (see the module docstring for each field)."""

    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    rate_baud: float | None = None
    buffer_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("loss", "dup", "reorder", "corrupt"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name}={value:g}: a probability between 0 and 1 (or a percentage, e.g. 20%)")
        if self.delay_s < 0 or self.jitter_s < 0 or self.buffer_s <= 0:
            raise ValueError("delay and jitter must be 0 or more and buffer positive (seconds, or e.g. 100ms)")
        if self.jitter_s > self.delay_s:
            raise ValueError(f"jitter={self.jitter_s:g} s is more than delay={self.delay_s:g} s: the latency would go below 0")
        if self.rate_baud is not None and self.rate_baud <= 0:
            raise ValueError(f"rate={self.rate_baud:g}: a positive baud rate, e.g. 57600")

    @property
    def bytes_per_s(self) -> float | None:
        """What the cap carries per simulated second (None: no cap)."""
        return None if self.rate_baud is None else self.rate_baud / BITS_PER_BYTE

    @property
    def is_clean(self) -> bool:
        return self == LinkImpairment()

    def describe(self) -> str:
        parts = []
        if self.loss:
            parts.append(f"loss {self.loss:.0%}")
        if self.delay_s:
            parts.append(f"delay {self.delay_s * 1000:g} ms" + (f" ± {self.jitter_s * 1000:g} ms" if self.jitter_s else ""))
        for name in ("dup", "reorder", "corrupt"):
            if getattr(self, name):
                parts.append(f"{name} {getattr(self, name):g}")
        if self.rate_baud is not None:
            parts.append(f"{self.rate_baud:g} baud ({self.bytes_per_s:g} B/s, {self.buffer_s:g} s buffer)")
        return ", ".join(parts) or "clean"


_KEYS = {"loss": "loss", "delay": "delay_s", "jitter": "jitter_s", "dup": "dup", "reorder": "reorder",
         "corrupt": "corrupt", "rate": "rate_baud", "buffer": "buffer_s"}  # fmt: skip
_NUMBER = re.compile(r"^(?P<value>[0-9]*\.?[0-9]+(?:e-?[0-9]+)?)(?P<unit>%|ms|s|k)?$")


def parse_impairment(text: str, *, source: str = "--link") -> LinkImpairment:
    """``loss=0.2,delay=0.1,...`` -> a ``LinkImpairment``; ValueError naming ``source`` and the fix."""
    where = f"{source} {text!r}"
    values: dict[str, float] = {}
    for item in (p.strip() for p in text.split(",")):
        if not item:
            continue
        key, sep, raw = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in _KEYS:
            raise ValueError(f"{where}: {item!r} is not KEY=VALUE with KEY one of {', '.join(_KEYS)}")
        found = _NUMBER.match(raw.strip().lower())
        if not found:
            raise ValueError(f"{where}: {key}={raw!r} is not a number (e.g. loss=0.2 or 20%, delay=0.1 or 100ms, rate=57600)")
        value, unit = float(found["value"]), found["unit"]
        if unit == "%":
            value /= 100.0
        elif unit == "ms":
            value /= 1000.0
        elif unit == "k":
            value *= 1000.0
        if unit in ("ms", "s") and key not in ("delay", "jitter", "buffer"):
            raise ValueError(f"{where}: {key} takes no time unit")
        if key in values:
            raise ValueError(f"{where}: {key} given twice")
        values[key] = value
    try:
        return LinkImpairment(**{_KEYS[k]: v for k, v in values.items()})
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def parse_links(texts: Sequence[str] | None, *, source: str = "--link") -> dict[str, LinkImpairment]:
    """Every ``[VEHICLE:]SPEC`` given -> the impairment of each vehicle (a spec without a vehicle is
    both vehicles'; one naming a vehicle replaces it for that vehicle)."""
    both: LinkImpairment | None = None
    named: dict[str, LinkImpairment] = {}
    for text in texts or ():
        head, sep, rest = text.partition(":")
        vehicle = head.strip().lower() if sep else None
        if vehicle is not None and vehicle not in ROV_FIRST:
            raise ValueError(f"{source} {text!r}: vehicle {head!r} is not auv (the ROV) or asv (the boat)")
        impairment = parse_impairment(rest if vehicle else text, source=source)
        if vehicle is None:
            if both is not None:
                raise ValueError(f"{source} {text!r}: a link for both vehicles is given twice; combine them in one spec")
            both = impairment
        elif vehicle in named:
            raise ValueError(f"{source} {text!r}: {vehicle}'s link is given twice; combine them in one spec")
        else:
            named[vehicle] = impairment
    out = {v: named.get(v, both) for v in ROV_FIRST}
    return {v: imp for v, imp in out.items() if imp is not None and not imp.is_clean}


# ---------------------------------------------------------------------------- the model


@dataclass
class DirectionStats:
    """Counters of one direction of one link (``up``: to the vehicle, ``down``: from it)."""

    packets: int = 0
    bytes: int = 0
    lost: int = 0
    overflowed: int = 0
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0
    delivered: int = 0
    delivered_bytes: int = 0
    max_backlog_s: float = 0.0  # the longest a packet waited for the cap
    max_held: int = 0  # the most packets in flight at once

    def add(self, other: "DirectionStats") -> "DirectionStats":
        merged = DirectionStats()
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            setattr(merged, f.name, max(a, b) if f.name.startswith("max_") else a + b)
        return merged

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass
class _Direction:
    """One direction's queueing model: loss, duplication, the cap's serialisation, latency."""

    impairment: LinkImpairment
    rng: random.Random
    stats: DirectionStats = field(default_factory=DirectionStats)
    _free_at_s: float = 0.0
    _last_due_s: float = 0.0

    def admit(self, size: int, now_s: float) -> list[tuple[float, bool]]:
        """When each copy of a packet of ``size`` bytes sent at ``now_s`` arrives, and whether it
        is corrupted; an empty list if it is lost."""
        imp, rng, st = self.impairment, self.rng, self.stats
        st.packets += 1
        st.bytes += size
        if imp.loss and rng.random() < imp.loss:
            st.lost += 1
            return []
        copies = 1
        if imp.dup and rng.random() < imp.dup:
            copies = 2
            st.duplicated += 1
        out = []
        for _ in range(copies):
            ready = now_s
            if imp.rate_baud is not None:
                start = max(now_s, self._free_at_s)
                if start - now_s > imp.buffer_s:
                    st.overflowed += 1
                    continue
                self._free_at_s = start + size * BITS_PER_BYTE / imp.rate_baud
                ready = self._free_at_s
                st.max_backlog_s = max(st.max_backlog_s, ready - now_s)
            latency = imp.delay_s + (rng.uniform(-imp.jitter_s, imp.jitter_s) if imp.jitter_s else 0.0)
            due = ready + max(0.0, latency)
            if imp.reorder and rng.random() < imp.reorder:
                st.reordered += 1
                due += max(2.0 * imp.jitter_s, _REORDER_HOLD_S)  # overtaken; the others do not wait for it
            else:
                due = max(due, self._last_due_s)  # a radio keeps its packets in order
                self._last_due_s = due
            corrupt = bool(imp.corrupt) and rng.random() < imp.corrupt
            st.corrupted += corrupt
            out.append((due, corrupt))
        return out

    def flip_bit(self, packet: bytes) -> bytes:
        """``packet`` with one random bit flipped."""
        data = bytearray(packet)
        bit = self.rng.randrange(len(data) * 8)
        data[bit // 8] ^= 1 << (bit % 8)
        return bytes(data)


def split_frames(data: bytes) -> list[bytes]:
    """The MAVLink frames in ``data`` (v1 and v2, signed or not); bytes that do not start a frame
    are kept as one trailing piece."""
    frames, i, n = [], 0, len(data)
    while i < n:
        stx = data[i]
        if stx == _STX_V2 and i + 10 <= n:
            length = 12 + data[i + 1] + (_SIGNATURE_LEN if data[i + 2] & 0x01 else 0)
        elif stx == _STX_V1 and i + 6 <= n:
            length = 8 + data[i + 1]
        else:
            frames.append(data[i:])
            break
        frames.append(data[i:i + length])
        i += length
    return frames


class ImpairedEndpoint:
    """``inner`` behind an impaired link (see the module docstring); a ``MavlinkEndpoint`` itself.

    ``clock()`` is the simulated time [s]; ``seed`` fixes both directions' random streams.
    """

    def __init__(self, inner: UdpEndpoint | TcpServerEndpoint, impairment: LinkImpairment, *,
                 clock: Callable[[], float], seed: int = 0, _directions: tuple[_Direction, _Direction] | None = None) -> None:
        self._inner = inner
        self.impairment = impairment
        self._clock = clock
        if _directions is None:
            base = random.Random(seed)
            _directions = (_Direction(impairment, random.Random(base.getrandbits(64))),
                           _Direction(impairment, random.Random(base.getrandbits(64))))
        self._up, self._down = _directions
        self._held_in: list[tuple[float, int, Peer, mavlink2.MAVLink_message]] = []
        self._held_out: list[tuple[float, int, bytes]] = []
        self._order = 0
        self._signed = False
        self._scratch = mavlink2.MAVLink(None, 0, 0)
        self._scratch.robust_parsing = True

    # ------------------------------------------------------------------ MavlinkEndpoint

    @property
    def port(self) -> int:
        return self._inner.port

    @property
    def client_url(self) -> str:
        return self._inner.client_url

    @property
    def inner(self) -> UdpEndpoint | TcpServerEndpoint:
        return self._inner

    def peers(self) -> list[Peer]:
        return self._inner.peers()

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        now = self._clock()
        self._release_out(now)
        for peer, msg in self._inner.receive():
            raw = bytes(msg.get_msgbuf())
            for due, corrupt in self._up.admit(len(raw), now):
                got = self._reparse(self._up.flip_bit(raw)) if corrupt else msg
                if got is not None:
                    self._order += 1
                    heapq.heappush(self._held_in, (due, self._order, peer, got))
        self._up.stats.max_held = max(self._up.stats.max_held, len(self._held_in))
        out = []
        while self._held_in and self._held_in[0][0] <= now + 1e-9:
            _, _, peer, msg = heapq.heappop(self._held_in)
            self._up.stats.delivered += 1
            self._up.stats.delivered_bytes += len(msg.get_msgbuf())
            out.append((peer, msg))
        return out

    def send(self, packet: bytes) -> None:
        now = self._clock()
        for frame in split_frames(packet):
            for due, corrupt in self._down.admit(len(frame), now):
                self._order += 1
                heapq.heappush(self._held_out, (due, self._order, self._down.flip_bit(frame) if corrupt else frame))
        self._down.stats.max_held = max(self._down.stats.max_held, len(self._held_out))
        self._release_out(now)

    def set_signing(self, config: SigningConfig) -> None:
        self._signed = config.secret_key is not None
        self._inner.set_signing(config)

    def close(self) -> None:
        self._held_in.clear()
        self._held_out.clear()
        self._inner.close()

    def reopened(self, port: int) -> "ImpairedEndpoint":
        """The same link (statistics and random streams go on) in front of ``inner`` reopened."""
        return ImpairedEndpoint(self._inner.reopened(port), self.impairment, clock=self._clock, _directions=(self._up, self._down))

    # ------------------------------------------------------------------ statistics

    @property
    def stats(self) -> dict[str, DirectionStats]:
        """``{"up": to the vehicle, "down": from the vehicle}``."""
        return {"up": self._up.stats, "down": self._down.stats}

    # ------------------------------------------------------------------ internals

    def _release_out(self, now_s: float) -> None:
        due = []
        while self._held_out and self._held_out[0][0] <= now_s + 1e-9:
            due.append(heapq.heappop(self._held_out)[2])
        if due:
            self._down.stats.delivered += len(due)
            self._down.stats.delivered_bytes += sum(len(d) for d in due)
            self._inner.send(b"".join(due))

    def _reparse(self, data: bytes) -> mavlink2.MAVLink_message | None:
        """What a receiver makes of a corrupted frame: usually nothing (the CRC fails)."""
        if self._signed and len(data) > _SIGNATURE_LEN and data[0] == _STX_V2 and data[2] & 0x01:
            return None  # signed: a flipped bit anywhere fails the CRC or the signature
        try:
            messages = self._scratch.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - corrupted bytes may trip the parser in any way
            messages = []
        self._scratch.buf, self._scratch.buf_index = bytearray(), 0
        good = [m for m in messages if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN_")]
        return good[0] if good else None


def link_stats(endpoints: Mapping[str, Sequence[object]]) -> dict[str, dict[str, dict[str, float]]]:
    """Per vehicle with an impaired link, its ``up``/``down`` counters summed over its endpoints."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for vehicle, eps in endpoints.items():
        merged: dict[str, DirectionStats] = {}
        for e in eps:
            inner = getattr(e, "inner", None)
            impaired = e if isinstance(e, ImpairedEndpoint) else inner if isinstance(inner, ImpairedEndpoint) else None
            if impaired is None:
                continue
            for direction, st in impaired.stats.items():
                merged[direction] = merged[direction].add(st) if direction in merged else st.add(DirectionStats())
        if merged:
            out[vehicle] = {d: st.to_dict() for d, st in merged.items()}
    return out
