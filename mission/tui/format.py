"""The console's panels as Rich text, from the model's view (no textual here).

Colours carry meaning: green is fine, yellow needs a look, red needs action now. Units are
in the text (m, m/s, s, %, V); positions are plan-frame NED metres. Every function takes
what may be missing as ``None`` and shows ``-`` for it.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

from rich.text import Text

from mission.tui.model import Alarm, ChecklistItem, ConsoleView, Prompt, Registration, level_rank

STATE_STYLES = {
    "idle": "bold white on grey23", "preflight": "bold white on dark_blue", "ready": "bold black on cyan",
    "arming": "bold black on yellow", "approach": "bold white on dark_magenta", "running": "bold black on green",
    "paused": "bold black on yellow", "holding": "bold black on dark_orange", "done": "bold white on dark_green",
    "aborted": "bold white on red3", "failed": "bold white on red3",
}
LEVEL_STYLES = {"debug": "grey50", "info": "", "warning": "yellow", "error": "bold red", "critical": "bold white on red3"}
GPS_FIX = {0: "no GPS", 1: "no fix", 2: "2D fix", 3: "3D fix", 4: "DGPS", 5: "RTK float", 6: "RTK fixed"}
VEHICLE_NAMES = {"asv": "ASV BlueBoat", "auv": "AUV BlueROV2"}
GATE_KEYS = {"arm": "a to arm (x: do not arm)", "rearm": "a to arm again (x: abort)", "start": "s to start (x: do not start)",
             "disarm": "x to choose: disarm or leave holding",
             "registration": "a to accept: fly on a registration two beliefs disagree on (x: do not arm)"}
REGISTRATION_RISK = ("Accepting means flying the plan on a registration of the ROV that two beliefs of where it is "
                     "disagree on: its plan-frame position may be off by their difference.")
NOTICE_STYLES = {"information": ("bold black on cyan", ""), "warning": ("bold black on yellow", "yellow"),
                 "error": ("bold white on red3", "bold red")}


def _num(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


def _vec(value: Any) -> tuple[float, float, float] | None:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        return None
    out = tuple(_num(x) for x in value)
    return None if any(x is None for x in out) else out  # type: ignore[return-value]


def fmt(value: Any, spec: str = ".1f", unit: str = "") -> str:
    """``value`` formatted, or ``-`` when unknown."""
    x = _num(value)
    return "-" if x is None else f"{x:{spec}}{unit}"


def norm(value: Any) -> float | None:
    v = _vec(value)
    return None if v is None else math.sqrt(sum(x * x for x in v))


def clock(seconds: float | None) -> str:
    """``m:ss.s`` (or ``h:mm:ss`` past an hour)."""
    if seconds is None or not math.isfinite(seconds):
        return "-"
    s = max(0.0, seconds)
    if s >= 3600:
        return f"{int(s // 3600)}:{int(s % 3600 // 60):02d}:{int(s % 60):02d}"
    return f"{int(s // 60)}:{s % 60:04.1f}"


def _part(d: Any, key: str) -> dict[str, Any]:
    value = d.get(key) if isinstance(d, dict) else None
    return value if isinstance(value, dict) else {}


# ---------------------------------------------------------------------- status and alarms

def status_line(view: ConsoleView, *, mode: str, screen: str, width: int | None = None) -> Text:
    """The top line: state badge, plan time, waypoint, the screen's name and the mode. A
    finished mission shows why it ended instead of the plan time (red when it failed),
    shortened to fit ``width`` cells so that the screen's name stays."""
    s = view.snapshot or {}
    text = Text()
    text.append(f" {view.state.upper()} ", STATE_STYLES.get(view.state, "bold"))
    if view.finished:
        tail = f"  [{screen}]" + (f"  {mode}" if mode != "live" else "")
        reason = view.reason or "no reason given"
        room = None if width is None else max(8, width - len(text.plain) - len(tail) - 1)
        if room is not None and len(reason) > room:
            reason = reason[:room - 1] + "…"
        text.append(" " + reason, "bold red" if view.state == "failed" else ("yellow" if view.state == "aborted" else "green"))
        text.append(f"  [{screen}]", "bold")
        if mode != "live":
            text.append(f"  {mode}", "bold magenta")
        return text
    plan_t, duration = _num(s.get("plan_time_s")), _num(s.get("plan_duration_s"))
    if duration is None and view.plan is not None:
        duration = float(view.plan.t_s[-1])
    text.append(f" plan {fmt(plan_t)}/{fmt(duration)} s")
    index, count = s.get("waypoint_index"), s.get("waypoint_count")
    if isinstance(index, int) and isinstance(count, int):
        text.append(f"  wp {min(index + 1, count)}/{count}")
    text.append(f"  [{screen}]", "bold")
    if mode != "live":
        text.append(f"  {mode}", "bold magenta")
    return text


def alarm_line(alarms: Iterable[Alarm], *, ack_key: str = "c") -> Text:
    """Every alarm on one line, the critical first, in colour; with the key that acknowledges
    the latched ones when there are any."""
    text = Text()
    latched = False
    for i, alarm in enumerate(alarms):
        if i:
            text.append("  ")
        text.append(f" {alarm.text} ", "bold white on red3" if alarm.level == "critical" else "bold black on yellow")
        latched = latched or alarm.latched
    if latched:
        text.append(f"  {ack_key}: acknowledge", "bold red")
    return text


def prompt_text(prompt: Prompt | None, *, live: bool, holding_at_goals: bool = False) -> Text:
    """The question the executor waits on and the key that answers it; or, once the plan is
    flown and the executor keeps both holding at their goals, the key that releases them."""
    text = Text()
    if prompt is None:
        if holding_at_goals:
            text.append(" HOLDING AT GOALS ", "bold black on yellow")
            text.append(" both vehicles hold at their goals under CoralGuide", "yellow")
            if live:
                text.append("  press L to release them (q: quit, releasing them)", "bold yellow")
        return text
    text.append(" WAITING ", "bold black on yellow")
    text.append(f" {prompt.question}", "yellow")
    if live:
        text.append(f"  press {GATE_KEYS.get(prompt.gate, prompt.gate)}", "bold yellow")
    return text


def registration_label(registration: Registration | None, *, wide: bool = False) -> Text:
    """``reg start ±0.30 m`` (``±?`` when its sigma is not known), yellow when the executor
    doubts it; wide, also how far it moved the ROV's frame. Empty before any registration."""
    text = Text()
    if registration is None:
        return text
    sigma = "±?" if registration.sigma_m is None else f"±{registration.sigma_m:.2f} m"
    style = "yellow" if level_rank(registration.level) >= level_rank("warning") else "green"
    text.append(f"reg {registration.how} {sigma}", style)
    if wide and registration.shift_m is not None and registration.shift_m >= 0.005:
        text.append(f" moved {registration.shift_m:.2f} m", style)
    return text


def notice_text(message: str | Text, *, title: str = "", severity: str = "information") -> Text:
    """The notice line: a badge in the severity's colour, the title, the message."""
    badge, body = NOTICE_STYLES.get(severity, NOTICE_STYLES["information"])
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(f" {'!' if severity != 'information' else 'i'} ", badge)
    if title:
        text.append(f" {title}:", "bold")
    text.append(" ")
    text.append(message if isinstance(message, Text) else Text(str(message), style=body))
    return text


# ---------------------------------------------------------------------- mission

def mission_lines(view: ConsoleView, *, live: bool, idle_hint: str = "") -> Text:
    """State and why; elapsed against planned; waypoint; skew; replans; clock rate (three lines)."""
    s = view.snapshot or {}
    text = Text()
    text.append(f"{view.state}", STATE_STYLES.get(view.state, "bold"))
    reason = view.reason or (idle_hint if view.state == "idle" else "")
    if reason:
        text.append(f": {reason}")
    text.append("\n")
    duration = _num(s.get("plan_duration_s"))
    if duration is None and view.plan is not None:
        duration = float(view.plan.t_s[-1])
    text.append(f"elapsed {clock(view.elapsed_s)}  plan {fmt(s.get('plan_time_s'))}/{fmt(duration)} s")
    index, count = s.get("waypoint_index"), s.get("waypoint_count")
    if isinstance(index, int) and isinstance(count, int):
        text.append(f"  wp {min(index + 1, count)}/{count}")
    text.append("\n")
    skew = _num(s.get("skew_s"))
    text.append("skew ")
    text.append(fmt(skew, ".2f", " s"), "yellow" if skew is not None and skew > 1.0 else "")
    text.append(f"  replans {s.get('replans', 0) if isinstance(s.get('replans'), int) else '-'}")
    if view.contacts:
        text.append(f"  contacts {view.contacts}", "bold red")
    rate = _num(s.get("clock_rate"))
    if rate is not None:
        text.append("  clock ")
        text.append(f"x{rate:.2f}", "yellow" if rate < 0.99 and view.state == "running" else "")
    if view.plan_id:
        text.append(f"  plan #{view.plan_id}")
    return text


# ---------------------------------------------------------------------- vehicles

def _link(text: Text, link: dict[str, Any], link_alarm_s: float) -> None:
    age = _num(link.get("heartbeat_age_s"))
    connected = bool(link.get("connected"))
    if not connected:
        text.append("● LINK LOST" if age is not None else "● not heard", "bold white on red3")
    else:
        style = "green" if age is not None and age < 1.0 else ("yellow" if age is not None and age <= link_alarm_s else "bold red")
        text.append("● link", style)
    text.append("  hb ")
    text.append(fmt(age, ".1f", " s"), "bold red" if age is not None and age > link_alarm_s else "")
    loss = _num(link.get("loss_pct"))
    text.append(" loss ")
    text.append(fmt(loss, ".0f", "%"), "bold red" if loss and loss > 20 else ("yellow" if loss and loss > 5 else ""))


def _mode(text: Text, status: dict[str, Any]) -> None:
    mode = str(status.get("mode") or "-")
    style = "green" if mode == "GUIDED" else ("yellow" if mode in ("HOLD", "LOITER", "POSHOLD", "ALT_HOLD", "SURFACE") else "bold")
    text.append(mode, style)
    text.append(" ")
    text.append("ARMED" if status.get("armed") else "disarmed", "bold red" if status.get("armed") else "grey62")


def vehicle_lines(vehicle: str, status: dict[str, Any] | None, *, link_alarm_s: float = 2.0, wide: bool = False) -> Text:
    """One vehicle: link, mode, armed, battery, GPS fix or DVL lock and depth, estimator
    health, position and speed against the plan, deviation (and, wide, the setpoint)."""
    text = Text(no_wrap=True, overflow="ellipsis")
    if not isinstance(status, dict):
        text.append("no word from this vehicle yet", "grey62")
        return text
    _link(text, _part(status, "link"), link_alarm_s)
    text.append("  ")
    _mode(text, status)
    text.append("\n")
    battery = _num(status.get("battery_pct"))
    text.append("bat ")
    text.append(fmt(battery, ".0f", "%"), "bold red" if battery is not None and battery < 30 else ("yellow" if battery is not None and battery < 50 else ""))
    volts = _num(status.get("battery_v"))
    if volts is not None:
        text.append(f" {volts:.1f}V")
    text.append("  ")
    if vehicle == "asv" or status.get("gps_fix") is not None:
        fix = status.get("gps_fix")
        text.append(GPS_FIX.get(fix, f"fix {fix}") if isinstance(fix, int) else "GPS -", "green" if isinstance(fix, int) and fix >= 3 else "bold red")
        text.append("  ")
    if vehicle == "auv":
        lock = status.get("dvl_lock")
        text.append("DVL lock" if lock else ("DVL no lock" if lock is False else "DVL -"), "green" if lock else ("bold red" if lock is False else "grey62"))
        text.append("  ")
    ekf = bool(status.get("ekf_ok"))
    text.append("EKF ok" if ekf else "EKF BAD", "green" if ekf else "bold red")
    text.append("\n")
    estimate, plan = _part(status, "estimate") or _part(status, "autopilot"), _part(status, "plan")
    position, plan_position = _vec(estimate.get("position_ned")), _vec(plan.get("position_ned"))
    text.append("NED  " + (" ".join(f"{x:6.1f}" for x in position) if position else "     -      -      -"))
    depth = _num(status.get("depth_m"))
    if vehicle == "auv":
        text.append(f"  depth {fmt(depth, '.2f', ' m')}")
    text.append("\n")
    text.append("plan " + (" ".join(f"{x:6.1f}" for x in plan_position) if plan_position else "     -      -      -"))
    deviation = norm(status.get("deviation_ned_m"))
    text.append("  dev ")
    text.append(fmt(deviation, ".2f", " m"), "bold red" if deviation is not None and deviation > 1.5 else ("yellow" if deviation is not None and deviation > 0.5 else "green"))
    text.append("\n")
    text.append(f"spd {fmt(norm(estimate.get('velocity_ned')), '.2f')} m/s  plan {fmt(norm(plan.get('velocity_ned')), '.2f')} m/s")
    if wide:
        setpoint = _part(status, "setpoint")
        sp = _vec(setpoint.get("position_ned"))
        text.append("\nsetp " + (" ".join(f"{x:6.1f}" for x in sp) if sp else "     -      -      -"))
        text.append(f"  {fmt(norm(setpoint.get('velocity_ned')), '.2f')} m/s")
        std = _vec(estimate.get("position_std_m"))
        link = _part(status, "link")
        text.append(f"\nstd {' '.join(f'{x:.2f}' for x in std) if std else '-'} m  rtt {fmt(link.get('rtt_ms'), '.0f', ' ms')}"
                    f"  progress {fmt(status.get('progress_s'), '.1f', ' s')}")
    return text


# ---------------------------------------------------------------------- tether

def tether_level(tether: dict[str, Any]) -> str:
    """The executor's level (ok, near, limit, over), or one from the ratio when absent."""
    level = tether.get("level")
    if level in ("ok", "near", "limit", "over"):
        return level
    ratio = _num(tether.get("ratio")) or 0.0
    return "over" if ratio > 1.0 else "limit" if ratio >= 0.99 else "near" if ratio >= 0.96 else "ok"


def tether_style(tether: dict[str, Any]) -> str:
    level = tether_level(tether)
    ratio = _num(tether.get("ratio")) or 0.0
    if level in ("limit", "over"):
        return "bold red"
    if level == "near" or ratio >= 0.90:
        return "yellow"
    return "green"


def tether_gauge(tether: dict[str, Any] | None, *, width: int = 36) -> Text:
    """Distance over length as a bar coloured by the thresholds; slack and clearance."""
    text = Text(no_wrap=True, overflow="ellipsis")
    if not isinstance(tether, dict) or _num(tether.get("ratio")) is None:
        text.append("tether: not known until both vehicles are placed", "grey62")
        return text
    ratio = float(tether["ratio"])
    style = tether_style(tether)
    bar = max(8, width - 16)
    filled = min(bar, int(round(min(ratio, 1.0) * bar)))
    text.append("▕")
    text.append("█" * filled, style)
    text.append("·" * (bar - filled), "grey35")
    text.append("▏")
    text.append(f" {100 * ratio:3.0f}% {tether_level(tether)}", style)
    text.append("\n")
    text.append(f"{fmt(tether.get('distance_m'), '.1f')}/{fmt(tether.get('length_m'), '.1f')} m  slack {fmt(tether.get('slack_m'), '.1f', ' m')}")
    clearance = _num(tether.get("clearance_m"))
    text.append("  clear ")
    text.append(fmt(clearance, ".2f", " m"), "bold red" if clearance is not None and clearance < 0.05 else ("yellow" if clearance is not None and clearance < 0.3 else ""))
    return text


# ---------------------------------------------------------------------- events and checklist

def event_time(event: dict[str, Any], t0_log_s: float | None) -> str:
    t = _num(event.get("log_time_s"))
    return "   -   " if t is None or t0_log_s is None else f"+{clock(t - t0_log_s):>6s}"


def event_line(event: dict[str, Any], t0_log_s: float | None, *, compact: bool = False) -> Text:
    """``+0:12.3 WARN failsafe   [auv] link to auv lost``, coloured by level; ``compact``
    (narrow screens) drops the kind and writes the level as its initial."""
    level = str(event.get("level") or "info")
    style = LEVEL_STYLES.get(level, "")
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(event_time(event, t0_log_s) + " ", "grey62")
    text.append(f"{level[:1].upper()} " if compact else f"{level[:4].upper():4s} ", style)
    if not compact:
        text.append(f"{str(event.get('kind') or ''):10s} ", "cyan")
    if event.get("vehicle"):
        text.append(f"[{event['vehicle']}] ", "bold")
    text.append(str(event.get("text") or ""), style if level_rank(level) >= 2 else "")
    return text


def matches(event: dict[str, Any], *, text: str = "", min_level: str = "debug", kinds: frozenset[str] | None = None) -> bool:
    """Whether ``event`` passes the log's filter: words (all of them, in any field), least level, kinds."""
    if level_rank(event.get("level")) < level_rank(min_level):
        return False
    if kinds is not None and event.get("kind") not in kinds:
        return False
    if text:
        hay = " ".join(str(event.get(k) or "") for k in ("kind", "level", "vehicle", "text")).lower()
        return all(word in hay for word in text.lower().split())
    return True


MARKS = {"pass": ("PASS", "bold green"), "fail": ("FAIL", "bold white on red3"), "warn": ("WARN", "bold black on yellow")}


def checklist_lines(items: Iterable[ChecklistItem], *, state: str) -> Text:
    """The preflight items as they came, each pass/fail/warn with its reason."""
    text = Text(no_wrap=True, overflow="ellipsis")
    items = list(items)
    if not items:
        hint = "press p to run preflight" if state == "idle" else ("checking ..." if state == "preflight" else "no preflight items")
        text.append(hint, "grey62")
        return text
    for i, item in enumerate(items):
        if i:
            text.append("\n")
        label, style = MARKS[item.mark]
        text.append(f" {label} ", style)
        text.append(f" {item.name:16s} ")
        if item.vehicle:
            text.append(f"{item.vehicle}: ", "bold")
        text.append(item.reason)
    failed = sum(1 for i in items if i.mark == "fail")
    warned = sum(1 for i in items if i.mark == "warn")
    text.append("\n")
    text.append(f"{len(items)} items: {len(items) - failed - warned} passed, {warned} warnings, {failed} failed",
                "bold red" if failed else ("yellow" if warned else "green"))
    if state == "preflight":
        text.append("  (checking ...)", "grey62")
    return text
