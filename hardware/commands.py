"""COMMAND_LONG with its COMMAND_ACK matched, re-sent on silence, and always bounded.

ArduPilot answers every COMMAND_LONG with exactly one COMMAND_ACK naming the command
(not its parameters), addressed to the sender; acknowledgements of earlier commands
arrive interleaved with newer ones, so each ACK is matched to the oldest outstanding
command *of the same id* that it answers. A command with no answer is re-sent (with
``confirmation`` counting up, as the MAVLink spec asks) up to ``retries`` times, then
it ends as ``timed_out``. Results are pymavlink's MAV_RESULT values. On a link that loses
packets the command is tried as often as it takes to get through with 99.999 % odds at the
loss measured so far (``attempts_for_loss``: 5 tries at 5 % each way, 8 at 20 %), never fewer
than asked. A mission sends tens of commands and a sweep flies hundreds of missions: at 99.9 %
the sea sweep's 5 % lossy link left 3 of some 650 missions with an arm or a mode change
unanswered (refused before anything moved); at 99.999 % one in 100 000 commands.

``send`` returns a ``PendingCommand`` at once (usable from the link's own thread, e.g.
in a reconnect hook, with ``add_done_callback``); ``run`` waits for the outcome and must
not be called from the link's thread.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.link import AUTOPILOT_COMPONENT_ID, MavlinkLink
from hardware.timebase import WALL, Timebase

RESULT_NAMES = {value: entry.name.removeprefix("MAV_RESULT_") for value, entry in mavlink2.enums["MAV_RESULT"].items()}
MAX_ATTEMPTS = 8


def attempts_for_loss(loss: float, *, odds: float = 0.99999) -> int:
    """Tries a command needs to be answered with ``odds`` when a fraction ``loss`` of the packets is lost
    each way (the command and its ACK both have to get through), at most ``MAX_ATTEMPTS``."""
    through = (1.0 - min(max(loss, 0.0), 0.95)) ** 2
    if through >= 1.0:
        return 1
    return min(MAX_ATTEMPTS, max(1, math.ceil(math.log(1.0 - odds) / math.log(1.0 - through))))


@dataclass(frozen=True)
class CommandOutcome:
    """How a command ended: ``result`` a MAV_RESULT value, or None if it timed out."""

    command: int
    result: int | None
    attempts: int

    @property
    def accepted(self) -> bool:
        return self.result == mavlink2.MAV_RESULT_ACCEPTED

    @property
    def timed_out(self) -> bool:
        return self.result is None

    @property
    def result_name(self) -> str:
        return "NO ACK" if self.result is None else RESULT_NAMES.get(self.result, str(self.result))

    def __str__(self) -> str:
        name = mavlink2.enums["MAV_CMD"][self.command].name if self.command in mavlink2.enums["MAV_CMD"] else str(self.command)
        return f"{name}: {self.result_name} after {self.attempts} attempt(s)"


class PendingCommand:
    """One command in flight."""

    def __init__(self, command: int, params: tuple[float, ...], timeout_s: float, retries: int, deadline_s: float,
                 *, timebase: Timebase = WALL) -> None:
        self.command = command
        self.params = params
        self.timeout_s = timeout_s
        self.retries = retries
        self.attempts = 1
        self.deadline_s = deadline_s
        self._done = timebase.Event()
        self._outcome: CommandOutcome | None = None
        self._callbacks: list[Callable[[CommandOutcome], None]] = []
        self._lock = threading.Lock()

    def _finish(self, result: int | None) -> None:
        with self._lock:
            if self._outcome is not None:
                return
            self._outcome = CommandOutcome(self.command, result, self.attempts)
            callbacks = list(self._callbacks)
        self._done.set()
        for callback in callbacks:
            callback(self._outcome)

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def add_done_callback(self, callback: Callable[[CommandOutcome], None]) -> None:
        """Run ``callback(outcome)`` when it ends (at once if it already has)."""
        with self._lock:
            if self._outcome is None:
                self._callbacks.append(callback)
                return
        callback(self._outcome)

    def wait(self, timeout_s: float | None = None) -> CommandOutcome:
        """The outcome, waiting at most for all attempts (plus a margin) or ``timeout_s``."""
        limit = self.timeout_s * (self.retries + 1) + 1.0 if timeout_s is None else timeout_s
        self._done.wait(limit)
        if self._outcome is None:
            self._finish(None)
        assert self._outcome is not None
        return self._outcome


class CommandClient:
    """Sends commands to one vehicle over its link and matches the acknowledgements."""

    def __init__(self, link: MavlinkLink, *, target_component: int = AUTOPILOT_COMPONENT_ID,
                 default_timeout_s: float = 1.0, default_retries: int = 2) -> None:
        self._link = link
        self._target_component = target_component
        self._default_timeout_s = default_timeout_s
        self._default_retries = default_retries
        self._pending: dict[int, deque[PendingCommand]] = {}
        self._lock = threading.Lock()
        self._wall = link.wall_clock
        link.subscribe("COMMAND_ACK", callback=self._on_ack, maxlen=0)
        link.add_ticker(self._tick)

    def send(self, command: int, *params: float, timeout_s: float | None = None, retries: int | None = None) -> PendingCommand:
        """Send COMMAND_LONG ``command`` with up to seven ``params``; returns at once."""
        padded = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        if len(padded) != 7:
            raise ValueError(f"COMMAND_LONG takes 7 parameters, got {len(params)}")
        timeout = self._default_timeout_s if timeout_s is None else timeout_s
        tries = self._default_retries if retries is None else retries
        received, lost = self._link.stats.loss_of(self._link.system_id)
        if lost and received + lost >= 50:  # enough packets to judge the loss by
            tries = max(tries, attempts_for_loss(lost / (received + lost)) - 1)
        pending = PendingCommand(command, padded, timeout, tries, self._wall() + timeout, timebase=self._link.timebase)
        with self._lock:
            self._pending.setdefault(command, deque()).append(pending)
        self._transmit(pending, confirmation=0)
        return pending

    def run(self, command: int, *params: float, timeout_s: float | None = None, retries: int | None = None) -> CommandOutcome:
        """Send and wait for the outcome (never call this from the link's thread)."""
        return self.send(command, *params, timeout_s=timeout_s, retries=retries).wait()

    def _transmit(self, pending: PendingCommand, confirmation: int) -> None:
        target = self._link.system_id
        if target is None:
            return  # the vehicle is not known yet: the retry will try again
        self._link.send(mavlink2.MAVLink_command_long_message(target, self._target_component, pending.command, confirmation, *pending.params))

    def _on_ack(self, msg: mavlink2.MAVLink_message, _wall_s: float) -> None:
        gcs = self._link.options.gcs_system_id
        if msg.target_system not in (0, gcs):
            return  # an acknowledgement for another ground station
        if msg.result == mavlink2.MAV_RESULT_IN_PROGRESS:
            return
        with self._lock:
            queue = self._pending.get(msg.command)
            pending = queue.popleft() if queue else None
        if pending is not None:
            pending._finish(int(msg.result))

    def _tick(self, wall_s: float) -> None:
        expired: list[PendingCommand] = []
        resend: list[PendingCommand] = []
        with self._lock:
            for queue in self._pending.values():
                for pending in list(queue):
                    if pending.done:
                        queue.remove(pending)
                    elif wall_s >= pending.deadline_s:
                        if pending.attempts > pending.retries:
                            queue.remove(pending)
                            expired.append(pending)
                        else:
                            pending.attempts += 1
                            pending.deadline_s = wall_s + pending.timeout_s
                            resend.append(pending)
        for pending in resend:
            self._transmit(pending, confirmation=pending.attempts - 1)
        for pending in expired:
            pending._finish(None)
