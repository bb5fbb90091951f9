"""Plumbing shared by the conformance tests: bounded waits, geodesy, a MAVLink tap, a MAVProxy process.

The conformance tests drive the simulator through independent MAVLink peers (MAVProxy,
MAVSDK). Nothing here speaks for the simulator: the tap only listens, and the MAVProxy
wrapper only types commands into MAVProxy's own prompt and reads what it prints.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence, TypeVar

import pymap3d
from pymavlink import mavutil

T = TypeVar("T")


def wait_until(probe: Callable[[], T | None], timeout_s: float, interval_s: float = 0.1) -> T | None:
    """Call ``probe`` until it returns something truthy or ``timeout_s`` (wall) passes; that value or None."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = probe()
        if value:
            return value
        if time.monotonic() >= deadline:
            return None
        time.sleep(interval_s)


def offset_location(lat_deg: float, lon_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    """The point ``north_m``/``east_m`` away from (lat, lon) on the WGS84 ellipsoid, in degrees."""
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, lat_deg, lon_deg, 0.0)
    return float(lat), float(lon)


def horizontal_distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Horizontal distance between two points a few hundred metres apart at most (local ENU)."""
    east, north, _ = pymap3d.geodetic2enu(lat2_deg, lon2_deg, 0.0, lat1_deg, lon1_deg, 0.0)
    return float((east**2 + north**2) ** 0.5)


@dataclass(frozen=True)
class TappedText:
    """One STATUSTEXT seen by the tap: wall time it arrived, sender system id, text."""

    wall_s: float
    system_id: int
    text: str


class MavlinkTap:
    """A read-only MAVLink listener on a free loopback UDP port, decoding in its own thread.

    A peer under test is told to copy its traffic to ``port`` (MAVProxy's ``--out``); the
    tap keeps the latest message of each type per sender system and every STATUSTEXT,
    decoded by pymavlink, so the test sees what the peer forwarded without asking the
    simulator anything. ``close()`` stops the thread.
    """

    def __init__(self) -> None:
        self._conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=254, source_component=250, dialect="ardupilotmega")
        self.port = int(self._conn.port.getsockname()[1])
        self._lock = threading.Lock()
        self._latest: dict[tuple[int, str], tuple[float, object]] = {}
        self._texts: list[TappedText] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavlink-tap", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError):
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            now = time.monotonic()
            key = (msg.get_srcSystem(), msg.get_type())
            with self._lock:
                self._latest[key] = (now, msg)
                if msg.get_type() == "STATUSTEXT":
                    self._texts.append(TappedText(now, msg.get_srcSystem(), msg.text))

    def latest(self, system_id: int, kind: str, *, newer_than_s: float = 0.0):
        """The last ``kind`` message from ``system_id`` that arrived after wall time ``newer_than_s``, or None."""
        with self._lock:
            entry = self._latest.get((system_id, kind))
        if entry is None or entry[0] <= newer_than_s:
            return None
        return entry[1]

    def texts(self, system_id: int, *, since_s: float = 0.0) -> list[str]:
        """STATUSTEXT texts from ``system_id`` that arrived after wall time ``since_s``."""
        with self._lock:
            return [t.text for t in self._texts if t.system_id == system_id and t.wall_s > since_s]

    def wait_for(
        self, system_id: int, kind: str, condition: Callable[[object], bool] = lambda _m: True, *, timeout_s: float, newer_than_s: float = 0.0
    ):
        """Wait (bounded) for a fresh ``kind`` from ``system_id`` that meets ``condition``; it or None."""

        def probe():
            msg = self.latest(system_id, kind, newer_than_s=newer_than_s)
            return msg if msg is not None and condition(msg) else None

        return wait_until(probe, timeout_s, 0.05)

    def close(self) -> None:
        """Stop the reader thread and close the socket."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._conn.close()


class MavproxyProcess:
    """MAVProxy run as its own process, driven through its command prompt on stdin.

    stdin is a pipe, so MAVProxy's interactive loop reads our commands line by line (with
    ``--daemon`` or ``--non-interactive`` it would not read stdin at all). HOME and the
    working directory are ``workdir`` so no user start-up script (~/.mavinit.scr) or old
    state leaks in, and ``--no-state`` keeps it from writing logs. Everything it prints is
    kept in ``lines``. ``close()`` ends it in bounded time, escalating from EOF on stdin
    to SIGTERM to SIGKILL of its own process group.
    """

    def __init__(self, masters: Sequence[str], *, out_port: int, workdir: Path, extra_args: Sequence[str] = ()) -> None:
        args = [sys.executable, "-m", "MAVProxy.mavproxy", "--no-state", "--out", f"udp:127.0.0.1:{out_port}"]
        for master in masters:
            args += ["--master", master]
        args += list(extra_args)
        env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
        env["HOME"] = str(workdir)
        env["PYTHONUNBUFFERED"] = "1"
        self.started_s = time.monotonic()
        self._proc = subprocess.Popen(
            args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, bufsize=1, cwd=workdir, env=env, start_new_session=True,
        )  # fmt: skip
        self._lock = threading.Lock()
        self.lines: list[tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read, name="mavproxy-stdout", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            with self._lock:
                self.lines.append((time.monotonic(), line.rstrip("\n")))

    @property
    def running(self) -> bool:
        """True while the MAVProxy process is alive."""
        return self._proc.poll() is None

    def command(self, line: str) -> float:
        """Type one command at MAVProxy's prompt; returns the wall time it was sent."""
        assert self._proc.stdin is not None
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()
        return time.monotonic()

    def output(self, *, since_s: float = 0.0) -> list[str]:
        """Lines MAVProxy printed after wall time ``since_s``."""
        with self._lock:
            return [text for t, text in self.lines if t > since_s]

    def wait_output(self, pattern: str, *, timeout_s: float, since_s: float = 0.0) -> re.Match[str] | None:
        """Wait (bounded) for a line printed after ``since_s`` matching the regex ``pattern``."""
        regex = re.compile(pattern)

        def probe():
            for text in self.output(since_s=since_s):
                match = regex.search(text)
                if match:
                    return match
            return None

        return wait_until(probe, timeout_s, 0.05)

    def transcript(self, last: int = 60) -> str:
        """The last ``last`` printed lines, for assertion messages."""
        with self._lock:
            return "\n".join(text for _t, text in self.lines[-last:])

    def close(self, timeout_s: float = 5.0) -> int | None:
        """End MAVProxy: EOF on stdin, then SIGTERM, then SIGKILL of its process group; its exit code."""
        if self._proc.poll() is None:
            try:
                assert self._proc.stdin is not None
                self._proc.stdin.close()
            except OSError:
                pass
            for sig in (None, signal.SIGTERM, signal.SIGKILL):
                if sig is not None:
                    try:
                        os.killpg(self._proc.pid, sig)
                    except ProcessLookupError:
                        break
                try:
                    self._proc.wait(timeout=timeout_s if sig is None else 2.0)
                    break
                except subprocess.TimeoutExpired:
                    continue
        self._reader.join(timeout=2.0)
        if self._proc.stdout is not None:
            self._proc.stdout.close()
        return self._proc.returncode
