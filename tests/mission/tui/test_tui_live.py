"""The console flies a mission on the built-in simulator from key presses alone.

Through textual's pilot at 80 x 24: nothing is armed before the operator asks; ``p`` runs
preflight and the checklist fills in; ``a`` and ``y`` arm both; ``s`` starts; space pauses
(the plan clock stops) and resumes; ``h`` holds and ``r`` resumes; ``x`` then ``d`` aborts and
disarms. After each key the screen shows the state the executor reports. A second flight
declines at the arm gate (``x``, ``y``): the mission ends aborted with nothing armed. The first
flight's run log, replayed, tells the same story (states, checklist, tracks).
"""

from __future__ import annotations

import asyncio

import pytest

from tests.support.flight_harness import DEFAULT_OPTIONS, planned, simulator
from mission.flight import prepared_flight
from mission.session import SessionOptions
from mission.tui.gate import OperatorGate
from mission.tui.model import ConsoleModel
from mission.tui.replay import ReplayControl, load_run_log
from mission.tui.run import live_console
from tests.support.tui_pilot import screen_text, wait_for, wait_for_text

pytestmark = [pytest.mark.timeout(400), pytest.mark.flight, pytest.mark.wall_clock]
SIZE = (80, 24)


def _state(console) -> str:
    return console.model.view().state


def _armed(flight) -> dict[str, bool]:
    return {v: a.state().armed for v, a in flight.session.adapters.items()}


async def _fly_by_keys(console, flight) -> None:
    app, control = console.app, console.control
    async with app.run_test(size=SIZE) as pilot:
        await wait_for_text(pilot, app, "IDLE", 30)
        await wait_for(pilot, lambda: console.model.view().vehicles.get("auv", {}).get("link", {}).get("connected"), 60,
                       "the standby feed to show the ROV's link")
        for key in ("a", "s", "space", "h"):  # no gate open, no mission: these do nothing
            await pilot.press(key)
        await pilot.pause(0.5)
        assert not control.started and not any(_armed(flight).values())

        await pilot.press("p")
        assert control.started
        await wait_for(pilot, lambda: control.pending_gate == "arm", 150, "the arm gate after preflight")
        text = await wait_for_text(pilot, app, "READY", 10)
        assert "PASS" in text and "preflight" in text  # the checklist screen opened with the items
        assert not any(_armed(flight).values())

        await pilot.press("a")
        await wait_for_text(pilot, app, "Arm both vehicles?", 10)
        await pilot.press("y")
        await wait_for(pilot, lambda: control.pending_gate == "start", 60, "the start gate after arming")
        await wait_for_text(pilot, app, "ARMING", 10)
        assert all(_armed(flight).values())

        await pilot.press("s")
        try:
            await wait_for(pilot, lambda: _state(console) == "running" and (console.model.view().snapshot or {}).get("plan_time_s", 0) > 2.0,
                           120, "the plan running past 2 s")
        except AssertionError:
            view = console.model.view()
            raise AssertionError(f"{view.state}: {view.reason}; " + "; ".join(e["text"] for e in view.events[:8])) from None
        await wait_for_text(pilot, app, "RUNNING", 10)

        await pilot.press("space")
        await wait_for(pilot, lambda: _state(console) == "paused", 20, "paused")
        await wait_for_text(pilot, app, "PAUSED", 10)
        plan_t = console.model.view().snapshot["plan_time_s"]
        await pilot.pause(1.5)
        assert console.model.view().snapshot["plan_time_s"] == pytest.approx(plan_t, abs=0.05), "the plan clock ran while paused"

        await pilot.press("space")
        await wait_for(pilot, lambda: _state(console) == "running", 20, "running again")

        await pilot.press("h")
        await wait_for(pilot, lambda: _state(console) == "holding", 20, "holding")
        await wait_for_text(pilot, app, "HOLDING", 10)
        await pilot.press("r")
        await wait_for(pilot, lambda: _state(console) in ("approach", "running"), 40, "resumed after the hold")

        await pilot.press("x")
        await wait_for_text(pilot, app, "Abort the mission?", 10)
        await pilot.press("d")
        await wait_for(pilot, lambda: control.finished, 60, "the executor to end")
        await wait_for_text(pilot, app, "ABORTED", 10)
        assert "disarm" in screen_text(app)
        await wait_for(pilot, lambda: not any(_armed(flight).values()), 20, "both vehicles disarmed")


async def _decline_at_arm(console, flight) -> None:
    app, control = console.app, console.control
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("p")
        await wait_for(pilot, lambda: control.pending_gate == "arm", 150, "the arm gate")
        await pilot.press("x")
        await wait_for_text(pilot, app, "without arming", 10)
        await pilot.press("y")
        await wait_for(pilot, lambda: control.finished, 30, "the executor to end")
        await wait_for_text(pilot, app, "ABORTED", 10)
        assert not any(_armed(flight).values())


def _replay_shows_the_same_run(log_path) -> None:
    """The run log of the flight, played back to its end, tells the same story."""
    recording = load_run_log(log_path)
    model = ConsoleModel(recording.plan, quiet_alarm_s=None)
    ReplayControl(recording, model).advance_to(recording.duration_s)
    view = model.view()
    assert view.state == "aborted" and view.prompt is None
    assert len(view.checklist) >= 8 and all(item.mark != "fail" for item in view.checklist)
    states = [e["data"].get("state") for e in view.events if e.get("kind") == "state"]
    for state in ("preflight", "ready", "arming", "running", "paused", "holding", "aborted"):
        assert state in states, state
    assert len(view.tracks["asv"]) > 10 and len(view.tracks["auv"]) > 10


def test_keys_run_preflight_arm_start_pause_hold_and_abort_on_the_simulator(tmp_path):
    plan = planned("bop")
    log_path = tmp_path / "run.mcap"
    with simulator("bop", speedup=2.0, max_wall_s=420) as sim:
        session = SessionOptions(asv=sim.endpoints.asv, auv=sim.endpoints.auv)
        gate = OperatorGate()
        with prepared_flight(plan, session, DEFAULT_OPTIONS, confirm=gate.confirm, log_path=log_path) as flight:
            console = live_console(flight, gate, plan)
            try:
                asyncio.run(_fly_by_keys(console, flight))
            finally:
                console.close()
            result = flight.executor.result
            assert result is not None and result.state.value == "aborted", result
            assert ("arm", True) in gate.asked and ("start", True) in gate.asked and ("disarm", True) in gate.asked
        _replay_shows_the_same_run(log_path)

        gate = OperatorGate()
        with prepared_flight(plan, session, DEFAULT_OPTIONS, confirm=gate.confirm) as flight:
            console = live_console(flight, gate, plan)
            try:
                asyncio.run(_decline_at_arm(console, flight))
            finally:
                console.close()
            assert flight.executor.result is not None and flight.executor.result.state.value == "aborted"
            assert gate.asked == [("arm", False)]
