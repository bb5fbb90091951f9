"""The confirmation hook the console answers: blocking, gate by gate, presets, closing."""

from __future__ import annotations

import threading
import time

from mission.tui.gate import OperatorGate


def _ask(gate: OperatorGate, name: str, out: list) -> threading.Thread:
    thread = threading.Thread(target=lambda: out.append(gate.confirm(name, f"{name}?")), daemon=True)
    thread.start()
    return thread


def _wait(predicate, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_the_executor_waits_until_the_operator_answers_that_gate():
    changes = []
    gate = OperatorGate(on_change=lambda: changes.append(gate.pending), poll_s=0.05)
    answers: list[bool] = []
    thread = _ask(gate, "arm", answers)
    _wait(lambda: gate.pending is not None)
    assert gate.pending.gate == "arm" and gate.pending.question == "arm?"
    assert not gate.answer("start", True), "an answer to another gate must not count"
    time.sleep(0.2)
    assert thread.is_alive() and answers == []
    assert gate.answer("arm", True)
    thread.join(5)
    assert answers == [True] and gate.pending is None and gate.asked == [("arm", True)]
    assert len(changes) == 2  # opened, closed


def test_a_preset_answers_the_next_question_of_its_gate_without_waiting():
    gate = OperatorGate()
    gate.preset("disarm", False)
    assert gate.confirm("disarm", "Disarm?") is False
    gate.preset("disarm", True)
    answers: list[bool] = []
    thread = _ask(gate, "start", answers)
    _wait(lambda: gate.pending is not None)
    gate.preset("start", True)  # a preset for the open gate answers it now
    thread.join(5)
    assert answers == [True] and gate.confirm("disarm", "Disarm?") is True


def test_closing_says_no_to_the_open_question_and_every_later_one():
    gate = OperatorGate(poll_s=0.05)
    answers: list[bool] = []
    thread = _ask(gate, "arm", answers)
    _wait(lambda: gate.pending is not None)
    gate.close()
    thread.join(5)
    assert answers == [False] and gate.confirm("start", "Start?") is False


def test_an_unanswered_question_times_out_as_no_when_a_timeout_is_set():
    gate = OperatorGate(poll_s=0.02, timeout_s=0.1)
    assert gate.confirm("arm", "Arm?") is False
