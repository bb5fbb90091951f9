"""DVL peers for the client's tests: the simulator's A50 emulation ticking in a thread, and a
replay server that speaks the documented transcript. Both on 127.0.0.1 at free ports, both
stop by themselves after ``max_wall_s``."""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from sitl.dvl_a50 import DvlA50Server, DvlConfig
from sitl.interface import DvlReading

TRANSCRIPT = Path(__file__).parent / "data" / "dvl_a50_docs_transcript.jsonl"
EPOCH_S = 1_700_000_000.0


def load_transcript() -> list[dict]:
    """The documented transcript: dicts with source, direction ("host"/"device"), line."""
    return [json.loads(line) for line in TRANSCRIPT.read_text().splitlines() if line.strip()]


def wait_until(predicate: Callable[[], bool], timeout_s: float = 10.0, poll_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return predicate()


class EmulatedDvl:
    """sitl.dvl_a50.DvlA50Server updated from a thread on a simulated clock.

    Each iteration advances sim time by ``dt_s`` and sleeps ``sleep_s`` of wall time, so
    the emulation runs a few times faster than real time and never needs the wall clock.
    ``reading`` is what the DVL measures (None: no reading at all); ``stop_serving()`` then
    ``start_serving()`` closes the server and opens a new one on the same port, as a DVL that reboots.
    """

    def __init__(self, *, protocol_format: str = "json_v3.1", dt_s: float = 0.01, sleep_s: float = 0.002,
                 max_wall_s: float = 60.0, config: DvlConfig | None = None) -> None:
        self.protocol_format = protocol_format
        self.dt_s = dt_s
        self.sleep_s = sleep_s
        self.config = config
        self.reading: DvlReading | None = DvlReading(np.array([0.3, -0.1, 0.05]), 1.0, True, 0.002)
        self.attitude_rpy_rad = (0.0, 0.0, 0.0)
        self.now_s = 0.0
        self._lock = threading.Lock()
        self.server: DvlA50Server | None = self._new_server(0)
        self.port = self.server.port
        self._stop = threading.Event()
        self._deadline = time.monotonic() + max_wall_s
        self._thread = threading.Thread(target=self._run, daemon=True, name="emulated-dvl")
        self._thread.start()

    def _new_server(self, port: int) -> DvlA50Server:
        return DvlA50Server("127.0.0.1", port, epoch_offset_s=EPOCH_S, protocol_format=self.protocol_format,
                            config=self.config)

    def _run(self) -> None:
        while not self._stop.is_set() and time.monotonic() < self._deadline:
            with self._lock:
                if self.server is not None:
                    self.server.update(self.now_s, self.reading, self.attitude_rpy_rad)
                    self.now_s += self.dt_s
            time.sleep(self.sleep_s)

    def stop_serving(self) -> None:
        """Close the server (clients see the connection close; the port refuses)."""
        with self._lock:
            if self.server is not None:
                self.server.close()
                self.server = None

    def start_serving(self) -> None:
        with self._lock:
            if self.server is None:
                self.server = self._new_server(self.port)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.stop_serving()


class ReplayDvl:
    """A TCP peer that plays the documented device: it sends the transcript's reports every
    ``period_s`` and answers each documented command with the documented response.

    ``answer`` False leaves commands unanswered; ``send_raw`` pushes any bytes to the
    connected client; ``drop_client`` closes its connection. One client at a time.
    """

    def __init__(self, transcript: list[dict] | None = None, *, period_s: float = 0.05, max_wall_s: float = 60.0,
                 send_reports: bool = True) -> None:
        records = transcript if transcript is not None else load_transcript()
        self.reports = [r["line"] for r in records if r["direction"] == "device" and '"response_to"' not in r["line"]]
        self.responses: dict[str, str] = {}
        for r in records:
            if r["direction"] == "device" and '"response_to"' in r["line"]:
                name = json.loads(r["line"])["response_to"]
                self.responses.setdefault(name, r["line"])  # the first (successful) example
        self.period_s = period_s
        self.send_reports = send_reports
        self.answer = True
        self.commands_received: list[dict] = []
        self.connections = 0
        self._listener = socket.create_server(("127.0.0.1", 0))
        self._listener.settimeout(0.1)
        self.port = self._listener.getsockname()[1]
        self._client: socket.socket | None = None
        self._client_lock = threading.Lock()
        self._stop = threading.Event()
        self._deadline = time.monotonic() + max_wall_s
        self._thread = threading.Thread(target=self._run, daemon=True, name="replay-dvl")
        self._thread.start()

    def _run(self) -> None:
        index = 0
        next_report_s = time.monotonic()
        inbuf = b""
        while not self._stop.is_set() and time.monotonic() < self._deadline:
            with self._client_lock:
                client = self._client
            if client is None:
                try:
                    sock, _ = self._listener.accept()
                except (socket.timeout, OSError):
                    continue
                sock.settimeout(0.01)
                with self._client_lock:
                    self._client = sock
                self.connections += 1
                inbuf = b""
                continue
            try:
                data = client.recv(65536)
                if not data:
                    self.drop_client()
                    continue
                inbuf += data
            except socket.timeout:
                pass
            except OSError:
                self.drop_client()
                continue
            while b"\n" in inbuf:
                line, inbuf = inbuf.split(b"\n", 1)
                message = json.loads(line)
                self.commands_received.append(message)
                response = self.responses.get(message.get("command"))
                if self.answer and response is not None:
                    self.send_raw((response + "\n").encode())
            if self.send_reports and time.monotonic() >= next_report_s and self.reports:
                self.send_raw((self.reports[index % len(self.reports)] + "\n").encode())
                index += 1
                next_report_s = time.monotonic() + self.period_s

    def send_raw(self, data: bytes) -> bool:
        with self._client_lock:
            client = self._client
        if client is None:
            return False
        try:
            client.sendall(data)
            return True
        except OSError:
            self.drop_client()
            return False

    @property
    def has_client(self) -> bool:
        with self._client_lock:
            return self._client is not None

    def drop_client(self) -> None:
        with self._client_lock:
            client, self._client = self._client, None
        if client is not None:
            try:
                client.close()
            except OSError:
                pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.drop_client()
        self._listener.close()
