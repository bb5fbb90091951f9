"""The operator's commands on a live executor, as the console's keys give them.

``LiveControl`` owns the executor's thread: ``preflight`` starts ``MissionExecutor.run``
(preflight is the first thing it does; nothing moves before the arm and start gates are
answered). Every other command goes through the executor's thread-safe methods or the
``OperatorGate`` it was built with. ``stop`` ends it from any state, leaving both vehicles
holding, and waits for it, bounded. Once the plan is flown the executor keeps both holding at
their goals (state ``done``, its thread still running) until ``release``.
"""

from __future__ import annotations

import threading

from mission.executor.mission_executor import MissionExecutor
from mission.executor.options import MissionResult
from mission.tui.gate import OperatorGate

ARM_GATES = ("arm", "rearm")


class LiveControl:
    """Commands for one executor; ``gate`` must be the confirm hook it was built with."""

    live = True

    def __init__(self, executor: MissionExecutor, gate: OperatorGate) -> None:
        self.executor = executor
        self.gate = gate
        self._worker: threading.Thread | None = None
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ what the keys may do now

    @property
    def started(self) -> bool:
        return self._worker is not None

    @property
    def finished(self) -> bool:
        return self._worker is not None and not self._worker.is_alive()

    @property
    def result(self) -> MissionResult | None:
        return self.executor.result

    @property
    def pending_gate(self) -> str | None:
        prompt = self.gate.pending
        return None if prompt is None else prompt.gate

    # ------------------------------------------------------------------ commands

    def preflight(self) -> bool:
        """Start the executor (preflight, then it waits at the arm gate); once."""
        with self._lock:
            if self._worker is not None:
                return False
            self._worker = threading.Thread(target=self.executor.run, name="coralguide-executor", daemon=True)
            self._worker.start()
            return True

    def arm(self) -> bool:
        """Yes at the arm (or rearm) gate; False when neither is open."""
        return any(self.gate.answer(g, True) for g in ARM_GATES)

    def accept_registration(self) -> bool:
        """Yes at the registration gate: fly on a registration two beliefs of the ROV's
        position disagree on; False when that gate is not open."""
        return self.gate.answer("registration", True)

    def release(self) -> None:
        """The plan flown, both held at their goals: each into its own hold mode, CoralGuide
        lets go and the executor ends (``MissionExecutor.release``)."""
        self.executor.release()

    def start(self) -> bool:
        """Yes at the start gate: both fly to the plan's start and run it."""
        return self.gate.answer("start", True)

    def pause(self) -> None:
        self.executor.pause()

    def resume(self) -> None:
        self.executor.resume()

    def hold(self) -> None:
        self.executor.hold()

    def return_to_start(self) -> None:
        self.executor.return_to_start()

    def interrupt(self) -> None:
        """Ctrl-C: both hold, as on the command line."""
        self.executor.interrupt()

    def abort(self, *, disarm: bool) -> None:
        """End the mission: at the arm, registration or start gate by declining it (nothing
        moved; a declined start disarms both); otherwise both hold and then disarm (``disarm``)
        or stay holding."""
        pending = self.pending_gate
        if pending in ("arm", "start", "registration"):
            self.gate.answer(pending, False)
            return
        if pending == "disarm":
            self.gate.answer("disarm", disarm)
            return
        self.gate.preset("disarm", disarm)
        if pending == "rearm":
            self.gate.answer("rearm", False)
        self.executor.abort()

    def stop(self, timeout_s: float = 30.0) -> bool:
        """End the executor from any state (both hold), answer every question "no", and wait
        for it (at most ``timeout_s`` wall seconds); True when it ended."""
        self.gate.close()
        self.executor.stop()
        worker = self._worker
        if worker is None:
            return True
        worker.join(timeout_s)
        return not worker.is_alive()

    def wait(self, timeout_s: float) -> bool:
        """Wait for the executor to end by itself (bounded); True when it has."""
        worker = self._worker
        if worker is None:
            return True
        worker.join(timeout_s)
        return not worker.is_alive()
