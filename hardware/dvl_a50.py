"""A client for the Water Linked DVL A50 TCP JSON API: own reader thread, reconnection, commands.

    with DvlA50Client("192.168.2.95").start() as dvl:
        dvl.wait_connected(timeout_s=5.0)
        dvl.reset_dead_reckoning()
        reports = dvl.queue(maxlen=64, kinds=("velocity",))
        report = reports.get(timeout_s=1.0)          # a VelocityReport, or None after 1 s

The reader thread connects (and reconnects with a bounded back-off when the connection
drops, fails, or stays silent longer than ``silence_timeout_s``), splits the stream into
lines, parses them with ``hardware.dvl_a50_protocol`` and hands typed messages to callbacks
(``subscribe``) and bounded queues (``queue``, oldest dropped). A malformed line is counted
and skipped; nothing a peer sends stops the thread.

Commands are matched to their responses by name in the order sent (the device answers in
order) and every wait is bounded. A response arriving after its wait timed out is consumed
as "late", so it is never mistaken for the answer to a later command of the same name.
Callbacks run on the reader thread: keep them short.
"""

from __future__ import annotations

import collections
import socket
import threading
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable, Mapping

from hardware.dvl_a50_protocol import (
    CommandResponse,
    DeadReckoningReport,
    DvlA50Config,
    Message,
    ProtocolError,
    UnknownMessage,
    VelocityReport,
    encode_command,
    parse_config,
    parse_message,
    validate_config_parameters,
)

DEFAULT_PORT = 16171
DEFAULT_HOST = "192.168.194.95"  # the A50's always-available fallback address
KINDS = ("velocity", "dead_reckoning", "response", "unknown")
_KIND_OF = {VelocityReport: "velocity", DeadReckoningReport: "dead_reckoning", CommandResponse: "response",
            UnknownMessage: "unknown"}
_RECV_BYTES = 65536
_POLL_S = 0.25  # how often a blocked read wakes up to check for stop and silence


class DvlError(Exception):
    """Base of the DVL client's errors."""


class DvlTimeoutError(DvlError, TimeoutError):
    """No response within the wait."""


class DvlConnectionError(DvlError, ConnectionError):
    """Not connected, or the connection dropped before the response came."""


class DvlCommandError(DvlError):
    """The device answered ``success: false``; ``response`` has its ``error_message``."""

    def __init__(self, response: CommandResponse) -> None:
        super().__init__(f"DVL refused {response.response_to}: {response.error_message or 'no reason given'}")
        self.response = response


@dataclass(frozen=True)
class DvlCounters:
    """What the client has seen since it was made (a snapshot)."""

    velocity_reports: int = 0
    invalid_velocity_reports: int = 0  # velocity_valid false (no bottom lock)
    dead_reckoning_reports: int = 0
    responses: int = 0
    late_responses: int = 0  # answers to commands whose wait had already timed out
    unmatched_responses: int = 0  # answers to nothing this client sent
    unknown_messages: int = 0
    parse_errors: int = 0  # malformed or oversized lines, skipped
    connects: int = 0
    reconnects: int = 0  # connections after the first
    disconnects: int = 0
    silence_timeouts: int = 0  # disconnects because nothing arrived for silence_timeout_s
    callback_errors: int = 0
    bytes_received: int = 0
    last_error: str = ""

    @property
    def reports(self) -> int:
        """Velocity and dead-reckoning reports together."""
        return self.velocity_reports + self.dead_reckoning_reports


class PendingCommand:
    """A command sent and not yet answered. ``wait`` returns its response or raises."""

    def __init__(self, command: str, sent_s: float) -> None:
        self.command = command
        self.sent_s = sent_s
        self._done = threading.Event()
        self._response: CommandResponse | None = None
        self._error: DvlError | None = None
        self.abandoned_s: float | None = None  # when its wait gave up

    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout_s: float) -> CommandResponse:
        """The response (success or not). Raises DvlTimeoutError after ``timeout_s`` seconds,
        DvlConnectionError if the connection dropped first."""
        if not self._done.wait(timeout_s):
            raise DvlTimeoutError(f"no response to {self.command} within {timeout_s:g} s")
        if self._error is not None:
            raise self._error
        assert self._response is not None
        return self._response

    def _resolve(self, response: CommandResponse | None, error: DvlError | None = None) -> None:
        self._response, self._error = response, error
        self._done.set()


class ReportQueue:
    """A bounded queue of messages fed by the client; when full the oldest is dropped."""

    def __init__(self, maxlen: int, unsubscribe: Callable[[], None] | None = None) -> None:
        if maxlen < 1:
            raise ValueError("maxlen must be at least 1")
        self._items: collections.deque[Message] = collections.deque(maxlen=maxlen)
        self._cond = threading.Condition()
        self._unsubscribe = unsubscribe
        self.dropped = 0

    def put(self, message: Message) -> None:
        with self._cond:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(message)
            self._cond.notify()

    def get(self, timeout_s: float) -> Message | None:
        """The oldest message, waiting up to ``timeout_s``; None if none came."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not self._items:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self._cond.wait(remaining):
                    if not self._items:
                        return None
            return self._items.popleft()

    def drain(self) -> list[Message]:
        """Everything queued now, oldest first."""
        with self._cond:
            items = list(self._items)
            self._items.clear()
            return items

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)

    def close(self) -> None:
        """Stop receiving messages."""
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None


class DvlA50Client:
    """Water Linked DVL A50 over TCP JSON (port 16171), with its own reader thread.

    Args:
        host, port: the DVL (BlueROV2 integration: 192.168.2.95; the device's fallback
            address 192.168.194.95; the built-in simulator: 127.0.0.1 and its port).
        connect_timeout_s: bound on one connection attempt.
        silence_timeout_s: reconnect when nothing arrives for this long (the BlueOS DVL
            extension uses 3 s); None never does.
        reconnect_min_s, reconnect_max_s: back-off between attempts (doubles up to the max).
        late_response_window_s: how long a timed-out command still claims its late answer.
        clock: seconds, monotonic; stamps ``received_s`` and measures silence.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        connect_timeout_s: float = 2.0,
        silence_timeout_s: float | None = 3.0,
        reconnect_min_s: float = 0.2,
        reconnect_max_s: float = 2.0,
        late_response_window_s: float = 30.0,
        max_line_bytes: int = 65536,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if reconnect_min_s <= 0 or reconnect_max_s < reconnect_min_s:
            raise ValueError("need 0 < reconnect_min_s <= reconnect_max_s")
        self.host = host
        self.port = int(port)
        self._connect_timeout_s = connect_timeout_s
        self._silence_timeout_s = silence_timeout_s
        self._reconnect_min_s = reconnect_min_s
        self._reconnect_max_s = reconnect_max_s
        self._late_window_s = late_response_window_s
        self._max_line_bytes = max_line_bytes
        self._clock = clock
        self._lock = threading.Lock()  # counters, latest, pending, subscribers
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._connected = threading.Event()
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._counters = DvlCounters()
        self._pending: dict[str, collections.deque[PendingCommand]] = {}
        self._subscribers: list[tuple[Callable[[Message], None], frozenset[str]]] = []
        self._latest_velocity: VelocityReport | None = None
        self._latest_dead_reckoning: DeadReckoningReport | None = None

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> "DvlA50Client":
        """Start the reader thread (it connects, and reconnects until ``close``)."""
        if self._thread is not None:
            raise RuntimeError("DvlA50Client already started")
        self._thread = threading.Thread(target=self._run, name=f"dvl-a50 {self.host}:{self.port}", daemon=True)
        self._thread.start()
        return self

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the thread and close the connection; pending commands fail. Idempotent."""
        self._stop.set()
        sock = self._sock
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)

    def __enter__(self) -> "DvlA50Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ state

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def wait_connected(self, timeout_s: float) -> bool:
        """True once connected (within ``timeout_s``), False if not."""
        return self._connected.wait(timeout_s)

    @property
    def counters(self) -> DvlCounters:
        with self._lock:
            return self._counters

    @property
    def latest_velocity(self) -> VelocityReport | None:
        """The last velocity report (valid or not)."""
        return self._latest_velocity

    @property
    def latest_dead_reckoning(self) -> DeadReckoningReport | None:
        return self._latest_dead_reckoning

    # ------------------------------------------------------------------ subscriptions

    def subscribe(self, callback: Callable[[Message], None], kinds: Iterable[str] = ("velocity", "dead_reckoning")) -> Callable[[], None]:
        """Call ``callback(message)`` on the reader thread for each message of ``kinds``
        ("velocity", "dead_reckoning", "response", "unknown"). Returns the unsubscribe call.
        An exception in a callback is counted (``callback_errors``), never propagated."""
        wanted = frozenset(kinds)
        unknown = wanted - set(KINDS)
        if unknown:
            raise ValueError(f"unknown message kinds {sorted(unknown)}; known: {', '.join(KINDS)}")
        entry = (callback, wanted)
        with self._lock:
            self._subscribers.append(entry)

        def unsubscribe() -> None:
            with self._lock:
                if entry in self._subscribers:
                    self._subscribers.remove(entry)

        return unsubscribe

    def queue(self, maxlen: int = 256, kinds: Iterable[str] = ("velocity", "dead_reckoning")) -> ReportQueue:
        """A bounded queue receiving the messages of ``kinds`` from now on."""
        q = ReportQueue(maxlen)
        q._unsubscribe = self.subscribe(q.put, kinds)
        return q

    # ------------------------------------------------------------------ commands

    def request(self, command: str, parameters: Mapping[str, Any] | None = None) -> PendingCommand:
        """Send ``command`` now and return its PendingCommand (``wait`` for the answer).
        Raises DvlConnectionError when not connected."""
        line = encode_command(command, parameters)
        pending = PendingCommand(command, self._clock())
        with self._send_lock:
            sock = self._sock
            if sock is None or not self._connected.is_set():
                raise DvlConnectionError(f"not connected to the DVL at {self.host}:{self.port}")
            with self._lock:
                self._pending.setdefault(command, collections.deque()).append(pending)
            try:
                sock.sendall(line)
            except OSError as exc:
                with self._lock:
                    self._remove_pending(pending)
                raise DvlConnectionError(f"sending {command} to the DVL failed: {exc}") from None
        return pending

    def command(self, command: str, parameters: Mapping[str, Any] | None = None, *, timeout_s: float = 2.0) -> CommandResponse:
        """Send ``command`` and wait up to ``timeout_s`` for a successful response.
        Raises DvlCommandError (success false), DvlTimeoutError, DvlConnectionError."""
        pending = self.request(command, parameters)
        try:
            response = pending.wait(timeout_s)
        except DvlTimeoutError:
            with self._lock:
                pending.abandoned_s = self._clock()
            raise
        if not response.success:
            raise DvlCommandError(response)
        return response

    def reset_dead_reckoning(self, *, timeout_s: float = 2.0) -> None:
        """Zero the dead-reckoning position and angles (the device does so ~50 ms later)."""
        self.command("reset_dead_reckoning", timeout_s=timeout_s)

    def calibrate_gyro(self, *, timeout_s: float = 20.0) -> None:
        """Calibrate the gyro (DVL still; since software 2.4.4 it takes up to 15 s)."""
        self.command("calibrate_gyro", timeout_s=timeout_s)

    def trigger_ping(self, *, timeout_s: float = 2.0) -> None:
        """Queue one externally triggered ping (needs ``acoustic_enabled`` false; up to 15)."""
        self.command("trigger_ping", timeout_s=timeout_s)

    def get_config(self, *, timeout_s: float = 2.0) -> DvlA50Config:
        """The device's configuration."""
        return parse_config(self.command("get_config", timeout_s=timeout_s).result)

    def set_config(self, parameters: Mapping[str, Any] | None = None, *, timeout_s: float = 2.0, **named: Any) -> None:
        """Set configuration parameters by their protocol names (``speed_of_sound=1480``,
        ``range_mode="auto"``, ...). Checked locally first: ValueError names a bad one."""
        merged = {**(parameters or {}), **named}
        validate_config_parameters(merged)
        self.command("set_config", merged, timeout_s=timeout_s)

    # ------------------------------------------------------------------ reader thread

    def _run(self) -> None:
        delay_s = self._reconnect_min_s
        while not self._stop.is_set():
            sock = self._open()
            if sock is None:
                self._stop.wait(delay_s)
                delay_s = min(delay_s * 2.0, self._reconnect_max_s)
                continue
            delay_s = self._reconnect_min_s
            reason = self._serve(sock)
            self._drop_connection(sock, reason)
            if not self._stop.is_set():
                self._stop.wait(self._reconnect_min_s)
        self._fail_pending("client closed")

    def _open(self) -> socket.socket | None:
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self._connect_timeout_s)
        except OSError as exc:
            self._bump(last_error=f"connect to {self.host}:{self.port} failed: {exc}")
            return None
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:
            pass
        sock.settimeout(_POLL_S)
        with self._send_lock:
            self._sock = sock
            self._connected.set()
        with self._lock:
            c = self._counters
            self._counters = replace(c, connects=c.connects + 1, reconnects=c.reconnects + (1 if c.connects else 0))
        return sock

    def _serve(self, sock: socket.socket) -> str:
        """Read lines until the peer closes, an error, silence or stop; returns why."""
        buffer = bytearray()
        discarding = False  # inside an oversized line: skip to its newline
        last_rx_s = self._clock()
        while not self._stop.is_set():
            try:
                data = sock.recv(_RECV_BYTES)
            except socket.timeout:
                if self._silence_timeout_s is not None and self._clock() - last_rx_s > self._silence_timeout_s:
                    self._bump(silence_timeouts=1)
                    return f"nothing received for {self._silence_timeout_s:g} s"
                continue
            except OSError as exc:
                return f"connection error: {exc}"
            if not data:
                return "the DVL closed the connection"
            last_rx_s = self._clock()
            self._bump(bytes_received=len(data))
            buffer.extend(data)
            start = 0
            while True:
                newline = buffer.find(b"\n", start)
                if newline < 0:
                    break
                line = bytes(buffer[start:newline])
                start = newline + 1
                if discarding:
                    discarding = False
                    continue
                self._handle_line(line, last_rx_s)
            del buffer[:start]
            if len(buffer) > self._max_line_bytes:
                buffer.clear()
                if not discarding:
                    discarding = True
                    self._bump(parse_errors=1, last_error=f"line longer than {self._max_line_bytes} bytes skipped")
        return "stopped"

    def _handle_line(self, line: bytes, received_s: float) -> None:
        line = line.strip()
        if not line:
            return
        try:
            message = parse_message(line, received_s=received_s)
        except ProtocolError as exc:
            self._bump(parse_errors=1, last_error=str(exc))
            return
        if isinstance(message, VelocityReport):
            self._latest_velocity = message
            self._bump(velocity_reports=1, invalid_velocity_reports=0 if message.velocity_valid else 1)
        elif isinstance(message, DeadReckoningReport):
            self._latest_dead_reckoning = message
            self._bump(dead_reckoning_reports=1)
        elif isinstance(message, CommandResponse):
            self._match(message)
        else:
            self._bump(unknown_messages=1)
        kind = _KIND_OF[type(message)]
        with self._lock:
            callbacks = [cb for cb, kinds in self._subscribers if kind in kinds]
        for callback in callbacks:
            try:
                callback(message)
            except Exception as exc:  # a subscriber's bug must not stop the reader
                self._bump(callback_errors=1, last_error=f"callback failed: {exc!r}")

    def _match(self, response: CommandResponse) -> None:
        now = self._clock()
        with self._lock:
            queue = self._pending.get(response.response_to)
            # commands abandoned long ago will never be answered: forget them
            while queue and queue[0].abandoned_s is not None and now - queue[0].abandoned_s > self._late_window_s:
                queue.popleft()
            c = self._counters
            if not queue:
                self._counters = replace(c, responses=c.responses + 1, unmatched_responses=c.unmatched_responses + 1)
                return
            pending = queue.popleft()
            late = pending.abandoned_s is not None
            self._counters = replace(c, responses=c.responses + 1, late_responses=c.late_responses + (1 if late else 0))
        if not late:
            pending._resolve(response)

    def _remove_pending(self, pending: PendingCommand) -> None:
        queue = self._pending.get(pending.command)
        if queue and pending in queue:
            queue.remove(pending)

    def _drop_connection(self, sock: socket.socket, reason: str) -> None:
        with self._send_lock:
            self._connected.clear()
            self._sock = None
        try:
            sock.close()
        except OSError:
            pass
        self._bump(disconnects=1, last_error=reason)
        self._fail_pending(f"connection to the DVL at {self.host}:{self.port} dropped ({reason})")

    def _fail_pending(self, reason: str) -> None:
        with self._lock:
            waiting = [p for q in self._pending.values() for p in q if p.abandoned_s is None]
            self._pending.clear()
        for pending in waiting:
            pending._resolve(None, DvlConnectionError(f"{pending.command}: {reason}"))

    def _bump(self, last_error: str | None = None, **increments: int) -> None:
        with self._lock:
            c = self._counters
            changes: dict[str, Any] = {k: getattr(c, k) + v for k, v in increments.items() if v}
            if last_error is not None:
                changes["last_error"] = last_error
            if changes:
                self._counters = replace(c, **changes)
