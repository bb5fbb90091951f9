"""One radio for the pair: a single connection carrying both vehicles' MAVLink, as at sea.

The ROV's tether ends on the boat, the boat's radio carries both vehicles to shore, and a
router on the boat (mavlink-router, BlueOS's mavlink-server) merges them onto one endpoint,
where a topside tells them apart by system id (QGroundControl and Cockpit do exactly this).

``SharedRadio`` owns that one transport (``hardware.transport``) and one reader thread. Every
frame read is parsed (framing and CRC only: no signing key is needed to route) and handed, raw,
to the port of the vehicle whose system id sent it; each port is the byte transport of one
``RadioLink``, a ``hardware.link.MavlinkLink`` like any other, so everything per vehicle (its
parser, inbound screen, signing, subscriptions, heartbeats and silence, clock) works as with
two links. Outbound frames of both links are written to the one transport under one lock.

Which system is which vehicle: the radio listens for autopilot HEARTBEATs (component 1, an
autopilot that is not MAV_AUTOPILOT_INVALID); MAV_TYPE_SURFACE_BOAT or GROUND_ROVER is the boat
("asv"), MAV_TYPE_SUBMARINE the ROV ("auv"), unless ``system_ids`` names them. What it heard is
in ``autopilots`` and ``problems()``: two vehicles claiming one id, a third autopilot, a vehicle
of neither type.

Radio-wide figures (``snapshot()``): bytes and packets each way, loss from sequence numbers
over every sender, the vehicles' round trips, a SiK radio's RADIO_STATUS if one reports, and
each vehicle's share of the bytes. Every wait is bounded; the wall clock is injected.
"""

from __future__ import annotations

import logging
import threading
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from typing import Callable, Iterable, Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.link import LinkOptions, MavlinkLink
from hardware.link_stats import LinkStats
from hardware.mavlink_parser import new_parser
from hardware.timebase import WALL, ThreadLike, Timebase
from hardware.transport import ConnectionSpec, LinkClosed, Transport, open_transport, parse_connection

log = logging.getLogger(__name__)

ROLE_TYPES = {  # the pair's roles (coralguide.vehicles.VEHICLES: hardware imports nothing of ours) by MAV_TYPE
    "asv": frozenset({mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_TYPE_GROUND_ROVER}),
    "auv": frozenset({mavlink2.MAV_TYPE_SUBMARINE}),
}
VEHICLES = tuple(ROLE_TYPES)
ROLE_WORDS = {"asv": "the boat", "auv": "the ROV"}
_NOT_A_VEHICLE = {mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_TYPE_CAMERA, mavlink2.MAV_TYPE_GIMBAL}
_PORT_QUEUE_BYTES = 1 << 20  # a port whose link stopped reading keeps at most this much (oldest dropped)


class RadioError(ValueError):
    """A radio set-up that cannot work (names the option and the fix)."""


@dataclass(frozen=True)
class RadioOptions:
    """``system_ids``: vehicles named by system id (``--asv-sysid``/``--auv-sysid``); the others are
    found by their HEARTBEAT's MAV_TYPE."""

    system_ids: Mapping[str, int] = field(default_factory=dict)
    poll_s: float = 0.005  # wall: longest a read waits before the tickers run
    reconnect_period_s: float = 0.5  # wall

    def __post_init__(self) -> None:
        for vehicle, sysid in self.system_ids.items():
            if vehicle not in VEHICLES:
                raise RadioError(f"system id for {vehicle!r}: the vehicles are asv (the boat) and auv (the ROV)")
            if not 1 <= int(sysid) <= 255:
                raise RadioError(f"--{vehicle}-sysid {sysid}: a MAVLink system id is 1-255")
        ids = [int(s) for s in self.system_ids.values()]
        if len(ids) != len(set(ids)):
            raise RadioError(f"--asv-sysid and --auv-sysid are both {ids[0]}: two vehicles on one radio need two system ids")


@dataclass
class HeardAutopilot:
    """An autopilot heard on the radio: its system id, every (MAV_TYPE, MAV_AUTOPILOT) it claimed."""

    system_id: int
    identities: set[tuple[int, int]] = field(default_factory=set)
    first_wall_s: float = 0.0

    @property
    def mav_types(self) -> set[int]:
        return {t for t, _ in self.identities}

    def describe(self) -> str:
        names = ", ".join(sorted(_type_name(t) for t in self.mav_types))
        return f"system {self.system_id} ({names})"


def _type_name(mav_type: int) -> str:
    entry = mavlink2.enums["MAV_TYPE"].get(mav_type)
    return entry.name.removeprefix("MAV_TYPE_") if entry is not None else str(mav_type)


def role_of(mav_type: int) -> str | None:
    """"asv" for a boat or rover, "auv" for a submarine, None for anything else."""
    return next((v for v, types in ROLE_TYPES.items() if mav_type in types), None)


@dataclass(frozen=True)
class RadioSnapshot:
    """The radio's figures at one moment. ``share_rx``/``share_tx``: each vehicle's fraction of the
    bytes received from / sent to the radio; ``rtt_ms``: the vehicles' round trips (TIMESYNC)."""

    connected: bool
    bytes_received: int
    bytes_sent: int
    packets_received: int
    packets_lost: int
    loss_pct: float
    bad_frames: int
    unrouted_packets: int
    share_rx: dict[str, float]
    share_tx: dict[str, float]
    rtt_ms: dict[str, float | None]
    radio_txbuf_pct: int | None  # a SiK radio's RADIO_STATUS: how much of its send buffer is free
    reconnects: int

    def describe(self) -> str:
        shares = ", ".join(f"{v} {100 * self.share_rx.get(v, 0.0):.0f}% in / {100 * self.share_tx.get(v, 0.0):.0f}% out"
                           for v in VEHICLES)
        rtt = ", ".join(f"{v} {r:.0f} ms" for v, r in self.rtt_ms.items() if r is not None) or "n/a"
        buf = f", radio buffer {self.radio_txbuf_pct}% free" if self.radio_txbuf_pct is not None else ""
        return (f"radio {'up' if self.connected else 'DOWN'}: loss {self.loss_pct:.1f}% ({self.packets_lost} of "
                f"{self.packets_received + self.packets_lost}), {self.bytes_received} B in, {self.bytes_sent} B out, RTT {rtt}{buf}; "
                f"shares {shares}")


class RadioPort:
    """One vehicle's end of the radio: the byte ``Transport`` of its ``RadioLink``."""

    def __init__(self, radio: "SharedRadio", vehicle: str) -> None:
        self.radio = radio
        self.vehicle = vehicle
        self.spec = radio.spec
        self._chunks: deque[bytes] = deque()
        self._queued = 0
        self._cond = radio.timebase.Condition()
        self.dropped_bytes = 0
        self._closed = False

    def push(self, frame: bytes) -> None:
        with self._cond:
            self._chunks.append(frame)
            self._queued += len(frame)
            while self._queued > _PORT_QUEUE_BYTES and self._chunks:
                old = self._chunks.popleft()
                self._queued -= len(old)
                self.dropped_bytes += len(old)
            self._cond.notify()

    def recv(self, timeout_s: float) -> bytes:
        if not self.radio.connected or self._closed:
            raise LinkClosed(f"{self.spec.text}: the radio is down")
        with self._cond:
            if not self._chunks:
                self._cond.wait(timeout=max(0.0, timeout_s))
            data = b"".join(self._chunks)
            self._chunks.clear()
            self._queued = 0
        return data

    def write(self, data: bytes) -> None:
        self.radio.write(self.vehicle, data)

    def reopen(self) -> bool:
        return self.radio.connected and not self._closed

    def close(self) -> None:
        self._closed = True


class SharedRadio:
    """One connection carrying both vehicles (see the module docstring)."""

    def __init__(self, connection: str | ConnectionSpec, options: RadioOptions = RadioOptions(), *,
                 timebase: Timebase = WALL,
                 transport_factory: Callable[[ConnectionSpec], Transport] = open_transport) -> None:
        self.spec = parse_connection(connection) if isinstance(connection, str) else connection
        self.options = options
        self.timebase = timebase
        self._wall = timebase.monotonic
        self._factory = transport_factory
        self._transport: Transport | None = None
        self._connected = False
        self._next_open_wall_s = 0.0
        self._parser = new_parser(0, 0)  # routes only: no key, so signed frames pass unchecked to the links
        self._write_lock = threading.Lock()
        self._lock = threading.Lock()
        self.ports = {v: RadioPort(self, v) for v in VEHICLES}
        self._routes: dict[int, str] = {int(s): v for v, s in options.system_ids.items()}
        self.autopilots: dict[int, HeardAutopilot] = {}
        self.stats = LinkStats()  # radio-wide: bytes, loss over every sender's sequence numbers
        self.rx_bytes_by_vehicle: Counter[str] = Counter()
        self.tx_bytes_by_vehicle: Counter[str] = Counter()
        self.unrouted = 0
        self.radio_txbuf_pct: int | None = None
        self.links: dict[str, MavlinkLink] = {}
        self._tickers: list[Callable[[float], None]] = []
        self._listeners: list[Callable[[str, str], None]] = []
        self._stop = timebase.Event()
        self._thread: ThreadLike | None = None
        self._reader_ident: int | None = None

    # ------------------------------------------------------------------ set-up

    def link(self, vehicle: str, options: LinkOptions = LinkOptions()) -> "RadioLink":
        """The ``MavlinkLink`` of ``vehicle`` over this radio (one per vehicle)."""
        if vehicle not in VEHICLES:
            raise RadioError(f"{vehicle!r}: the vehicles are asv and auv")
        if vehicle in self.links:
            raise RadioError(f"{vehicle}: already has its link on this radio")
        fixed = self.options.system_ids.get(vehicle)
        if fixed is not None:
            options = replace(options, expected_system_id=int(fixed))
        link = RadioLink(self, vehicle, options)
        self.links[vehicle] = link
        return link

    def start(self) -> "SharedRadio":
        if self._thread is not None:
            return self
        self._open()
        self._thread = self.timebase.Thread(self._run, "mavlink-radio")
        self._thread.start()
        return self

    def close(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        for port in self.ports.values():
            port.close()
        if self._thread is not None and threading.get_ident() != self._reader_ident:
            self._thread.join(timeout=timeout_s)
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        self._connected = False

    def add_ticker(self, ticker: Callable[[float], None]) -> None:
        """``ticker(wall_s)`` on every pass of the radio's reader (at least every ``poll_s``)."""
        self._tickers.append(ticker)

    def on_report(self, listener: Callable[[str, str], None]) -> None:
        """``listener(kind, text)`` for what the radio says about itself (lost, restored, a third autopilot)."""
        self._listeners.append(listener)

    # ------------------------------------------------------------------ state

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def wall_clock(self) -> Callable[[], float]:
        return self._wall

    def system_id_of(self, vehicle: str) -> int | None:
        with self._lock:
            return next((s for s, v in self._routes.items() if v == vehicle), None)

    def problems(self) -> list[str]:
        """What makes this radio unusable for the pair, each with the fix (empty: none)."""
        out = []
        with self._lock:
            heard = {s: HeardAutopilot(a.system_id, set(a.identities), a.first_wall_s) for s, a in self.autopilots.items()}
            routes = dict(self._routes)
        for sysid, ap in sorted(heard.items()):
            if len(ap.identities) > 1:
                out.append(f"two vehicles claim system id {sysid} ({', '.join(sorted(_type_name(t) for t in ap.mav_types))}) on "
                           f"{self.spec.text}: give one another id (MAV_SYSID, or SYSID_THISMAV before ArduPilot 4.7) and reboot it")
            elif sysid not in routes:
                what = ("an autopilot that is neither a boat nor a submarine" if all(role_of(t) is None for t in ap.mav_types)
                        else "a third autopilot")
                named = " or ".join(f"--{v}-sysid" for v in VEHICLES if v not in routes.values()) or "--asv-sysid/--auv-sysid"
                out.append(f"{what}, {ap.describe()}, is on {self.spec.text} besides "
                           + (", ".join(f"{v} {s}" for s, v in sorted(routes.items())) or "nobody else")
                           + f": switch it off or route it elsewhere, or name the vehicles with {named}")
        return out

    def snapshot(self) -> RadioSnapshot:
        received, lost = self.stats.loss_of(None)
        total = received + lost
        rx_total = sum(self.rx_bytes_by_vehicle.values()) or 1
        tx_total = sum(self.tx_bytes_by_vehicle.values()) or 1
        return RadioSnapshot(
            connected=self._connected, bytes_received=self.stats.bytes_received, bytes_sent=self.stats.bytes_sent,
            packets_received=received, packets_lost=lost, loss_pct=100.0 * lost / total if total else 0.0,
            bad_frames=self.stats.bad_frames, unrouted_packets=self.unrouted,
            share_rx={v: self.rx_bytes_by_vehicle[v] / rx_total for v in VEHICLES},
            share_tx={v: self.tx_bytes_by_vehicle[v] / tx_total for v in VEHICLES},
            rtt_ms={v: link.stats.rtt_ms for v, link in self.links.items()},
            radio_txbuf_pct=self.radio_txbuf_pct, reconnects=self.stats.reconnects,
        )

    # ------------------------------------------------------------------ writing (any thread)

    def write(self, vehicle: str, data: bytes) -> None:
        with self._write_lock:
            transport = self._transport
            if transport is None or not self._connected:
                raise LinkClosed(f"{self.spec.text}: the radio is down")
            try:
                transport.write(data)
            except LinkClosed as exc:
                self._lost(str(exc))
                raise
            self.stats.bytes_sent += len(data)
            self.stats.packets_sent += 1
            self.tx_bytes_by_vehicle[vehicle] += len(data)

    # ------------------------------------------------------------------ the reader thread

    def _say(self, kind: str, text: str) -> None:
        log.info("radio: %s", text)
        for listener in list(self._listeners):
            try:
                listener(kind, text)
            except Exception:  # noqa: BLE001
                log.exception("radio listener failed")

    def _open(self) -> None:
        try:
            self._transport = self._factory(self.spec)
        except OSError as exc:
            self._transport = None
            self._next_open_wall_s = self._wall() + self.options.reconnect_period_s
            log.debug("radio: cannot open %s yet: %s", self.spec.text, exc)
            return
        self._connected = True

    def _lost(self, why: str) -> None:
        if self._connected:
            self._connected = False
            self._say("lost", f"radio {self.spec.text} lost ({why}): both vehicles unreachable")
        self._next_open_wall_s = self._wall() + self.options.reconnect_period_s

    def _run(self) -> None:
        self._reader_ident = threading.get_ident()
        while not self._stop.is_set():
            transport = self._transport
            if transport is None or not self._connected:
                now = self._wall()
                if now >= self._next_open_wall_s:
                    if transport is None:
                        self._open()
                    elif transport.reopen():
                        self._connected = True
                        self.stats.reconnects += 1
                        self._say("restored", f"radio {self.spec.text} reconnected")
                    else:
                        self._next_open_wall_s = now + self.options.reconnect_period_s
                self._stop.wait(self.options.poll_s * 4)
                self._tick()
                continue
            try:
                data = transport.recv(self.options.poll_s)
            except LinkClosed as exc:
                self._lost(str(exc))
                continue
            except OSError as exc:
                log.warning("radio: read failed: %s", exc)
                data = b""
            if data:
                self.feed(data)
            self._tick()

    def _tick(self) -> None:
        now = self._wall()
        for ticker in list(self._tickers):
            try:
                ticker(now)
            except Exception:  # noqa: BLE001
                log.exception("radio ticker failed")

    def feed(self, data: bytes) -> None:
        """Route ``data`` as if the transport had just delivered it (the reader does this; tests)."""
        self.stats.bytes_received += len(data)
        try:
            messages = self._parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - a hostile byte stream must never stop the radio
            self._parser.buf, self._parser.buf_index = bytearray(), 0
            self.stats.bad_frames += 1
            return
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                self.stats.bad_frames += 1
                continue
            self._route(msg)

    def _route(self, msg: mavlink2.MAVLink_message) -> None:
        system, component = msg.get_srcSystem(), msg.get_srcComponent()
        self.stats.count_sequence(system, component, msg.get_seq())
        msg_type = msg.get_type()
        if msg_type == "HEARTBEAT":
            self._on_heartbeat(msg, system, component)
        elif msg_type == "RADIO_STATUS":
            self.radio_txbuf_pct = int(msg.txbuf)
        vehicle = self._routes.get(system)
        raw = bytes(msg.get_msgbuf())
        if vehicle is None:
            self.unrouted += 1
            return
        self.rx_bytes_by_vehicle[vehicle] += len(raw)
        self.ports[vehicle].push(raw)

    def _on_heartbeat(self, msg: mavlink2.MAVLink_message, system: int, component: int) -> None:
        if msg.type in _NOT_A_VEHICLE or msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
            return
        if component != mavlink2.MAV_COMP_ID_AUTOPILOT1 and msg.autopilot != mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return
        identity = (int(msg.type), int(msg.autopilot))
        new = False
        with self._lock:
            heard = self.autopilots.get(system)
            if heard is None:
                heard = self.autopilots[system] = HeardAutopilot(system, first_wall_s=self._wall())
                new = True
            claimed = identity not in heard.identities and bool(heard.identities)
            heard.identities.add(identity)
            if system not in self._routes:
                role = role_of(identity[0])
                if role is not None and role not in self._routes.values():
                    self._routes[system] = role
                    self._say("assigned", f"radio: {ROLE_WORDS[role]} ({role}) is system {system} ({_type_name(identity[0])})")
                    return
        if new and system not in self._routes:
            self._say("foreign_autopilot", f"radio: {heard.describe()} is on {self.spec.text} and is not one of the pair")
        elif claimed:
            self._say("conflict", f"radio: system {system} is claimed by two vehicles ({', '.join(sorted(map(_type_name, heard.mav_types)))})")


class RadioLink(MavlinkLink):
    """One vehicle's ``MavlinkLink`` over a ``SharedRadio``: its transport is the radio's port for it."""

    def __init__(self, radio: SharedRadio, vehicle: str, options: LinkOptions) -> None:
        self.radio = radio
        super().__init__(radio.spec, name=vehicle, options=options, timebase=radio.timebase, transport_factory=self._port)

    def _port(self, _spec: ConnectionSpec) -> Transport:
        if not self.radio.connected:
            raise OSError(f"the radio {self.radio.spec.text} is not open yet")
        return self.radio.ports[self.name]


def radio_of(links: Iterable[object]) -> SharedRadio | None:
    """The one radio these links share, or None when they are separate links."""
    radios = {id(r): r for r in (getattr(link, "radio", None) for link in links) if r is not None}
    return next(iter(radios.values())) if len(radios) == 1 else None
