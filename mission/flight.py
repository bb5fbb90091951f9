"""One flight from the command line: connect, run the executor, show progress, handle Ctrl-C.

``fly`` is what ``coralguide run`` and ``coralguide demo`` share; ``prepared_flight`` (connected
vehicles, an executor not started yet, the run log) is what ``fly`` and the TUI share. The executor runs on its own
thread; the main thread waits for it and owns the terminal: Ctrl-C makes both vehicles hold,
then asks the operator what next (resume, return to the start, abort and disarm, or quit
leaving both holding). With ``--yes`` nobody is asked: confirmations are yes and Ctrl-C
aborts (both hold, then disarm). ``--yes`` does not answer the ``registration`` gate (a ROV
registration two beliefs disagree on): only ``accept_registration`` (``--accept-registration``)
does. After the mission, while both hold at their goals, Ctrl-C releases them.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from coralguide.planfile import PlanData
from hardware.timebase import WALL, Timebase
from hardware.transport import ConnectionSpec, Transport, open_transport
from hardware.ugps_transport import UgpsTransport
from mission.events import EventBus, Subscriber
from mission.executor.mission_executor import MissionExecutor
from mission.executor.options import ExecutorOptions, MissionResult
from mission.progress import ProgressDisplay
from mission.recording import record_run, run_metadata
from mission.session import SessionOptions, VehicleSession

Ask = Callable[[str], str]


@dataclass
class FlightOutcome:
    result: MissionResult
    executor: MissionExecutor
    log_path: Path | None = None
    log_dropped: int = 0


def prompt_confirm(ask: Ask) -> Callable[[str, str], bool]:
    """A yes/no confirmation at the terminal (anything but y/yes is no)."""
    def confirm(_gate: str, question: str) -> bool:
        try:
            return ask(f"{question} [y/N] ").strip().lower() in ("y", "yes")
        except EOFError:
            return False
    return confirm


def unattended_confirm(accept_registration: bool) -> Callable[[str, str], bool]:
    """``--yes``: every gate confirmed but a disputed registration, unless accepted up front."""
    return lambda gate, _question: accept_registration if gate == "registration" else True


@dataclass
class PreparedFlight:
    """Both vehicles connected, an executor built on them (not started), the run log open."""

    executor: MissionExecutor
    session: VehicleSession
    bus: EventBus
    log_path: Path | None = None
    recorder_feed: Subscriber | None = None


@contextmanager
def prepared_flight(plan: PlanData, session_options: SessionOptions, executor_options: ExecutorOptions, *,
                    confirm: Callable[[str, str], bool], bus: EventBus | None = None, log_path: Path | None = None,
                    log_metadata: dict | None = None, live=None, warn: Callable[[str], None] = print,
                    prepare: Callable[[VehicleSession], PlanData] | None = None, timebase: Timebase = WALL,
                    transport_factory: Callable[[ConnectionSpec], Transport] = open_transport,
                    ugps_transport: UgpsTransport | None = None) -> Iterator[PreparedFlight]:
    """Connect both vehicles (signing if asked), build the executor with ``confirm`` as its
    hook, open the run log on its bus; on the way out close the bus (and so the log) and the
    links. Running the executor is the caller's: ``fly`` at once, the TUI on a key press.
    ``prepare(session)``, once the links are up, gives the plan to fly instead (``--resume``:
    ``mission.executor.resume.reattach``). ``timebase``, ``transport_factory``: the computer's clock and
    sockets, or a virtual-time flight's (``hardware.virtual_time``, ``hardware.memory_transport``), and
    ``ugps_transport`` the UGPS topside's (None: HTTP; in virtual time ``hardware.ugps_memory``)."""
    bus = bus or EventBus(timebase=timebase)
    with VehicleSession(session_options, plan.origin, warn=warn, timebase=timebase, transport_factory=transport_factory,
                        ugps_transport=ugps_transport) as session:
        for problem in session.setup_signing():
            warn(problem)
        if prepare is not None:
            plan = prepare(session)
        executor = MissionExecutor(session.adapters, plan, options=executor_options, bus=bus, confirm=confirm)
        if session.dvl is not None:
            executor.attach_dvl(session.dvl)
        if session.ugps is not None:
            executor.attach_ugps(session.ugps)
        recorder_feed = None
        if log_path is not None:
            metadata = run_metadata(plan, **session_options.endpoints, gcs_system_id=session_options.gcs_system_id,
                                    **({"radio": session_options.link} if session_options.link else {}),
                                    **(log_metadata or {}))
            _, recorder_feed = record_run(bus, log_path, plan, metadata=metadata, live=live,
                                          parameters=lambda: executor.preflight_parameters)
        executor.attach_frames()
        try:
            yield PreparedFlight(executor, session, bus, log_path, recorder_feed)
        finally:
            bus.close()


def fly(plan: PlanData, session_options: SessionOptions, executor_options: ExecutorOptions, *, yes: bool,
        ask: Ask = input, progress: bool = True, bus: EventBus | None = None, log_path: Path | None = None,
        log_metadata: dict | None = None, live=None,
        on_executor: Callable[[MissionExecutor, VehicleSession], None] | None = None,
        warn: Callable[[str], None] = print, prepare: Callable[[VehicleSession], PlanData] | None = None,
        accept_registration: bool = False, timebase: Timebase = WALL,
        transport_factory: Callable[[ConnectionSpec], Transport] = open_transport,
        ugps_transport: UgpsTransport | None = None) -> FlightOutcome:
    """Fly ``plan`` on the vehicles ``session_options`` names; returns when the mission ends.
    With ``log_path`` every frame, snapshot and event goes to that MCAP run log; ``prepare`` as
    ``prepared_flight``'s."""
    bus = bus or EventBus(timebase=timebase)
    confirm = unattended_confirm(accept_registration) if yes else prompt_confirm(ask)
    if progress:
        ProgressDisplay(bus)
    with prepared_flight(plan, session_options, executor_options, confirm=confirm, bus=bus, log_path=log_path,
                         log_metadata=log_metadata, live=live, warn=warn, prepare=prepare, timebase=timebase,
                         transport_factory=transport_factory, ugps_transport=ugps_transport) as flight:
        executor = flight.executor
        if on_executor is not None:
            on_executor(executor, flight.session)
        worker = timebase.Thread(executor.run, "coralguide-executor")
        worker.start()
        interrupted = False
        while worker.is_alive():
            try:
                worker.join(timeout=0.2)
            except KeyboardInterrupt:
                if executor.state.finished:  # holding at the goals after the mission: Ctrl-C lets them go
                    executor.release()
                    continue
                executor.interrupt()
                if interrupted or yes:
                    executor.abort()
                    continue
                interrupted = True
                choice = _ask_after_interrupt(ask)
                {"r": executor.resume, "b": executor.return_to_start, "a": executor.abort}.get(choice, executor.stop)()
    return flight_outcome(flight)


def flight_outcome(flight: PreparedFlight) -> FlightOutcome:
    """What ``fly`` returns, for a flight that has ended (its bus closed)."""
    assert flight.executor.result is not None
    dropped = flight.recorder_feed.dropped if flight.recorder_feed is not None else 0
    return FlightOutcome(flight.executor.result, flight.executor, flight.log_path, dropped)


def _ask_after_interrupt(ask: Ask) -> str:
    try:
        answer = ask("\nBoth vehicles hold. [r]esume, [b]ack to the start, [a]bort and disarm, [q]uit leaving them holding? ")
    except (EOFError, KeyboardInterrupt):
        return "q"
    return answer.strip().lower()[:1]
