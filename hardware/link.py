"""One MAVLink link to one vehicle, as a ground station holds it (pymavlink underneath).

``MavlinkLink`` owns a byte transport (``hardware.transport``) and a thread that reads,
parses (pymavlink's MAVLink2 parser, robust mode), and hands each message to the
subscriptions that asked for its type. On the same thread it sends the GCS heartbeat
every ``heartbeat_period_s`` of **vehicle** time (so that a simulator at a speed-up
still sees one per simulated second), runs the periodic senders others register (the
ROV's pilot input) and the tickers (command time-outs), probes the round trip with
TIMESYNC, and reconnects a TCP link that dropped. Subscriptions survive reconnects.

Which messages belong to the vehicle: the link learns the vehicle's system id from the
first HEARTBEAT of an autopilot component (component 1, or any ArduPilot autopilot) —
not from BlueOS's mavlink2rest, cameras or other ground stations that share the
network or the system id — unless ``expected_system_id`` fixes it. Messages of other
systems reach only subscriptions that ask for them; another autopilot heard on the same
link is reported once per system id.

Every wait is bounded; nothing here reads a global clock: clocks, waits and the reader thread come from
the injected ``timebase`` (``hardware.timebase``: the computer's, or a virtual-time flight's); ``send`` may be
called from any thread.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Callable, Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.clock import VehicleClock
from hardware.inbound import InboundScreen
from hardware.link_stats import LinkStats, LinkStatsSnapshot
from hardware.mavlink_parser import new_parser
from hardware.signing import SigningKey, signing_timestamp
from hardware.subscription import MessageCallback, Subscription
from hardware.timebase import WALL, ThreadLike, Timebase
from hardware.transport import ConnectionSpec, LinkClosed, Transport, open_transport, parse_connection

log = logging.getLogger(__name__)

AUTOPILOT_COMPONENT_ID = mavlink2.MAV_COMP_ID_AUTOPILOT1
DEFAULT_GCS_SYSTEM_ID = 255  # what MAV_GCS_SYSID / SYSID_MYGCS expects by default
DEFAULT_GCS_COMPONENT_ID = mavlink2.MAV_COMP_ID_MISSIONPLANNER
MSG_ID_RADIO_STATUS = mavlink2.MAVLINK_MSG_ID_RADIO_STATUS
_NOT_A_VEHICLE = {mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_TYPE_CAMERA, mavlink2.MAV_TYPE_GIMBAL}

TapCallback = Callable[[str, bytes, "mavlink2.MAVLink_message | None", int], None]
SendGuard = Callable[[mavlink2.MAVLink_message], "str | None"]  # why a message must not be sent, or None


@dataclass(frozen=True)
class LinkOptions:
    """How a link behaves. Periods marked *vehicle* are in vehicle seconds (its clock)."""

    gcs_system_id: int = DEFAULT_GCS_SYSTEM_ID
    gcs_component_id: int = DEFAULT_GCS_COMPONENT_ID
    expected_system_id: int | None = None
    heartbeat_period_s: float = 1.0  # vehicle
    silence_timeout_s: float = 3.0  # vehicle: nothing heard this long -> the link is lost ...
    silence_min_wall_s: float = 0.5  # ... and this long in wall time (a simulator at 20x is not lost in 0.15 s)
    reconnect_period_s: float = 0.5  # wall
    timesync_period_s: float = 2.0  # wall
    poll_s: float = 0.005  # wall: longest a read waits before the periodic work runs
    # Wall seconds the reader may fall behind (this process stalled: a busy host, a long garbage
    # collection) before silence is counted only up to its last look, and after which the
    # reader itself is taken as stuck and silence counts to now.
    reader_behind_s: float = 0.1
    reader_stuck_s: float = 2.0
    reader_stall_report_s: float = 0.5  # a pass this late is reported (a "stalled" event)
    subscription_maxlen: int = 512


@dataclass(frozen=True)
class LinkEvent:
    """Something that happened to the link: ``kind`` is connected, lost, restored,
    reconnected, reboot, foreign_autopilot, dropped (the inbound screen's report) or stalled
    (this process did not read for a while); ``wall_s`` when."""

    kind: str
    text: str
    wall_s: float
    system_id: int | None = None


class _Periodic:
    def __init__(self, name: str, period_s: float, build: Callable[[], mavlink2.MAVLink_message | None]) -> None:
        self.name = name
        self.period_s = period_s
        self.build = build
        self.next_vehicle_s: float | None = None
        self.next_wall_s: float = 0.0


class MavlinkLink:
    """A ground station's link to one vehicle over one connection string."""

    def __init__(self, connection: str | ConnectionSpec, *, name: str = "vehicle", options: LinkOptions = LinkOptions(),
                 timebase: Timebase = WALL, transport_factory: Callable[[ConnectionSpec], Transport] = open_transport) -> None:
        self.spec = parse_connection(connection) if isinstance(connection, str) else connection
        self.name = name
        self.options = options
        self._timebase = timebase
        self._wall = wall_clock = timebase.monotonic
        self._transport_factory = transport_factory
        self._transport: Transport | None = None
        self.clock = VehicleClock(wall_clock)
        self.stats = LinkStats()
        self._rx = self._new_parser()
        self._tx = self._new_parser()
        self._tx.file = self  # pymavlink's send() writes the packed frame here
        self._tx_lock = threading.Lock()
        self._last_tx_frame = b""
        self._subscriptions: list[Subscription] = []
        self._subs_lock = threading.Lock()
        self._taps: list[TapCallback] = []
        self._event_callbacks: list[Callable[[LinkEvent], None]] = []
        self._reconnect_hooks: list[Callable[[], None]] = []
        self._tickers: list[Callable[[float], None]] = []
        self._periodic: list[_Periodic] = [_Periodic("heartbeat", options.heartbeat_period_s, self._gcs_heartbeat)]
        self._system_id: int | None = options.expected_system_id
        self._foreign_autopilots: set[int] = set()
        self._vehicle_type: int | None = None
        self._last_rx_wall_s: float | None = None
        self._reader_tick_wall_s: float | None = None  # the reader's last pass over the socket
        self._silent = False
        self._connected = False
        self._ever_connected = False
        self._next_reconnect_wall_s = 0.0
        self._next_timesync_wall_s = 0.0
        self._timesync_pending_ns: int | None = None
        self._stop = timebase.Event()
        self._thread: ThreadLike | None = None
        self._reader_ident: int | None = None
        self._signing_required = False
        self.screen = InboundScreen()  # what reaches the subscribers (hardware.inbound)
        self._send_guards: list[SendGuard] = []

    # ------------------------------------------------------------------ set-up

    def _new_parser(self) -> mavlink2.MAVLink:
        return new_parser(self.options.gcs_system_id, self.options.gcs_component_id)

    def start(self) -> "MavlinkLink":
        """Open the transport (or keep trying on the link's thread) and start the thread."""
        if self._thread is not None:
            return self
        self._try_open()
        self._thread = self._timebase.Thread(self._run, f"mavlink-{self.name}")
        self._thread.start()
        return self

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the thread and close the transport (idempotent)."""
        self._stop.set()
        if self._thread is not None and threading.get_ident() != self._reader_ident:
            self._thread.join(timeout=timeout_s)
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        self._connected = False

    def __enter__(self) -> "MavlinkLink":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ public state

    @property
    def system_id(self) -> int | None:
        """The vehicle's MAVLink system id (learnt from its autopilot's HEARTBEAT)."""
        return self._system_id

    @property
    def vehicle_type(self) -> int | None:
        """HEARTBEAT.type of the vehicle's autopilot (MAV_TYPE), None before the first."""
        return self._vehicle_type

    @property
    def connected(self) -> bool:
        """The transport is open and the vehicle has been heard within the silence time-out."""
        return self._connected and not self._silent and self._last_rx_wall_s is not None

    @property
    def foreign_autopilots(self) -> frozenset[int]:
        """System ids of other autopilots heard on this link."""
        return frozenset(self._foreign_autopilots)

    @property
    def wall_clock(self) -> Callable[[], float]:
        """The ground station's clock [s] (its timebase's; for bounded waits of its clients)."""
        return self._wall

    @property
    def timebase(self) -> Timebase:
        """The ground station's clocks, sleeps and waits (``hardware.timebase``): share it."""
        return self._timebase

    @property
    def last_rx_wall_s(self) -> float | None:
        return self._last_rx_wall_s

    def silence_vehicle_s(self) -> float | None:
        """How long (vehicle seconds, at the clock's rate) nothing has come from the vehicle."""
        wall = self.silence_wall_s()
        return None if wall is None else wall * self.clock.rate

    def silence_wall_s(self) -> float | None:
        """How long (wall seconds) nothing has come from the vehicle, as far as the reader has
        looked: while it is behind (this process was stalled and what arrived meanwhile waits
        unread in the socket), up to its last pass, unless it is stuck."""
        if self._last_rx_wall_s is None:
            return None
        now = self._wall()
        tick = self._reader_tick_wall_s
        if tick is not None and self.options.reader_behind_s < now - tick <= self.options.reader_stuck_s:
            now = max(tick, self._last_rx_wall_s)
        return now - self._last_rx_wall_s

    def stats_snapshot(self) -> LinkStatsSnapshot:
        with self._subs_lock:
            dropped = sum(s.dropped for s in self._subscriptions)
        return self.stats.snapshot(connected=self.connected, now_wall_s=self._wall(), system_id=self._system_id, dropped=dropped,
                                   screened=dict(self.screen.counts))

    # ------------------------------------------------------------------ subscriptions and hooks

    def subscribe(self, types: Iterable[str] | str | None = None, *, callback: MessageCallback | None = None,
                  maxlen: int | None = None, any_system: bool = False) -> Subscription:
        """Receive messages of ``types`` (names as pymavlink gives them; None: all).

        With ``callback`` only, pass ``maxlen=0`` for no queue. By default only the
        vehicle's own messages arrive; ``any_system=True`` adds everyone else's.
        """
        names = frozenset([types] if isinstance(types, str) else types) if types is not None else None
        size = self.options.subscription_maxlen if maxlen is None else maxlen
        sub = Subscription(names, size, callback, any_system, timebase=self._timebase)
        with self._subs_lock:
            self._subscriptions.append(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        sub.cancel()
        with self._subs_lock:
            if sub in self._subscriptions:
                self._subscriptions.remove(sub)

    def add_tap(self, tap: TapCallback) -> None:
        """``tap(direction, frame_bytes, msg_or_None, wall_time_ns)`` for every frame in ("rx") and out ("tx")."""
        self._taps.append(tap)

    def on_event(self, callback: Callable[[LinkEvent], None]) -> None:
        self._event_callbacks.append(callback)

    def on_reconnect(self, hook: Callable[[], None]) -> None:
        """Called on the link's thread after a reconnection, a restored silence or a reboot."""
        self._reconnect_hooks.append(hook)

    def add_ticker(self, ticker: Callable[[float], None]) -> None:
        """``ticker(wall_s)`` runs on every pass of the link's loop (at least every ``poll_s``)."""
        self._tickers.append(ticker)

    def add_periodic(self, name: str, period_vehicle_s: float, build: Callable[[], mavlink2.MAVLink_message | None]) -> None:
        """Send ``build()`` every ``period_vehicle_s`` of vehicle time (None: skip this time)."""
        self._periodic.append(_Periodic(name, period_vehicle_s, build))

    def remove_periodic(self, name: str) -> None:
        self._periodic = [p for p in self._periodic if p.name != name]

    def add_send_guard(self, guard: SendGuard) -> None:
        """``guard(msg)`` sees every message before it is sent (from any thread); a reason it returns
        refuses the message: ``send`` drops it, counts it in ``stats.refused`` and returns False."""
        self._send_guards.append(guard)

    def report(self, kind: str, text: str) -> None:
        """Tell the link's event listeners something about this link (e.g. its telemetry was slowed)."""
        self._emit(kind, text, self._system_id)

    def feed(self, data: bytes, wall_s: float | None = None) -> None:
        """Parse ``data`` as if the transport had just delivered it (replays, tests; the link's own
        thread does this for the transport)."""
        self._receive(data, self._wall() if wall_s is None else wall_s)

    # ------------------------------------------------------------------ signing

    def enable_signing(self, key: SigningKey, *, require: bool = True, link_id: int = 0) -> None:
        """Sign every frame sent from now on with ``key``; with ``require``, drop (and count)
        unsigned or wrongly signed frames from the vehicle, except RADIO_STATUS."""
        stamp = signing_timestamp(self._timebase.time())
        for mav in (self._tx, self._rx):
            mav.signing.secret_key = key.secret
            mav.signing.link_id = link_id
            mav.signing.timestamp = max(mav.signing.timestamp, stamp)
        self._tx.signing.sign_outgoing = True
        self._signing_required = require
        self._rx.signing.allow_unsigned_callback = self._accept_unsigned

    def disable_signing(self) -> None:
        for mav in (self._tx, self._rx):
            mav.signing.secret_key = None
            mav.signing.allow_unsigned_callback = None
        self._tx.signing.sign_outgoing = False
        self._signing_required = False

    def _accept_unsigned(self, _mav: mavlink2.MAVLink, msg_id: int) -> bool:
        return (not self._signing_required) or msg_id == MSG_ID_RADIO_STATUS

    @property
    def signing_counts(self) -> dict[str, int]:
        s = self._rx.signing
        return {"good": s.goodsig_count, "bad": s.badsig_count, "unsigned_accepted": s.unsigned_count, "rejected": s.reject_count}

    # ------------------------------------------------------------------ sending

    def write(self, data: bytes) -> None:  # pymavlink's ``file`` interface for the tx parser
        self._last_tx_frame = bytes(data)

    def send(self, msg: mavlink2.MAVLink_message) -> bool:
        """Pack and send one message; False if the link is down or a send guard refused it (dropped)."""
        for guard in self._send_guards:
            try:
                refusal = guard(msg)
            except Exception as exc:  # noqa: BLE001 - a guard that fails refuses: it is there for safety
                log.exception("send guard failed on %s", msg.get_type())
                refusal = f"guard failed: {exc}"
            if refusal is not None:
                self.stats.refused += 1
                return False
        with self._tx_lock:
            try:
                self._tx.send(msg)
            except Exception:  # noqa: BLE001 - a message that cannot be packed is a caller bug; never crash the link
                log.exception("cannot pack %s", msg.get_type())
                return False
            frame = self._last_tx_frame
            transport = self._transport
            if transport is None:
                return False
            try:
                transport.write(frame)
            except LinkClosed as exc:
                self._lost_transport(str(exc))
                return False
            self.stats.bytes_sent += len(frame)
            self.stats.packets_sent += 1
        if self._taps:
            self._tap("tx", frame, msg)
        return True

    def _tap(self, direction: str, frame: bytes, msg: mavlink2.MAVLink_message | None) -> None:
        now_ns = self._timebase.time_ns()
        for tap in self._taps:
            try:
                tap(direction, frame, msg, now_ns)
            except Exception:  # noqa: BLE001
                log.exception("tap failed")

    def _gcs_heartbeat(self) -> mavlink2.MAVLink_message:
        return mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, mavlink2.MAV_STATE_ACTIVE, 3)

    # ------------------------------------------------------------------ the thread

    def _emit(self, kind: str, text: str, system_id: int | None = None) -> None:
        event = LinkEvent(kind, text, self._wall(), system_id)
        log.info("%s: %s", self.name, text)
        for callback in list(self._event_callbacks):
            try:
                callback(event)
            except Exception:  # noqa: BLE001
                log.exception("link event callback failed")

    def _run_reconnect_hooks(self) -> None:
        for hook in list(self._reconnect_hooks):
            try:
                hook()
            except Exception:  # noqa: BLE001
                log.exception("reconnect hook failed")

    def _try_open(self) -> None:
        try:
            self._transport = self._transport_factory(self.spec)
        except OSError as exc:
            self._transport = None
            self._next_reconnect_wall_s = self._wall() + self.options.reconnect_period_s
            log.debug("%s: cannot open %s yet: %s", self.name, self.spec.text, exc)
            return
        self._connected = True
        if self._ever_connected:
            self.stats.reconnects += 1
            self._emit("reconnected", f"{self.name}: {self.spec.text} reconnected")
            self._run_reconnect_hooks()
        else:
            self._emit("connected", f"{self.name}: {self.spec.text} open")
        self._ever_connected = True

    def _lost_transport(self, why: str) -> None:
        if self._connected:
            self._connected = False
            self._emit("lost", f"{self.name}: connection lost ({why})", self._system_id)
        self._next_reconnect_wall_s = self._wall() + self.options.reconnect_period_s

    def _run(self) -> None:
        self._reader_ident = threading.get_ident()
        while not self._stop.is_set():
            now = self._wall()
            transport = self._transport
            if transport is None or not self._connected:
                if now >= self._next_reconnect_wall_s:
                    if transport is not None and transport.reopen():
                        self._connected = True
                        self.stats.reconnects += 1
                        self._emit("reconnected", f"{self.name}: {self.spec.text} reconnected")
                        self._run_reconnect_hooks()
                    elif transport is None:
                        self._try_open()
                    else:
                        self._next_reconnect_wall_s = now + self.options.reconnect_period_s
                self._stop.wait(self.options.poll_s * 4)
                self._housekeeping(self._wall())
                self._end_pass()
                continue
            try:
                data = transport.recv(self.options.poll_s)
            except LinkClosed as exc:
                self._lost_transport(str(exc))
                continue
            except OSError as exc:  # a socket error that is not a close: log, keep going
                log.warning("%s: read failed: %s", self.name, exc)
                data = b""
            if data:
                self._receive(data, self._wall())
            self._housekeeping(self._wall())
            self._end_pass()

    def _end_pass(self) -> None:
        """Note the reader's pass over the socket; one that comes late says this process stalled."""
        now = self._wall()
        tick = self._reader_tick_wall_s
        if tick is not None and now - tick > self.options.reader_stall_report_s:
            self._emit("stalled", f"{self.name}: this process stalled {now - tick:.1f} s (a busy host?); "
                       "what the vehicle sent meanwhile is read now, not taken for silence", self._system_id)
        self._reader_tick_wall_s = now

    def _receive(self, data: bytes, wall_s: float) -> None:
        self.stats.bytes_received += len(data)
        try:
            messages = self._rx.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - a hostile byte stream must never stop the link
            self._rx.buf = bytearray()
            self._rx.buf_index = 0
            self.stats.bad_frames += 1
            return
        for msg in messages:
            self._handle(msg, wall_s)

    def _handle(self, msg: mavlink2.MAVLink_message, wall_s: float) -> None:
        msg_type = msg.get_type()
        if msg_type == "BAD_DATA":
            self.stats.bad_frames += 1
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self.stats.unsigned_rejected += 1
            if self._taps:
                self._tap("rx", bytes(msg.data), None)
            return
        src_system, src_component = msg.get_srcSystem(), msg.get_srcComponent()
        self.stats.count_sequence(src_system, src_component, msg.get_seq())
        if self._taps:
            self._tap("rx", bytes(msg.get_msgbuf()), msg)
        if self.screen.check(msg, msg_type, self._system_id, wall_s) is not None:
            return  # received (and recorded) but not believed: counted in screen.counts, reported below
        if msg_type == "HEARTBEAT":
            self._on_heartbeat(msg, src_system, src_component, wall_s)
        own = self._system_id is not None and src_system == self._system_id
        if own:
            self._on_vehicle_message(msg, msg_type, src_component, wall_s)
        with self._subs_lock:
            subscriptions = [s for s in self._subscriptions if s.wants(msg_type) and (own or s.any_system)]
        for sub in subscriptions:
            sub.deliver(msg, wall_s)

    def _on_heartbeat(self, msg: mavlink2.MAVLink_message, src_system: int, src_component: int, wall_s: float) -> None:
        is_autopilot = msg.type not in _NOT_A_VEHICLE and msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID and (
            src_component == AUTOPILOT_COMPONENT_ID or msg.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
        )
        if not is_autopilot:
            return
        if self._system_id is None:
            self._system_id = src_system
            self._emit("connected", f"{self.name}: vehicle system {src_system} (MAV_TYPE {msg.type}) heard", src_system)
        if src_system == self._system_id:
            self.stats.last_heartbeat_wall_s = wall_s
            self._vehicle_type = msg.type
        elif src_system not in self._foreign_autopilots:
            self._foreign_autopilots.add(src_system)
            self._emit("foreign_autopilot", f"{self.name}: another autopilot (system {src_system}) is on this link", src_system)

    def _on_vehicle_message(self, msg: mavlink2.MAVLink_message, msg_type: str, src_component: int, wall_s: float) -> None:
        if self._silent:
            self._silent = False
            self._emit("restored", f"{self.name}: vehicle heard again", self._system_id)
            self._run_reconnect_hooks()
        self._last_rx_wall_s = wall_s
        if src_component == AUTOPILOT_COMPONENT_ID:
            boot_ms = getattr(msg, "time_boot_ms", None)
            if boot_ms is not None and msg_type != "TIMESYNC":
                if self.clock.observe(boot_ms / 1000.0, wall_s):
                    self._emit("reboot", f"{self.name}: the vehicle rebooted (its clock went back)", self._system_id)
                    for periodic in self._periodic:
                        periodic.next_vehicle_s = None
                    self._run_reconnect_hooks()
        if msg_type == "TIMESYNC":
            self._on_timesync(msg)

    def _on_timesync(self, msg: mavlink2.MAVLink_message) -> None:
        if msg.tc1 == 0:
            # the vehicle asks: answer with our time, echoing its own
            self.send(mavlink2.MAVLink_timesync_message(self._timebase.monotonic_ns(), msg.ts1))
        elif self._timesync_pending_ns is not None and msg.ts1 == self._timesync_pending_ns:
            self.stats.rtt_ms = (self._timebase.monotonic_ns() - msg.ts1) / 1e6
            self._timesync_pending_ns = None

    def _housekeeping(self, wall_s: float) -> None:
        vehicle_s = self.clock.now_s(wall_s)
        for periodic in list(self._periodic):
            if vehicle_s is not None:
                if periodic.next_vehicle_s is not None and periodic.next_vehicle_s > vehicle_s + periodic.period_s:
                    # The clock's estimate stepped back (its fit had overshot, as when a simulator's pace
                    # drops): do not wait for the vehicle to reach the overshoot, or its failsafes fire.
                    periodic.next_vehicle_s = vehicle_s
                due = periodic.next_vehicle_s is None or vehicle_s >= periodic.next_vehicle_s
                if due:
                    periodic.next_vehicle_s = vehicle_s + periodic.period_s
            else:  # the vehicle's clock is not known yet: fall back to wall time
                due = wall_s >= periodic.next_wall_s
                if due:
                    periodic.next_wall_s = wall_s + periodic.period_s
            if due:
                msg = periodic.build()
                if msg is not None:
                    self.send(msg)
        if self._connected and wall_s >= self._next_timesync_wall_s and self._system_id is not None:
            self._next_timesync_wall_s = wall_s + self.options.timesync_period_s
            self._timesync_pending_ns = self._timebase.monotonic_ns()
            self.send(mavlink2.MAVLink_timesync_message(0, self._timesync_pending_ns))
        silence, silence_wall = self.silence_vehicle_s(), self.silence_wall_s()
        if (silence is not None and not self._silent and silence > self.options.silence_timeout_s
                and silence_wall > self.options.silence_min_wall_s):
            self._silent = True
            self._emit("lost", f"{self.name}: nothing heard for {silence:.1f} s", self._system_id)
        line = self.screen.due_report(self.name, wall_s)
        if line is not None:
            self._emit("dropped", line, self._system_id)
        for ticker in list(self._tickers):
            try:
                ticker(wall_s)
            except Exception:  # noqa: BLE001
                log.exception("ticker failed")
