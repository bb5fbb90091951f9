"""The console in a process of its own, so that drawing never competes with the setpoint stream.

In one Python process the executor's thread must win the interpreter lock back from the
drawing thread each time it blocks (a socket send, a lock, a sleep); a console drawing both
views at 160 x 48 then costs the setpoint stream tens, under load hundreds, of milliseconds,
and the links their heartbeats. So ``coralguide tui`` flies in one process and draws in
another, joined by a socket pair carrying JSON lines:

- flight -> console: ``{"t": "plan", "plan": {...}, "plan_id": 0}``, ``{"t": "snapshot", "d": ...}``
  (the ``/mission/state`` dict, at most ``snapshot_hz`` a second, every state change),
  ``{"t": "event", "d": ...}`` (``/mission/events``), ``{"t": "standby", "d": {vehicle: ...}}``,
  ``{"t": "control", "started": bool, "finished": bool, "gate": str|null, "question": str}``,
  ``{"t": "screenshot", "path": "/abs/file.svg"}`` (save the screen);
- console -> flight: ``{"t": "cmd", "name": "preflight"|"arm"|"accept_registration"|"start"|"pause"|
  "resume"|"hold"|"return_to_start"|"interrupt"|"abort"|"release"|"stop", "disarm": bool}``.

``ConsoleHost`` is the flight's end (it drives a ``LiveControl``), ``RemoteControl`` the
console's (it stands in for the ``LiveControl`` the app talks to). The console process holds
no MAVLink connection; it inherits the terminal and is started with ``spawn_console``.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import socket
import subprocess
import sys
import threading
import time
from types import SimpleNamespace
from typing import Any, Callable

import orjson

from coralguide.planfile import PlanData, parse_plan
from mission.events import EventBus
from mission.tui.feeds import LiveFeed, StandbyFeed
from mission.tui.model import ConsoleModel, Prompt

log = logging.getLogger(__name__)
COMMANDS = frozenset({"preflight", "arm", "accept_registration", "start", "pause", "resume", "hold", "return_to_start",
                      "interrupt", "abort", "release", "stop"})


class _LineSocket:
    """JSON lines over a socket: a writer thread with a bounded queue (the oldest snapshots
    go first when it falls behind), and a reader that calls ``on_message`` per line."""

    def __init__(self, sock: socket.socket, on_message: Callable[[dict], None], *, maxlen: int = 2000, name: str) -> None:
        self.sock = sock
        self.on_message = on_message
        self.dropped = 0
        self.closed = threading.Event()
        self._out: queue.Queue[bytes | None] = queue.Queue(maxsize=maxlen)
        self._writer = threading.Thread(target=self._write_loop, name=f"{name}-tx", daemon=True)
        self._reader = threading.Thread(target=self._read_loop, name=f"{name}-rx", daemon=True)

    def start(self) -> "_LineSocket":
        self._writer.start()
        self._reader.start()
        return self

    def send(self, message: dict) -> None:
        if self.closed.is_set():
            return
        line = orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY) + b"\n"
        while True:
            try:
                self._out.put_nowait(line)
                return
            except queue.Full:
                try:
                    self._out.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def _write_loop(self) -> None:
        while not self.closed.is_set():
            try:
                line = self._out.get(timeout=0.5)
            except queue.Empty:
                continue
            if line is None:
                break
            try:
                self.sock.sendall(line)
            except OSError:
                self.closed.set()

    def _read_loop(self) -> None:
        buffer = b""
        while not self.closed.is_set():
            try:
                chunk = self.sock.recv(65536)
            except OSError:
                break
            if not chunk:
                break
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                if not line:
                    continue
                try:
                    self.on_message(orjson.loads(line))
                except Exception:  # noqa: BLE001 - one bad line must not end the session
                    log.exception("console link: bad message")
        self.closed.set()

    def close(self, timeout_s: float = 2.0) -> None:
        try:
            self._out.put_nowait(None)
        except queue.Full:
            pass
        self._writer.join(timeout_s)
        self.closed.set()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()
        self._reader.join(timeout_s)


class ConsoleHost:
    """The flight's end: forwards the bus, the idle vehicles and the gate; runs the commands."""

    def __init__(self, sock: socket.socket, control: Any, bus: EventBus, adapters: dict, plan: PlanData, *,
                 snapshot_hz: float = 25.0, standby_period_s: float = 0.5, wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.control = control
        self.snapshot_period_s = 1.0 / snapshot_hz
        self._wall = wall_clock
        self._last_snapshot = -1e9
        self._last_state = None
        self.link = _LineSocket(sock, self._on_command, name="console-host")
        self.commands: list[str] = []
        self.link.start()
        self.link.send({"t": "plan", "plan": plan.raw, "plan_id": 0, "source": plan.source})
        control.gate.on_change = self.send_control
        self.send_control()
        self.feed = LiveFeed(bus, self, nudge=None)
        self.standby = StandbyFeed(adapters, self, period_s=standby_period_s).start() if adapters else None

    # the "model" LiveFeed and StandbyFeed feed
    def add_snapshot(self, snapshot: dict) -> None:
        now = self._wall()
        state = snapshot.get("state")
        if state == self._last_state and now - self._last_snapshot < self.snapshot_period_s:
            return
        self._last_snapshot, self._last_state = now, state
        self.link.send({"t": "snapshot", "d": snapshot})

    def add_event(self, event: dict) -> None:
        self.link.send({"t": "event", "d": event})
        if event.get("kind") == "state":
            self.send_control()

    def add_standby(self, vehicles: dict) -> None:
        self.link.send({"t": "standby", "d": vehicles})

    def send_control(self) -> None:
        prompt = self.control.gate.pending
        self.link.send({"t": "control", "started": self.control.started, "finished": self.control.finished,
                        "gate": None if prompt is None else prompt.gate, "question": "" if prompt is None else prompt.question})

    def _on_command(self, message: dict) -> None:
        name = message.get("name")
        if message.get("t") != "cmd" or name not in COMMANDS:
            return
        self.commands.append(name)
        if name == "abort":
            self.control.abort(disarm=bool(message.get("disarm")))
        elif name == "stop":
            threading.Thread(target=self._stop, name="console-stop", daemon=True).start()
        else:
            getattr(self.control, name)()
        self.send_control()

    def _stop(self) -> None:
        self.control.stop()
        self.send_control()

    def screenshot(self, path: str) -> None:
        """Ask the console to save its screen as SVG at ``path`` (documentation, bug reports)."""
        self.link.send({"t": "screenshot", "path": os.path.abspath(path)})

    def watch(self, until: Callable[[], bool], poll_s: float = 0.5) -> None:
        """Until ``until()``: tell the console when the executor has ended."""
        finished = False
        while not until():
            if not finished and self.control.finished:
                finished = True
                self.send_control()
            time.sleep(poll_s)

    def close(self) -> None:
        if self.standby is not None:
            self.standby.stop()
        self.feed.subscriber.close(1.0)
        self.link.close()


class RemoteControl:
    """The console's end: what ``LiveControl`` offers the app, over the socket."""

    live = True

    def __init__(self, sock: socket.socket, model: ConsoleModel | None = None) -> None:
        self.model = model
        self.started = False
        self.finished = False
        self.gate = SimpleNamespace(pending=None)
        self.plan: PlanData | None = None
        self.plan_ready = threading.Event()
        self.on_change: Callable[[], None] | None = None
        self.on_screenshot: Callable[[str], None] | None = None
        self.link = _LineSocket(sock, self._on_message, name="console")
        self.link.start()

    @property
    def pending_gate(self) -> str | None:
        return None if self.gate.pending is None else self.gate.pending.gate

    def _on_message(self, message: dict) -> None:
        kind, data = message.get("t"), message.get("d")
        if kind == "plan":
            self.plan = parse_plan(message["plan"], str(message.get("source") or "plan"))
            if self.model is not None:
                self.model.set_plan(self.plan, int(message.get("plan_id") or 0))
            self.plan_ready.set()
        elif kind == "screenshot":
            if self.on_screenshot is not None:
                self.on_screenshot(str(message.get("path")))
        elif kind == "control":
            self.started, self.finished = bool(message.get("started")), bool(message.get("finished"))
            gate = message.get("gate")
            self.gate.pending = Prompt(gate, str(message.get("question") or "")) if gate else None
        elif self.model is None:
            return
        elif kind == "snapshot":
            self.model.add_snapshot(data)
        elif kind == "event":
            self.model.add_event(data)
        elif kind == "standby":
            self.model.add_standby(data)
        if self.on_change is not None and kind in ("control", "event"):
            self.on_change()

    def _send(self, name: str, **extra) -> None:
        self.link.send({"t": "cmd", "name": name, **extra})

    def preflight(self) -> bool:
        if self.started:
            return False
        self.started = True  # until the flight says otherwise
        self._send("preflight")
        return True

    def arm(self) -> bool:
        if self.pending_gate not in ("arm", "rearm"):
            return False
        self._send("arm")
        return True

    def accept_registration(self) -> bool:
        if self.pending_gate != "registration":
            return False
        self._send("accept_registration")
        return True

    def start(self) -> bool:
        if self.pending_gate != "start":
            return False
        self._send("start")
        return True

    def release(self) -> None:
        self._send("release")

    def pause(self) -> None:
        self._send("pause")

    def resume(self) -> None:
        self._send("resume")

    def hold(self) -> None:
        self._send("hold")

    def return_to_start(self) -> None:
        self._send("return_to_start")

    def interrupt(self) -> None:
        self._send("interrupt")

    def abort(self, *, disarm: bool) -> None:
        self._send("abort", disarm=disarm)

    def stop(self, timeout_s: float = 30.0) -> bool:
        """Ask the flight to stop (both hold) and wait, bounded, until it says it ended."""
        self._send("stop")
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not (self.finished or not self.started) and not self.link.closed.is_set():
            time.sleep(0.05)
        return self.finished or not self.started


def spawn_console(*, title: str | None = None, headless_s: float | None = None, size: tuple[int, int] | None = None,
                  screenshot: str | None = None) -> tuple[subprocess.Popen, socket.socket]:
    """Start the console process (it inherits the terminal); our end of its socket."""
    ours, theirs = socket.socketpair()
    command = [sys.executable, "-m", "mission.tui.remote", "--fd", str(theirs.fileno())]
    if title:
        command += ["--title", title]
    if headless_s is not None:
        command += ["--headless-s", str(headless_s), "--size", f"{(size or (160, 48))[0]}x{(size or (160, 48))[1]}"]
        if screenshot:
            command += ["--screenshot", os.path.abspath(screenshot)]
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    proc = subprocess.Popen(command, pass_fds=(theirs.fileno(),), env=env)
    theirs.close()
    return proc, ours


def console_main(argv: list[str] | None = None) -> int:
    """The console process: draw what the socket says, send back what the keys ask."""
    parser = argparse.ArgumentParser(prog="python -m mission.tui.remote")
    parser.add_argument("--fd", type=int, required=True)
    parser.add_argument("--title")
    parser.add_argument("--headless-s", type=float, help="run without a terminal this long (benchmarks), then quit")
    parser.add_argument("--size", default="160x48")
    parser.add_argument("--screenshot", metavar="FILE.svg", help="with --headless-s: save the screen here at the end")
    args = parser.parse_args(argv)
    from mission.tui.app import ConsoleApp

    sock = socket.socket(fileno=args.fd)
    model = ConsoleModel()
    control = RemoteControl(sock, model)
    if not control.plan_ready.wait(30.0):
        print("coralguide tui: the flight process sent no plan", file=sys.stderr)
        return 2
    app = ConsoleApp(model, control, mode="live", title=args.title)
    control.on_change = app.nudge
    control.on_screenshot = lambda path: app.call_from_thread(app.save_screenshot, os.path.basename(path), os.path.dirname(path))
    try:
        if args.headless_s is None:
            app.run()
        else:
            import asyncio

            width, height = (int(x) for x in args.size.split("x"))

            async def run() -> None:
                async with app.run_test(size=(width, height)) as pilot:
                    await pilot.pause(args.headless_s)
                    if args.screenshot:
                        app.refresh_console(force=True)
                        await pilot.pause(0.3)
                        app.save_screenshot(os.path.basename(args.screenshot), os.path.dirname(args.screenshot) or ".")
            asyncio.run(run())
    finally:
        control.link.close()
    return 0


if __name__ == "__main__":
    sys.exit(console_main())
