"""Starting the console: on live vehicles (``coralguide tui PLAN --asv --auv``, ``coralguide demo
--tui``) or on a recorded run (``coralguide tui --replay RUN.mcap``).

Live, the vehicles are connected and the executor built before the console opens (the
same ``prepared_flight`` as ``coralguide run``); the executor starts only on the operator's
preflight key. The console draws in a process of its own (``mission.tui.remote``). Quitting while a mission flies stops it with both vehicles holding; so does
the console failing for any reason.
"""

from __future__ import annotations

import logging
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from coralguide.planfile import PlanData
from mission.executor.options import ExecutorOptions
from mission.flight import FlightOutcome, PreparedFlight, flight_outcome, prepared_flight
from mission.session import SessionOptions
from mission.tui.app import ConsoleApp
from mission.tui.control import LiveControl
from mission.tui.feeds import LiveFeed, StandbyFeed
from mission.tui.gate import OperatorGate
from mission.tui.model import ConsoleModel


# The console draws on the interpreter's main thread while the executor streams setpoints on
# its own. Every time the executor's thread blocks (a socket send, a lock, a sleep) it must
# win the GIL back from a drawing thread, which lets go only every switch interval (5 ms by
# default): a cycle with a dozen such waits loses tens of ms. 1 ms keeps that small.
CONSOLE_SWITCH_INTERVAL_S = 0.001


@contextmanager
def responsive_threads(interval_s: float = CONSOLE_SWITCH_INTERVAL_S) -> Iterator[None]:
    """The interpreter's thread switch interval set to ``interval_s`` while the console runs."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(min(before, interval_s))
    try:
        yield
    finally:
        sys.setswitchinterval(before)


@dataclass
class LiveConsole:
    """A console wired to a prepared flight: the app, its model, the control and the feeds."""

    app: ConsoleApp
    model: ConsoleModel
    control: LiveControl
    feed: LiveFeed
    standby: StandbyFeed

    def close(self, timeout_s: float = 30.0) -> None:
        """Stop the feeds; stop the executor if it still runs (both hold); no more questions."""
        self.standby.stop()
        if self.control.started and not self.control.finished:
            self.control.stop(timeout_s)
        self.control.gate.close()


def live_console(flight: PreparedFlight, gate: OperatorGate, plan: PlanData, *, standby_period_s: float = 0.5,
                 refresh_hz: float = 4.0, plot_hz: float = 2.0, title: str | None = None) -> LiveConsole:
    """The console over ``flight``, whose executor was built with ``gate.confirm``."""
    model = ConsoleModel(plan)
    control = LiveControl(flight.executor, gate)
    app = ConsoleApp(model, control, mode="live", refresh_hz=refresh_hz, plot_hz=plot_hz, title=title)
    gate.on_change = app.nudge
    feed = LiveFeed(flight.bus, model, nudge=app.nudge)
    standby = StandbyFeed(flight.session.adapters, model, period_s=standby_period_s).start()
    return LiveConsole(app, model, control, feed, standby)


def run_live(plan: PlanData, session_options: SessionOptions, executor_options: ExecutorOptions, *,
             log_path: Path | None = None, log_metadata: dict | None = None, live=None,
             warn: Callable[[str], None] = print, title: str | None = None, in_process: bool = False) -> FlightOutcome | None:
    """Open the console on both vehicles (recording the run to ``log_path`` if given); the
    mission's outcome, or None when the operator quit before running preflight.

    The console draws in a process of its own (``mission.tui.remote``) that inherits the
    terminal; this one flies. ``in_process`` draws here instead (one interpreter lock for
    both: measurably worse for the setpoint stream, see bench/executor_jitter.py)."""
    gate = OperatorGate()
    with prepared_flight(plan, session_options, executor_options, confirm=gate.confirm, log_path=log_path,
                         log_metadata=log_metadata, live=live, warn=warn) as flight:
        if in_process:
            console = live_console(flight, gate, plan, title=title)
            try:
                with responsive_threads():
                    console.app.run()
            finally:
                console.close()
        else:
            _run_console_process(flight, gate, plan, title)
    return None if flight.executor.result is None else flight_outcome(flight)


def _run_console_process(flight: PreparedFlight, gate: OperatorGate, plan: PlanData, title: str | None) -> None:
    from mission.tui.remote import ConsoleHost, spawn_console

    control = LiveControl(flight.executor, gate)
    proc, sock = spawn_console(title=title)
    host = ConsoleHost(sock, control, flight.bus, flight.session.adapters, plan)
    root = logging.getLogger()
    quiet = logging.NullHandler() if not root.handlers else None  # no stray log lines over the console's screen
    if quiet is not None:
        root.addHandler(quiet)
    try:
        while proc.poll() is None:
            try:
                host.watch(until=lambda: proc.poll() is not None)
            except KeyboardInterrupt:  # only before the console owns the terminal
                control.interrupt()
    finally:
        if control.started and not control.finished:
            control.stop()
        gate.close()
        host.close()
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
        if quiet is not None:
            root.removeHandler(quiet)


def run_replay(path: str | Path, *, speed: float = 1.0) -> int:
    """Play a recorded run log in the console; 0 when it was read, 2 when it could not be."""
    from mission.tui.replay import ReplayControl, load_run_log

    recording = load_run_log(path)
    model = ConsoleModel(recording.plan, quiet_alarm_s=None)
    control = ReplayControl(recording, model, speed=speed)
    app = ConsoleApp(model, control, mode="replay", title=f"CoralGuide console - replay of {Path(path).name}")
    control.on_change = app.nudge
    control.start()
    try:
        app.run()
    finally:
        control.stop()
    return 0
