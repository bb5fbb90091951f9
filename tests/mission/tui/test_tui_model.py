"""The console's model: snapshots, events, the checklist, the question, tracks and alarms."""

from __future__ import annotations

import threading

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.tui.model import ConsoleModel
from tests.support.tui_samples import event, mission_events, plan_dict, preflight_events, sample_plan, snapshot


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_state_reason_and_elapsed_follow_the_snapshots():
    plan = sample_plan()
    model = ConsoleModel(plan)
    assert model.view().state == "idle"
    model.add_snapshot(snapshot(plan, 0.0, state="approach", reason="to the plan"))
    model.add_snapshot(snapshot(plan, 5.0, state="running", reason="plan 0"))
    view = model.view()
    assert (view.state, view.reason) == ("running", "plan 0")
    assert view.elapsed_s == 5.0  # vehicle seconds since the approach began


def test_the_checklist_fills_in_as_items_come_and_a_new_preflight_clears_it():
    model = ConsoleModel()
    for e in preflight_events(count=4):
        model.add_event(e)
    items = model.view().checklist
    assert [(i.name, i.vehicle) for i in items] == [("link", "asv"), ("link", "auv"), ("distinct_ids", None), ("firmware", "asv")]
    model.add_event(event(9, "preflight", "[WARN] battery", "warning", "auv", item="battery", passed=False, blocking=False, reason="low"))
    assert model.view().checklist[-1].mark == "warn"
    model.add_event(event(10, "state", "done", state="done", reason="x"))
    model.add_event(event(11, "state", "preflight", state="preflight", reason="again"))
    assert model.view().checklist == ()


def test_the_question_opens_with_the_waiting_event_and_closes_with_the_answer():
    model = ConsoleModel()
    model.add_event(event(1, "command", "waiting for the operator: Arm?", gate="arm", question="Arm?"))
    assert model.view().prompt is not None and model.view().prompt.gate == "arm"
    model.add_event(event(2, "command", "operator confirmed: arm", gate="arm", answer=True))
    assert model.view().prompt is None


def test_events_are_kept_newest_first_with_a_sequence_and_a_bound():
    model = ConsoleModel(max_events=10)
    for e in mission_events():
        model.add_event(e)
    events = model.view().events
    assert len(events) == 10
    assert [e["seq"] for e in events] == sorted((e["seq"] for e in events), reverse=True)
    assert events[0]["text"].startswith("tether near")


def test_link_alarm_from_a_silent_heartbeat_or_a_lost_connection():
    plan = sample_plan()
    model = ConsoleModel(plan, link_alarm_s=2.0)
    model.add_snapshot(snapshot(plan, 3.0))
    assert model.alarms() == ()
    model.add_snapshot(snapshot(plan, 4.0, asv={"link_age_s": 3.5}))
    alarms = model.alarms()
    assert [a.key for a in alarms] == ["link:asv"] and alarms[0].level == "critical" and "3.5 s" in alarms[0].text
    model.add_snapshot(snapshot(plan, 5.0, auv={"connected": False, "link_age_s": 7.0}))
    assert [a.key for a in model.alarms()] == ["link:auv"]


def test_failsafe_alarm_until_cleared_and_critical_ones_until_the_mission_flies_again():
    model = ConsoleModel()
    model.add_event(event(1, "failsafe", "link to auv lost: hold", "critical", "auv", failsafe="link", action="hold"))
    model.add_event(event(1.1, "failsafe", "auv slow: warn", "warning", "auv", failsafe="lag", action="warn"))
    assert {a.key: a.level for a in model.alarms()} == {"failsafe:link:auv": "critical", "failsafe:lag:auv": "warning"}
    model.add_event(event(2, "failsafe", "lag failsafe cleared on auv", "info", "auv", failsafe="lag", cleared=True))
    assert [a.key for a in model.alarms()] == ["failsafe:link:auv"]
    model.add_event(event(3, "state", "holding", state="holding", reason="link to auv lost"))
    assert [a.key for a in model.alarms()] == ["failsafe:link:auv"]
    model.add_event(event(4, "state", "running", state="running", reason="resumed"))
    assert model.alarms() == ()


def test_tether_at_its_limit_is_an_alarm():
    plan = sample_plan()
    model = ConsoleModel(plan)
    s = snapshot(plan, 10.0)
    s["tether"] = dict(s["tether"], ratio=0.992, level="limit")
    model.add_snapshot(s)
    assert [a.key for a in model.alarms()] == ["tether"] and "99%" in model.alarms()[0].text


def test_an_executor_gone_quiet_while_flying_is_an_alarm():
    plan, clock = sample_plan(), Clock()
    model = ConsoleModel(plan, quiet_alarm_s=3.0, clock=clock)
    model.add_snapshot(snapshot(plan, 1.0))
    clock.t += 2.0
    assert model.alarms() == ()
    clock.t += 2.0
    assert [a.key for a in model.alarms()] == ["quiet"]
    model.add_snapshot(snapshot(plan, 2.0, state="done"))
    clock.t += 10.0
    assert model.alarms() == ()


def test_standby_status_fills_in_only_while_the_executors_picture_is_stale():
    plan, clock = sample_plan(), Clock()
    model = ConsoleModel(plan, stale_s=1.0, clock=clock)
    standby = {"asv": {"mode": "HOLD", "link": {"connected": True, "heartbeat_age_s": 0.2}}}
    model.add_standby(standby)
    assert model.view().vehicles["asv"]["mode"] == "HOLD"
    model.add_snapshot(snapshot(plan, 1.0))
    model.add_standby(standby)
    assert model.view().vehicles["asv"]["mode"] == "GUIDED"
    clock.t += 1.5
    model.add_standby(standby)
    assert model.view().vehicles["asv"]["mode"] == "HOLD"


def test_a_replan_event_carrying_a_plan_replaces_the_drawn_plan():
    model = ConsoleModel(sample_plan())
    new = plan_dict(duration_s=30.0, samples=31)
    model.add_event(event(5, "replan", "plan 1: 30.0 s", "info", plan_id=1, plan=new))
    view = model.view()
    assert view.plan_id == 1 and float(view.plan.t_s[-1]) == 30.0
    model.add_event(event(6, "replan", "broken", "info", plan_id=2, plan={"format": "nope"}))
    assert model.view().plan_id == 1  # a plan that does not parse is ignored


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(0, 10)), min_size=1, max_size=300),
       st.integers(4, 50))
def test_tracks_keep_both_ends_stay_bounded_and_thin_by_distance(points, cap):
    model = ConsoleModel(track_step_m=0.5, max_track_points=cap)
    for p in points:
        model.add_snapshot({"state": "running", "vehicles": {"asv": {"estimate": {"position_ned": list(p)}, "link": {"connected": True}}}})
    track = model.view().tracks["asv"]
    assert 1 <= len(track) <= cap + 1
    assert np.allclose(track[0], points[0])
    if len(points) <= cap:  # nothing thinned: each point is a step away from the one before
        steps = np.linalg.norm(np.diff(track, axis=0), axis=1)
        assert np.all(steps >= 0.5 - 1e-9)
    assert np.linalg.norm(track[-1] - np.asarray(points[-1])) < 0.5  # the last point is where it is now, within a step


def test_feeding_from_several_threads_loses_nothing():
    plan = sample_plan()
    model = ConsoleModel(plan, max_events=100_000)

    def events(k: int) -> None:
        for i in range(500):
            model.add_event(event(i, "info", f"{k}-{i}"))

    def snapshots() -> None:
        for i in range(200):
            model.add_snapshot(snapshot(plan, i * 0.2))
    threads = [threading.Thread(target=events, args=(k,)) for k in range(3)] + [threading.Thread(target=snapshots)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    view = model.view()
    assert len(view.events) == 1500 and len({e["seq"] for e in view.events}) == 1500
    assert abs(view.snapshot["plan_time_s"] - 39.8) < 1e-9


def test_contacts_after_arming_latch_one_alarm_until_acknowledged_and_a_new_one_raises_it():
    from tests.support.tui_samples import contact_event

    plan = sample_plan()
    model = ConsoleModel(plan)
    model.add_event(contact_event(30.0, "AUV hit obstacle N-0.9 E-3.0 D6.2"))
    model.add_snapshot(snapshot(plan, 12.0))
    alarms = model.alarms()
    assert [(a.key, a.level, a.latched) for a in alarms] == [("contact", "critical", True)]
    assert alarms[0].text == "CONTACT auv: AUV hit obstacle N-0.9 E-3.0 D6.2"
    assert model.acknowledge() == 1 and model.alarms() == () and model.acknowledge() == 0
    model.add_event(contact_event(31.0, "Tether snag", vehicle="asv"))
    model.add_event(contact_event(32.0, "AUV hit obstacle N1 E2 D5"))
    assert [a.text for a in model.alarms()] == ["CONTACT auv: AUV hit obstacle N1 E2 D5 (+1 more)"]
    assert model.view().contacts == 3
    model.add_event(event(40, "state", "preflight", state="preflight", reason="again"))
    assert model.alarms() == () and model.view().contacts == 0  # a new mission starts clean


def test_a_failed_mission_is_a_latched_alarm_an_aborted_one_is_not():
    model = ConsoleModel()
    model.add_event(event(1, "state", "aborted", state="aborted", reason="stopped by the operator"))
    assert model.alarms() == ()
    model = ConsoleModel()
    model.add_event(event(1, "state", "failed", "error", state="failed", reason="plan flown, but 1 contact after arming"))
    assert [(a.key, a.latched) for a in model.alarms()] == [("failed", True)] and "MISSION FAILED" in model.alarms()[0].text
    model.acknowledge()
    assert model.alarms() == () and model.view().state == "failed"


def test_the_latest_registration_is_kept_with_its_sigma():
    from tests.support.tui_samples import registration_event

    model = ConsoleModel()
    assert model.view().registration is None
    model.add_event(registration_event(5.0, "start", 0.3))
    model.add_event(registration_event(9.0, "N,E", None, level="warning", shift_m=1.25))
    reg = model.view().registration
    assert (reg.how, reg.sigma_m, reg.shift_m, reg.level) == ("N,E", None, 1.25, "warning")
    assert reg.offset_ned_m == (0.2, -0.1, 0.0)
    model.add_event(event(10, "registration", "odd", "info", "auv", how="ugps", sigma_m="x", offset_ned=[1, 2]))
    reg = model.view().registration
    assert (reg.how, reg.sigma_m, reg.offset_ned_m) == ("ugps", None, None)  # malformed fields show as unknown


def test_the_consoles_own_notes_go_into_the_event_log_at_the_latest_log_time():
    model = ConsoleModel()
    model.add_event(event(7.0, "info", "something"))
    model.add_note("preflight running", "info")
    newest = model.view().events[0]
    assert (newest["kind"], newest["text"], newest["log_time_s"]) == ("console", "preflight running", model.view().events[1]["log_time_s"])
