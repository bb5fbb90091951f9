"""The executor's confirmation hook, answered from the console's keys.

The executor calls ``OperatorGate.confirm(gate, question)`` on its own thread at each gate
(arm, start, rearm, disarm) and nothing moves while it waits. The console sees the question
(``pending``), and the operator's key press plus its confirmation dialog calls ``answer``.
An answer can also be given ahead (``preset``): choosing "abort and disarm" answers the
disarm gate the executor reaches after its hold. ``close`` ends every wait with "no", so a
console that quits never leaves the executor waiting.
"""

from __future__ import annotations

import threading
from typing import Callable

from mission.tui.model import Prompt


class OperatorGate:
    """A thread-safe question/answer slot between the executor and the console.

    ``on_change`` is called (from whichever thread changed it) when a question opens or
    closes. ``poll_s`` bounds each wait; ``timeout_s`` (None: wait for the operator as long
    as it takes, the executor holds meanwhile) makes an unanswered question a "no".
    """

    def __init__(self, *, on_change: Callable[[], None] | None = None, poll_s: float = 0.2,
                 timeout_s: float | None = None) -> None:
        self._cond = threading.Condition()
        self._pending: Prompt | None = None
        self._answer: bool | None = None
        self._presets: dict[str, bool] = {}
        self._closed = False
        self.on_change = on_change
        self.poll_s = poll_s
        self.timeout_s = timeout_s
        self.asked: list[tuple[str, bool]] = []  # every gate and its answer, in order

    @property
    def pending(self) -> Prompt | None:
        with self._cond:
            return self._pending

    def confirm(self, gate: str, question: str) -> bool:
        """The executor's hook: block until the operator answers (or the console closes)."""
        with self._cond:
            if gate in self._presets:
                answer = self._presets.pop(gate)
                self.asked.append((gate, answer))
                return answer
            if self._closed:
                self.asked.append((gate, False))
                return False
            self._pending, self._answer = Prompt(gate, question), None
        self._changed()
        waited = 0.0
        with self._cond:
            while self._answer is None and not self._closed:
                if self.timeout_s is not None and waited >= self.timeout_s:
                    break
                self._cond.wait(self.poll_s)
                waited += self.poll_s
            answer = bool(self._answer)
            self._pending, self._answer = None, None
            self.asked.append((gate, answer))
        self._changed()
        return answer

    def answer(self, gate: str, yes: bool) -> bool:
        """Answer the open question if it is ``gate``; False when nothing of that gate is open."""
        with self._cond:
            if self._pending is None or self._pending.gate != gate:
                return False
            self._answer = bool(yes)
            self._cond.notify_all()
            return True

    def preset(self, gate: str, yes: bool) -> None:
        """Answer ``gate`` the next time it is asked (or now, if it is open)."""
        with self._cond:
            if self._pending is not None and self._pending.gate == gate:
                self._answer = bool(yes)
                self._cond.notify_all()
            else:
                self._presets[gate] = bool(yes)

    def close(self) -> None:
        """Every open and future question is a "no"."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _changed(self) -> None:
        if self.on_change is not None:
            self.on_change()
