"""Issue 19 on the console, through textual's pilot: a contact after arming latches an alarm
until ``c`` acknowledges it (and a new one raises it again); notices have a line of their own
that covers neither the top view nor the event log at 80 x 24; the registration gate is
answered by keys; the ROV's registration and its sigma are on its panel; the plan flown, both
held at their goals are released with ``L`` (and ``q`` asks to release them)."""

from __future__ import annotations

import asyncio
import threading

import pytest

from mission.tui.app import ConsoleApp
from mission.tui.control import LiveControl
from mission.tui.gate import OperatorGate
from mission.tui.model import ConsoleModel
from tests.support.tui_pilot import screen_text, wait_for, wait_for_text
from tests.support.tui_samples import (REGISTRATION_QUESTION, DisplayOnlyControl, FakeExecutor, console_model, contact_event,
                         done_holding_events, event, preflight_events, registration_event, sample_plan, snapshot)

pytestmark = pytest.mark.timeout(120)
SIZE = (80, 24)


async def _shows(pilot, app: ConsoleApp, *needles: str) -> None:
    """Wait until every one of ``needles`` is on the screen at once (one drawing shows them all)."""
    await wait_for(pilot, lambda: all(n in screen_text(app) for n in needles), 10, f"{needles!r} on the screen")


def _alarm_keys(app: ConsoleApp) -> list[str]:
    return [a.key for a in app.model.alarms()]


def test_a_contact_latches_an_alarm_until_acknowledged_and_a_new_one_raises_it_again():
    plan = sample_plan()
    model = console_model(plan, until_s=10.0)
    app = ConsoleApp(model, DisplayOnlyControl())

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            assert not app.check_action("acknowledge", ())
            model.add_event(contact_event(31.0, "AUV hit obstacle N-0.9 E-3.0 D6.2"))
            app.nudge()
            await _shows(pilot, app, "CONTACT auv: AUV hit obstacle N-0.9 E-3.0 D6.2", "c: acknowledge", "contacts 1")
            for t in range(11, 16):  # the mission goes on: the alarm stays
                model.add_snapshot(snapshot(plan, float(t)))
                await pilot.pause(0.05)
            app.refresh_console(force=True)
            await pilot.pause(0.1)
            assert "CONTACT auv" in screen_text(app) and _alarm_keys(app) == ["contact"]
            assert app.check_action("acknowledge", ())
            await pilot.press("c")
            await wait_for(pilot, lambda: "CONTACT auv" not in screen_text(app), 10, "the alarm to clear")
            assert _alarm_keys(app) == [] and not app._q("#alarms").display
            model.add_event(contact_event(33.0, "Tether snag at N3.1 E4.0"))
            model.add_event(contact_event(33.5, "AUV hit obstacle N1.0 E2.0 D5.0"))
            app.nudge()
            await _shows(pilot, app, "CONTACT auv: AUV hit obstacle N1.0 E2.0 D5.0 (+1 more)", "contacts 3")
    asyncio.run(drive())


def test_a_failed_outcome_is_plain_on_the_status_line_and_alarmed_until_acknowledged():
    plan = sample_plan()
    reason = "plan flown, but 2 contacts after arming: auv: AUV hit obstacle N-0.9 E-3.0 D6.2; auv: Tether snag"
    model = console_model(plan, until_s=5.0)
    model.add_events([contact_event(30.0, "AUV hit obstacle N-0.9 E-3.0 D6.2"), contact_event(31.0, "Tether snag"),
                      event(50.0, "state", f"failed: {reason}", "error", state="failed", reason=reason)])
    app = ConsoleApp(model, DisplayOnlyControl())

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            status = app._q("#status")

            def line() -> str:
                return " ".join(str(status.render()).split())
            await wait_for(pilot, lambda: "FAILED plan flown, but 2 contacts" in line(), 10, "the status line")
            assert line().endswith("… [console]") and len(str(status.render())) <= 80  # shortened to fit, the screen's name kept
            assert "MISSION FAILED" in screen_text(app)
            assert set(_alarm_keys(app)) == {"contact", "failed"}
            await pilot.press("c")
            await wait_for(pilot, lambda: _alarm_keys(app) == [], 10, "both latched alarms acknowledged")
            assert "FAILED plan flown" in line()  # the outcome itself stays
    asyncio.run(drive())


def test_notices_have_their_own_line_that_covers_neither_the_top_view_nor_the_event_log():
    plan = sample_plan()
    app = ConsoleApp(console_model(plan), DisplayOnlyControl())

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            app.model.add_event(event(30.0, "failsafe", "link to auv lost (nothing heard for 1.6 s): hold", "critical", "auv",
                                      failsafe="link", action="hold"))
            app.nudge()
            notice = app._q("#notice")
            await wait_for(pilot, lambda: notice.display and notice.region.height == 1, 10, "the notice line")
            await pilot.pause(0.2)
            assert "link to auv lost" in str(notice.render())
            assert not app.query("Toast"), "a textual toast would float over the views"
            for other in ("#top", "#recent", "#status", "#alarms"):
                region = app._q(other).region
                assert region.area and not notice.region.overlaps(region), other
            app.notify("a notice of the console's own", severity="warning", timeout=30)
            await pilot.pause(0.2)
            assert "a notice of the console's own" in str(notice.render())
            assert not app.query("Toast")
            assert any(e["kind"] == "console" and "console's own" in e["text"] for e in app.model.view().events)
            await pilot.press("3")  # the event log: the notice line is above it too, and it keeps the console's notice
            await pilot.pause(0.2)
            log = app._q("#log")
            assert log.region.area and not notice.region.overlaps(log.region) and notice.region.y < log.region.y
            assert "console's own" in screen_text(app)
    asyncio.run(drive())


def test_a_notice_expires_after_its_timeout():
    clock = [0.0]
    app = ConsoleApp(console_model(sample_plan()), DisplayOnlyControl(), wall_clock=lambda: clock[0])

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            app.notify("short-lived", timeout=2.0)
            notice = app._q("#notice")
            await wait_for(pilot, lambda: notice.display, 10, "the notice")
            clock[0] += 2.5
            app.refresh_console()
            await wait_for(pilot, lambda: not notice.display, 10, "the notice to expire")
    asyncio.run(drive())


def _live_console(events: list[dict]) -> tuple[ConsoleApp, LiveControl, FakeExecutor, OperatorGate]:
    plan = sample_plan()
    model = ConsoleModel(plan, quiet_alarm_s=None)
    model.add_events(events)
    gate = OperatorGate(poll_s=0.05)
    executor = FakeExecutor()
    control = LiveControl(executor, gate)
    app = ConsoleApp(model, control)
    gate.on_change = app.nudge
    return app, control, executor, gate


def _ask_registration(app: ConsoleApp, gate: OperatorGate, answers: list) -> threading.Thread:
    def ask() -> None:  # as the executor does at the gate: the question event, the hook, the answer event
        app.model.add_event(event(3.3, "command", f"waiting for the operator: {REGISTRATION_QUESTION}", gate="registration",
                                  question=REGISTRATION_QUESTION))
        answer = gate.confirm("registration", REGISTRATION_QUESTION)
        answers.append(answer)
        app.model.add_event(event(4.0, "command", "operator answered: registration", gate="registration", answer=answer))
    thread = threading.Thread(target=ask, daemon=True)
    thread.start()
    return thread


@pytest.mark.parametrize("keys, expected", [(("a", "y"), True), (("x", "y"), False)], ids=["accept", "decline"])
def test_the_registration_gate_is_answered_by_keys(keys, expected):
    app, control, _executor, gate = _live_console(preflight_events())
    answers: list[bool] = []

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            control.preflight()
            thread = _ask_registration(app, gate, answers)
            await wait_for(pilot, lambda: control.pending_gate == "registration", 10, "the registration gate")
            await _shows(pilot, app, "two beliefs disagree on", "WAITING", "disagree by 1.8 m")
            assert app.check_action("accept_registration", ()) and not app.check_action("arm", ())
            await pilot.press(keys[0])
            if keys[0] == "a":
                await _shows(pilot, app, "y yes", "Fly on this registration?", "two beliefs of where it is disagree on")
            else:
                await _shows(pilot, app, "y yes", "without flying on this registration")
            assert gate.pending is not None  # nothing answered before the dialog's yes
            await pilot.press(keys[1])
            thread.join(5)
            assert answers == [expected] and gate.asked == [("registration", expected)]
            await wait_for(pilot, lambda: "WAITING" not in screen_text(app), 10, "the question bar to close")
    asyncio.run(drive())


def test_the_rovs_panel_shows_the_registration_and_its_sigma():
    plan = sample_plan()
    model = console_model(plan, until_s=3.0)
    app = ConsoleApp(model, DisplayOnlyControl())

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            model.add_event(registration_event(5.2, "start", 0.3))
            app.nudge()
            await wait_for_text(pilot, app, "AUV BlueROV2 reg start ±0.30 m", 10)
            model.add_event(registration_event(20.0, "origin", None, level="warning", shift_m=0.8))
            app.nudge()
            await wait_for_text(pilot, app, "reg origin ±?", 10)
            assert "registration" in str(app._q("#notice").render())  # a doubted registration is a notice too
    asyncio.run(drive())


def test_done_and_holding_the_release_key_releases_both_through_the_executor():
    app, control, executor, _gate = _live_console(done_holding_events())

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            control.preflight()  # the executor's thread: it stays until released
            await wait_for(pilot, lambda: all(needle in screen_text(app) for needle in ("HOLDING AT GOALS", "press L", "Release")),
                           10, "the hold at the goals on the question bar, L in the footer")
            assert app.check_action("release", ()) and not app.check_action("abort", ())
            await pilot.press("L")
            await wait_for_text(pilot, app, "Release both vehicles?", 10)
            assert "release" not in executor.calls  # asks first
            await pilot.press("y")
            await wait_for(pilot, lambda: control.finished, 10, "the executor to end after the release")
            assert executor.calls == ["run", "release"]
            app.model.add_event(event(60.0, "release", "asv: HOLD, its failsafe acts in 10 s; auv: SURFACE after 30 s", "warning"))
            app.nudge()
            await wait_for(pilot, lambda: "SURFACE after 30 s" in str(app._q("#notice").render()), 10, "the release on the notice line")
            await wait_for(pilot, lambda: "HOLDING AT GOALS" not in screen_text(app), 10, "the hold line to go")
            assert not app.check_action("release", ())
            await pilot.press("3")
            await wait_for_text(pilot, app, "SURFACE after 30 s", 10)  # and in the event log
    asyncio.run(drive())


def test_quitting_while_both_hold_at_their_goals_asks_to_release_them():
    app, control, executor, _gate = _live_console(done_holding_events())

    async def drive() -> None:
        async with app.run_test(size=SIZE) as pilot:
            control.preflight()
            await wait_for_text(pilot, app, "HOLDING AT GOALS", 10)
            await pilot.press("q")
            await wait_for_text(pilot, app, "Quit and release both vehicles?", 10)
            await pilot.press("n")  # no: nothing changes, they stay held
            await pilot.pause(0.3)
            assert executor.calls == ["run"] and not control.finished and app.is_running
            await pilot.press("q")
            await wait_for_text(pilot, app, "Quit and release both vehicles?", 10)
            await pilot.press("y")
            await wait_for(pilot, lambda: control.finished, 10, "the executor to end")
            await wait_for(pilot, lambda: not app.is_running, 10, "the console to quit")
            assert executor.calls[:2] == ["run", "release"]
    asyncio.run(drive())
