"""The panels' text: what is shown, in which colour, and '-' for what is unknown."""

from __future__ import annotations

from mission.tui import format as fmt
from mission.tui.model import ConsoleModel
from tests.support.tui_samples import event, sample_plan, snapshot


def _styles(text) -> set[str]:
    return {str(span.style) for span in text.spans}


def _style_of(text, needle: str) -> str:
    start = text.plain.index(needle)
    return " ".join(str(s.style) for s in text.spans if s.start <= start < s.end)


def test_vehicle_lines_show_link_mode_battery_fix_lock_depth_health_position_and_deviation():
    plan = sample_plan()
    s = snapshot(plan, 10.0)
    boat = fmt.vehicle_lines("asv", s["vehicles"]["asv"]).plain
    rov = fmt.vehicle_lines("auv", s["vehicles"]["auv"]).plain
    for needle in ("link", "hb 0.3 s", "GUIDED", "ARMED", "bat 87%", "16.1V", "3D fix", "EKF ok", "dev 0.22 m", "spd"):
        assert needle in boat, needle
    for needle in ("DVL lock", "depth", "bat 64%", "loss 2%"):
        assert needle in rov, needle
    assert "fix" not in rov  # the ROV has no GPS


def test_unknown_values_show_as_dashes_and_no_status_says_so():
    assert "no word" in fmt.vehicle_lines("asv", None).plain
    lines = fmt.vehicle_lines("auv", {"link": {"connected": True, "heartbeat_age_s": None}, "mode": "", "dvl_lock": None}).plain
    assert "hb -" in lines and "bat -" in lines and "DVL -" in lines and "EKF BAD" in lines


def test_colours_say_how_urgent():
    plan = sample_plan()
    s = snapshot(plan, 10.0, asv={"link_age_s": 5.0})
    boat = fmt.vehicle_lines("asv", s["vehicles"]["asv"], link_alarm_s=2.0)
    assert "red" in _style_of(boat, "5.0 s")
    s["vehicles"]["auv"]["battery_pct"] = 20.0
    assert "red" in _style_of(fmt.vehicle_lines("auv", s["vehicles"]["auv"]), "20%")
    lost = fmt.vehicle_lines("auv", dict(s["vehicles"]["auv"], link={"connected": False, "heartbeat_age_s": 9.0}))
    assert "LINK LOST" in lost.plain and "red" in _style_of(lost, "LINK LOST")


def test_the_tether_gauge_changes_colour_at_its_thresholds():
    base = {"distance_m": 5.0, "length_m": 9.0, "slack_m": 4.0, "clearance_m": 0.8}
    colours = {}
    for ratio, level in ((0.5, "ok"), (0.92, "ok"), (0.97, "near"), (0.995, "limit"), (1.02, "over")):
        gauge = fmt.tether_gauge(dict(base, ratio=ratio, level=level))
        colours[ratio] = _style_of(gauge, "█")
        assert f"{100 * ratio:3.0f}%" in gauge.plain and level in gauge.plain
    assert colours[0.5] == "green" and colours[0.92] == "yellow" and colours[0.97] == "yellow"
    assert "red" in colours[0.995] and "red" in colours[1.02]
    assert fmt.tether_level({"ratio": 0.97}) == "near"  # from the ratio when the level is missing
    assert "not known" in fmt.tether_gauge(None).plain


def test_mission_lines_show_state_reason_elapsed_waypoint_skew_and_replans():
    plan = sample_plan()
    model = ConsoleModel(plan)
    model.add_snapshot(snapshot(plan, 0.0, state="approach", reason="to the plan"))
    model.add_snapshot(snapshot(plan, 12.5, reason="plan 0 from t = 0.0 s"))
    text = fmt.mission_lines(model.view(), live=True).plain
    for needle in ("running: plan 0 from t = 0.0 s", "elapsed 0:12.5", "plan 12.5/40.0 s", "wp 4/9", "skew 0.18 s", "replans 0"):
        assert needle in text, needle


def test_the_question_says_which_key_answers_it():
    model = ConsoleModel()
    model.add_event(event(1, "command", "waiting", gate="start", question="Fly them?"))
    prompt = fmt.prompt_text(model.view().prompt, live=True).plain
    assert "Fly them?" in prompt and "press s to start" in prompt
    assert "press" not in fmt.prompt_text(model.view().prompt, live=False).plain  # a replay answers nothing


def test_event_filter_by_words_level_and_kind():
    e = event(3, "failsafe", "link to auv lost: hold", "critical", "auv", failsafe="link")
    assert fmt.matches(e, text="AUV lost")
    assert not fmt.matches(e, text="asv")
    assert fmt.matches(e, min_level="error") and not fmt.matches(dict(e, level="info"), min_level="warning")
    assert fmt.matches(e, kinds=frozenset({"failsafe"})) and not fmt.matches(e, kinds=frozenset({"statustext"}))
    line = fmt.event_line(e, t0_log_s=e["log_time_s"] - 72.5)
    assert line.plain.startswith("+1:12.5 CRIT failsafe") and "[auv]" in line.plain
    assert fmt.event_line(e, e["log_time_s"], compact=True).plain.startswith("+0:00.0 C [auv] link")


def test_the_checklist_counts_passes_warnings_and_failures():
    model = ConsoleModel()
    model.add_event(event(1, "preflight", "", "info", "asv", item="link", passed=True, blocking=True, reason="heard"))
    model.add_event(event(2, "preflight", "", "warning", "auv", item="battery", passed=False, blocking=False, reason="low"))
    model.add_event(event(3, "preflight", "", "error", "asv", item="gps_fix", passed=False, blocking=True, reason="no fix"))
    text = fmt.checklist_lines(model.view().checklist, state="failed")
    assert "3 items: 1 passed, 1 warnings, 1 failed" in text.plain
    assert "red" in _style_of(text, "FAIL") and "yellow" in _style_of(text, "WARN") and "green" in _style_of(text, "PASS")
    assert "press p" in fmt.checklist_lines((), state="idle").plain


def test_the_registration_label_says_how_and_its_sigma():
    from mission.tui.model import Registration

    reg = Registration("start", 0.3, (0.0, 0.0, 0.0), 0.0, "info", "")
    assert fmt.registration_label(reg).plain == "reg start ±0.30 m" and _style_of(fmt.registration_label(reg), "reg") == "green"
    doubted = Registration("origin", None, None, 1.2, "warning", "")
    assert fmt.registration_label(doubted).plain == "reg origin ±?" and _style_of(fmt.registration_label(doubted), "reg") == "yellow"
    assert fmt.registration_label(doubted, wide=True).plain == "reg origin ±? moved 1.20 m"
    assert fmt.registration_label(None).plain == ""


def test_a_finished_mission_says_why_on_the_status_line_within_its_width():
    model = ConsoleModel()
    reason = "plan flown, but 2 contacts after arming: auv: AUV hit obstacle N-0.9 E-3.0 D6.2; auv: Tether snag at N3 E4"
    model.add_event(event(1, "state", "failed", "error", state="failed", reason=reason))
    line = fmt.status_line(model.view(), mode="live", screen="console", width=80)
    assert line.plain.startswith(" FAILED  plan flown, but 2 contacts") and line.plain.endswith("…  [console]")
    assert len(line.plain) <= 80 and "red" in _style_of(line, "plan flown")
    assert reason in fmt.status_line(model.view(), mode="live", screen="console").plain  # no width: all of it


def test_the_prompt_says_that_accepting_the_registration_flies_on_disagreeing_beliefs_and_how_to_release():
    model = ConsoleModel()
    model.add_event(event(1, "command", "waiting", gate="registration", question="Positions disagree by 1.8 m. Arm?"))
    prompt = fmt.prompt_text(model.view().prompt, live=True).plain
    assert "disagree by 1.8 m" in prompt and "press a to accept: fly on a registration two beliefs disagree on" in prompt
    holding = fmt.prompt_text(None, live=True, holding_at_goals=True).plain
    assert "HOLDING AT GOALS" in holding and "press L to release" in holding
    assert "press" not in fmt.prompt_text(None, live=False, holding_at_goals=True).plain
    assert fmt.prompt_text(None, live=True).plain == ""


def test_the_alarm_line_names_the_key_that_acknowledges_latched_alarms():
    from mission.tui.model import Alarm

    assert "acknowledge" not in fmt.alarm_line([Alarm("link:asv", "critical", "LINK LOST asv")]).plain
    line = fmt.alarm_line([Alarm("contact", "critical", "CONTACT auv: hit", latched=True)])
    assert line.plain.endswith("c: acknowledge")
