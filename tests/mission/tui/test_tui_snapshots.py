"""Snapshots of the console's main screens at 80 x 24 and 160 x 48 (pytest-textual-snapshot).

Fed synthetic, deterministic snapshots and events (``tui_samples``), no simulator: the
console while running, the preflight checklist filling in, the event log, a lost link with
a failsafe acting (its notice on the notice line, over nothing), the arm confirmation, the
help, contacts after arming with the failed outcome, the registration gate, and the plan
flown with both holding at their goals. Update after a deliberate change
with ``pytest tests/mission/test_tui_snapshots.py --snapshot-update`` and look at the SVGs.
"""

from __future__ import annotations

import pytest

from mission.tui.app import ConsoleApp
from mission.tui.model import ConsoleModel
from tests.support.tui_samples import (REGISTRATION_QUESTION, DisplayOnlyControl, console_model, contact_event, done_holding_events,
                         event, mission_events, preflight_events, registration_event, sample_plan, snapshot)

SIZES = [pytest.param((80, 24), id="80x24"), pytest.param((160, 48), id="160x48")]


def _running() -> ConsoleApp:
    plan = sample_plan()
    return ConsoleApp(console_model(plan), DisplayOnlyControl())


def _preflight() -> ConsoleApp:
    plan = sample_plan()
    model = ConsoleModel(plan, quiet_alarm_s=None)
    for e in preflight_events(count=9):
        model.add_event(e)
    model.add_standby({v: s for v, s in snapshot(plan, 0.0, asv={"armed": False, "mode": "HOLD"},
                                                 auv={"armed": False, "mode": "ALT_HOLD"})["vehicles"].items()})
    return ConsoleApp(model, DisplayOnlyControl())


def _alarm() -> ConsoleApp:
    plan = sample_plan()
    model = console_model(plan, until_s=24.0)
    model.add_events([
        event(25.0, "link", "link to auv lost", "warning", "auv"),
        event(26.6, "failsafe", "link to auv lost (nothing heard for 1.6 s): hold", "critical", "auv", failsafe="link", action="hold"),
        event(26.7, "hold", "HOLD: accepted (link to auv lost)", "warning", "asv", ok=True),
        event(26.8, "hold", "auv unreachable (link to auv lost): it keeps its last target until its own failsafes act", "warning", "auv"),
        event(26.9, "state", "holding: link to auv lost", state="holding", reason="link to auv lost (nothing heard for 1.6 s)"),
    ])
    model.add_snapshot(snapshot(plan, 24.0, state="holding", reason="link to auv lost (nothing heard for 1.6 s)",
                                asv={"mode": "HOLD"}, auv={"connected": False, "link_age_s": 4.2}))
    return ConsoleApp(model, DisplayOnlyControl())


def _arm_gate() -> ConsoleApp:
    plan = sample_plan()
    question = "Preflight passed (1 warning). Arm both vehicles for sample.json?"
    events = preflight_events() + [event(3.2, "state", "ready: preflight passed", state="ready", reason="preflight passed"),
                                   event(3.3, "command", f"waiting for the operator: {question}", gate="arm", question=question)]
    model = ConsoleModel(plan, quiet_alarm_s=None)
    model.add_events(events)
    return ConsoleApp(model, DisplayOnlyControl(pending_gate="arm", question=question))


def _contacts_failed() -> ConsoleApp:
    plan = sample_plan()
    reason = "plan flown, but 2 contacts after arming: auv: AUV hit obstacle N-0.9 E-3.0 D6.2; auv: Tether snag at N3.1 E4.0"
    events = mission_events() + [registration_event(5.2), contact_event(30.0, "AUV hit obstacle N-0.9 E-3.0 D6.2"),
                                 contact_event(31.0, "Tether snag at N3.1 E4.0"),
                                 event(50.0, "state", f"failed: {reason}", "error", state="failed", reason=reason)]
    model = console_model(plan, until_s=40.0, events=events, state="failed", reason=reason)
    return ConsoleApp(model, DisplayOnlyControl(finished=True))  # the mission over: its executor has returned


def _done_holding() -> ConsoleApp:
    plan = sample_plan()
    reason = "mission complete; both holding at their goals until released"
    model = console_model(plan, until_s=40.0, events=done_holding_events(), state="done", reason=reason)
    return ConsoleApp(model, DisplayOnlyControl())


def _registration_gate() -> ConsoleApp:
    plan = sample_plan()
    events = preflight_events() + [event(3.2, "state", "ready: preflight passed", state="ready", reason="preflight passed"),
                                   event(3.3, "command", f"waiting for the operator: {REGISTRATION_QUESTION}", gate="registration",
                                         question=REGISTRATION_QUESTION)]
    model = ConsoleModel(plan, quiet_alarm_s=None)
    model.add_events(events)
    return ConsoleApp(model, DisplayOnlyControl(pending_gate="registration", question=REGISTRATION_QUESTION))


@pytest.mark.parametrize("size", SIZES)
def test_console_while_running(snap_compare, size):
    assert snap_compare(_running(), terminal_size=size)


@pytest.mark.parametrize("size", SIZES)
def test_console_focused_on_the_rov_with_the_side_view(snap_compare, size):
    assert snap_compare(_running(), press=["f", "f", "v"], terminal_size=size)


@pytest.mark.parametrize("size", SIZES)
def test_preflight_checklist_filling_in(snap_compare, size):
    assert snap_compare(_preflight(), press=["2"], terminal_size=size)


@pytest.mark.parametrize("size", SIZES)
def test_event_log_filtered_to_warnings(snap_compare, size):
    assert snap_compare(_alarm(), press=["3", "l", "l"], terminal_size=size)


@pytest.mark.parametrize("size", SIZES)
def test_lost_link_and_failsafe_on_the_console(snap_compare, size):
    assert snap_compare(_alarm(), terminal_size=size)


@pytest.mark.parametrize("size", SIZES)
def test_arm_gate_with_its_confirmation(snap_compare, size):
    assert snap_compare(_arm_gate(), press=["2", "a"], terminal_size=size)


def test_help(snap_compare):
    assert snap_compare(_running(), press=["question_mark"], terminal_size=(80, 24))


@pytest.mark.parametrize("size", SIZES)
def test_contacts_after_arming_and_the_failed_outcome(snap_compare, size):
    assert snap_compare(_contacts_failed(), terminal_size=size)


def test_registration_gate_with_its_confirmation(snap_compare):
    assert snap_compare(_registration_gate(), press=["a"], terminal_size=(80, 24))


def test_done_with_both_holding_at_their_goals(snap_compare):
    assert snap_compare(_done_holding(), terminal_size=(80, 24))
