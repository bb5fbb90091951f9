"""``ConsoleApp``: the operator's console (textual).

Three screens in one (a switcher under the same status, alarm and question bars): the
console (mission, both vehicles, tether gauge, top and side views, latest events), the
preflight checklist and the event log. The app redraws from the model on its own loop,
``refresh_hz`` times a second and at once when a feed nudges it; the views, the costliest
part, at most ``plot_hz``. Feeds never wait for it. From 120 x 36 cells on it takes the
room: both views, longer panels and log.

Keys are in the footer (only those that can act now) and in the help (``?``). Commands go
to the ``control``: a ``LiveControl`` (an executor) or a ``ReplayControl`` (a recorded run).
Arming, accepting a doubtful registration, returning to the start, aborting, releasing the
vehicles held at their goals and quitting a running mission ask to confirm.

Notices (``notify``, and each new error, failsafe or release event) go to the console's own
notice line under the top bars, never over the views (``mission.tui.notices``); the console's
own are kept in the event log too. Contacts after arming and a failed mission latch an
alarm until ``c`` acknowledges it.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.css.query import NoMatches
from textual.message import Message
from textual.widgets import ContentSwitcher, Footer, Input, Static

from coralguide.vehicles import VEHICLES
from mission.tui.commands import OperatorCommands
from mission.tui.model import ConsoleModel, ConsoleView, level_rank
from mission.tui.notices import Notices
from mission.tui.scene import SIDE, TOP
from mission.tui.screens import HelpScreen
from mission.tui.widgets import (AlarmBar, ChecklistPanel, EventList, MissionPanel, NoticeBar, PlanView, PromptBar,
                                 StatusBar, TetherPanel, VehiclePanel, LEGEND_NARROW, LEGEND_WIDE)

SCREENS = ("console", "preflight", "events")
SCREEN_TITLES = {"console": "console", "preflight": "preflight", "events": "event log"}
VIEW_MODES = ("top", "side", "both")
FOCUS_CYCLE = (None, "asv", "auv")
LEVEL_CYCLE = ("debug", "info", "warning", "error")
KIND_CYCLE: tuple[frozenset[str] | None, ...] = (
    None, frozenset({"statustext"}), frozenset({"failsafe", "hold", "link"}), frozenset({"state", "command", "arming"}),
    frozenset({"preflight", "registration"}), frozenset({"contact", "release"}), frozenset({"replan", "sync", "tether", "info"}),
    frozenset({"console"}))
WIDE_COLS, WIDE_ROWS = 120, 36


class Nudge(Message):
    """Something the operator must see now (posted from a feed's thread)."""


class ConsoleApp(OperatorCommands, App):
    """The console over a ``ConsoleModel``; ``control`` acts (see the module docstring)."""

    TITLE = "CoralGuide console"
    ENABLE_COMMAND_PALETTE = False
    CSS = """
    Screen { layout: vertical; }
    #top-bars { height: auto; }
    #switcher { height: 1fr; }
    #console { height: 1fr; }
    #left { width: 42; height: 1fr; overflow-y: auto; scrollbar-size-vertical: 1; }
    #mission { height: 4; }
    #asv, #auv { height: 6; }
    .-wide #asv, .-wide #auv, #asv.-focused, #auv.-focused { height: 8; }
    #tether { height: 3; }
    #right { width: 1fr; height: 1fr; }
    #views { height: 1fr; }
    #views PlanView { border: none; border-top: solid $primary-darken-1; border-title-style: bold; border-subtitle-align: right; }
    #legend { height: 1; padding: 0 1; text-wrap: nowrap; text-overflow: ellipsis; }
    #recent { height: 6; overflow: hidden; }
    .-wide #left { width: 56; }
    .-wide #recent { height: 14; }
    #preflight, #events { height: 1fr; }
    #events-filter { display: none; height: 3; }
    #events-filter.-shown { display: block; }
    """
    BINDINGS = [
        Binding("p", "preflight", "Preflight"),
        Binding("a", "accept_registration", "Accept registration"),
        Binding("a", "arm", "Arm"),
        Binding("s", "start", "Start"),
        Binding("space", "pause_resume", "Pause/Resume", key_display="␣"),
        Binding("h", "hold", "Hold"),
        Binding("r", "resume", "Resume"),
        Binding("b", "back", "Back to start"),
        Binding("x", "abort", "Abort"),
        Binding("plus,equals_sign", "faster", "Faster", key_display="+"),
        Binding("minus", "slower", "Slower", key_display="-"),
        Binding("f", "focus_vehicle", "Focus"),
        Binding("v", "toggle_views", "Views"),
        Binding("c", "acknowledge", "Acknowledge alarms"),
        Binding("L", "release", "Release", key_display="L"),
        Binding("tab", "next_screen", "Screens", priority=True),
        Binding("1", "show_screen('console')", "Console", show=False),
        Binding("2", "show_screen('preflight')", "Preflight list", show=False),
        Binding("3", "show_screen('events')", "Event log", show=False),
        Binding("slash", "filter", "Filter", show=False),
        Binding("l", "cycle_level", "Level", show=False),
        Binding("k", "cycle_kinds", "Kinds", show=False),
        Binding("escape", "clear_filter", "Clear filter", show=False),
        Binding("question_mark", "help", "Help", key_display="?"),
        Binding("q", "quit_console", "Quit"),
        Binding("ctrl+q", "quit_console", "Quit", show=False, priority=True),
        Binding("ctrl+c", "interrupt", "Hold now", show=False, priority=True),
    ]

    def __init__(self, model: ConsoleModel, control: Any = None, *, mode: str = "live", refresh_hz: float = 4.0,
                 plot_hz: float = 2.0, wall_clock: Callable[[], float] = time.monotonic, title: str | None = None) -> None:
        self.notices = Notices(clock=wall_clock)  # before textual's own set-up, which may notify
        super().__init__()
        self.model = model
        self.control = control
        self.mode = mode
        self.refresh_hz = refresh_hz
        self.plot_hz = plot_hz
        self._wall = wall_clock
        self.title = title or self.TITLE
        self.current_screen = "console"
        self.view_mode = "top"
        self.focus_vehicle: str | None = None
        self.wide = False
        self._seen_version = -1
        self._plotted_version = -1
        self._last_plot = -1e9
        self._view: ConsoleView | None = None
        self._notified_seq = 0
        self._alarm_keys: frozenset[str] = frozenset()
        self._binding_state: tuple = ()
        self._quitting = False
        self._latched = False
        self._main_screen = None

    # ------------------------------------------------------------------ layout

    @property
    def live(self) -> bool:
        return bool(getattr(self.control, "live", False))

    def compose(self) -> ComposeResult:
        with Vertical(id="top-bars"):
            yield StatusBar(id="status")
            yield AlarmBar(id="alarms")
            yield PromptBar(id="prompt")
            yield NoticeBar(id="notice")
        with ContentSwitcher(id="switcher", initial="console"):
            with Horizontal(id="console"):
                with Vertical(id="left"):
                    mission = MissionPanel(id="mission")
                    mission.border_title = "mission"
                    yield mission
                    yield VehiclePanel("asv", id="asv")
                    yield VehiclePanel("auv", id="auv")
                    tether = TetherPanel(id="tether")
                    tether.border_title = "tether"
                    yield tether
                with Vertical(id="right"):
                    with Horizontal(id="views"):
                        top = PlanView(TOP, id="top")
                        top.border_title = "top view: N up, E right [m]"
                        yield top
                        side = PlanView(SIDE, id="side")
                        yield side
                    yield Static(LEGEND_NARROW, id="legend")
                    recent = EventList(limit=14, id="recent")
                    recent.border_title = "events (newest first)"
                    yield recent
            with VerticalScroll(id="preflight"):
                checklist = ChecklistPanel(id="checklist", fixed=False)
                checklist.border_title = "preflight checklist"
                yield checklist
            with Vertical(id="events"):
                yield Input(placeholder="filter: words that every shown event contains", id="events-filter")
                with VerticalScroll():
                    log = EventList(limit=1000, id="log", fixed=False)
                    log.border_title = "event log (newest first)"
                    yield log
        yield Footer(compact=True, show_command_palette=False)

    def _q(self, selector, expect_type=None):
        """A widget of the console's own screen (not of a dialog over it)."""
        screen = self._main_screen if self._main_screen is not None else self.screen
        return screen.query_one(selector, expect_type) if expect_type is not None else screen.query_one(selector)

    def on_mount(self) -> None:
        self._main_screen = self.screen
        self._layout_for(self.size.width, self.size.height)
        self.set_interval(1.0 / self.refresh_hz, self.refresh_console)
        self.refresh_console(force=True)

    def on_resize(self, event) -> None:
        if self._main_screen is not None:
            self._layout_for(event.size.width, event.size.height)

    def _layout_for(self, width: int, height: int) -> None:
        wide = width >= WIDE_COLS and height >= WIDE_ROWS
        if wide != self.wide or self._view is None:
            self.wide = wide
            self._main_screen.set_class(wide, "-wide")
            self.view_mode = "both" if wide else "top"
            self._q("#legend", Static).update(LEGEND_WIDE if wide else LEGEND_NARROW)
            self._apply_view_mode()
            self._seen_version = -1

    def _apply_view_mode(self) -> None:
        top, side = self._q("#top", PlanView), self._q("#side", PlanView)
        top.display = self.view_mode in ("top", "both")
        side.display = self.view_mode in ("side", "both")
        self._plotted_version = -1

    # ------------------------------------------------------------------ drawing

    def on_nudge(self, _message: Nudge) -> None:
        self.refresh_console()

    def nudge(self) -> None:
        """Thread-safe, never blocks: ask for a redraw now."""
        try:
            self.post_message(Nudge())
        except Exception:  # noqa: BLE001 - the app may be closing
            pass

    def refresh_console(self, force: bool = False) -> None:
        """Redraw what changed (the views at most ``plot_hz``); alarms every time."""
        if self._main_screen is None or not self._main_screen.is_attached:
            return
        try:
            self._refresh_console(force)
        except NoMatches:  # the widgets are fixed at compose: only a console being taken down lacks them
            return

    def _refresh_console(self, force: bool) -> None:
        alarms = self.model.alarms()
        self._latched = any(a.latched for a in alarms)
        keys = frozenset(a.key + a.text for a in alarms)
        if keys != self._alarm_keys or force:
            self._alarm_keys = keys
            for screen in self.screen_stack:
                for bar in screen.query(AlarmBar):
                    bar.show_alarms(alarms)
        version = (self.model.version, self.live and self.control.started, self.live and self.control.finished)
        if version != self._seen_version or force:
            self._seen_version = version
            view = self.model.view()
            self._view = view
            self._draw_text(view)
            self._notify_new(view)
        view = self._view
        now = self._wall()
        due = force or now - self._last_plot >= 1.0 / self.plot_hz
        if view is not None and self._plotted_version != view.version and due:
            self._plotted_version = view.version
            self._last_plot = now
            if self.current_screen == "console":
                for plot in (self._q("#top", PlanView), self._q("#side", PlanView)):
                    if plot.display:
                        plot.focus_vehicle = self.focus_vehicle
                        plot.show(view)
        self._q(NoticeBar).show_notice(self.notices.current())
        self._refresh_keys()

    def _draw_text(self, view: ConsoleView) -> None:
        self._q(StatusBar).show(view, mode=self._mode_text(), screen=SCREEN_TITLES[self.current_screen])
        self._q(PromptBar).show(view, live=self.live, holding_at_goals=self._holding_at_goals(view))
        if self.current_screen == "console":
            hint = "press p to run preflight" if self.live else ""
            self._q(MissionPanel).show(view, live=self.live, idle_hint=hint)
            for v in VEHICLES:
                panel = self._q(f"#{v}", VehiclePanel)
                panel.display = self.focus_vehicle in (None, v)
                panel.set_class(self.focus_vehicle == v, "-focused")
                panel.show(view, link_alarm_s=self.model.link_alarm_s, wide=self.wide or self.focus_vehicle == v)
            self._q(TetherPanel).show(view)
            recent = self._q("#recent", EventList)
            recent.limit = 13 if self.wide else 5
            recent.compact = not self.wide
            recent.show(view)
            side = self._q("#side", PlanView)
            if view.plan is not None:
                from mission.tui.scene import section_of

                title = f"side view: along {section_of(view.plan).bearing_deg:.0f} deg, depth down [m]"
                if str(side.border_title) != title:
                    side.border_title = title
        elif self.current_screen == "preflight":
            self._q(ChecklistPanel).show(view)
        else:
            self._q("#log", EventList).show(view)

    def _mode_text(self) -> str:
        if self.live:
            return "live"
        describe = getattr(self.control, "describe", None)
        return describe() if callable(describe) else self.mode

    def _notify_new(self, view: ConsoleView) -> None:
        """A notice for each new error or critical event, acting failsafe and release (the
        event log has them already: the notice is not logged again)."""
        fresh = [e for e in view.events if e.get("seq", 0) > self._notified_seq]
        if view.events:
            self._notified_seq = max(self._notified_seq, view.events[0].get("seq", 0))
        for event in reversed(fresh[:5]):
            kind, urgent = event.get("kind"), level_rank(event.get("level")) >= level_rank("error")
            if kind == "console":
                continue
            if urgent or (kind == "failsafe" and not (event.get("data") or {}).get("cleared")):
                severity, timeout_s = "error", 8.0
            elif kind == "release" or (kind == "registration" and level_rank(event.get("level")) >= level_rank("warning")):
                severity, timeout_s = "warning", 15.0
            else:
                continue
            who = f"{event['vehicle']}: " if event.get("vehicle") else ""
            self.notice(f"{who}{event.get('text', '')}", title=str(kind or ""), severity=severity, timeout_s=timeout_s, log=False)

    def notice(self, message: str | Text, *, title: str = "", severity: str = "information", timeout_s: float | None = None,
               log: bool = True) -> None:
        """Show ``message`` on the notice line for ``timeout_s`` (and, ``log``, keep it in the
        event log). Thread-safe."""
        self.notices.post(message, title=title, severity=severity, timeout_s=timeout_s)
        if log and getattr(self, "model", None) is not None:
            plain = message.plain if isinstance(message, Text) else str(message)
            self.model.add_note(f"{title}: {plain}" if title else plain,
                                {"information": "info", "warning": "warning", "error": "error"}.get(severity, "info"))
        if self._main_screen is not None:
            if threading.get_ident() == self._thread_id:
                self.refresh_console()
            else:
                self.nudge()

    def notify(self, message: str, *, title: str = "", severity: str = "information", timeout: float | None = None,
               markup: bool = True) -> None:
        """Textual's toasts would cover the views: every notification goes to the notice line."""
        content: str | Text = message
        if markup:
            try:
                content = Text.from_markup(message)
            except Exception:  # noqa: BLE001 - not markup after all: show it as it is
                content = message
        self.notice(content, title=title, severity=severity, timeout_s=timeout)

    # ------------------------------------------------------------------ screens, focus, views, help

    def action_show_screen(self, name: str) -> None:
        self.current_screen = name
        self._q(ContentSwitcher).current = name
        self._plotted_version = -1
        self.refresh_console(force=True)

    def action_next_screen(self) -> None:
        self.action_show_screen(SCREENS[(SCREENS.index(self.current_screen) + 1) % len(SCREENS)])

    def action_focus_vehicle(self) -> None:
        self.focus_vehicle = FOCUS_CYCLE[(FOCUS_CYCLE.index(self.focus_vehicle) + 1) % len(FOCUS_CYCLE)]
        self._plotted_version = -1
        self.refresh_console(force=True)

    def action_toggle_views(self) -> None:
        self.view_mode = VIEW_MODES[(VIEW_MODES.index(self.view_mode) + 1) % len(VIEW_MODES)]
        self._apply_view_mode()
        self.refresh_console(force=True)

    def action_help(self) -> None:
        self.push_screen(HelpScreen(live=self.live))

    def action_filter(self) -> None:
        box = self._q("#events-filter", Input)
        box.add_class("-shown")
        box.focus()

    def on_input_changed(self, event: Input.Changed) -> None:
        self._q("#log", EventList).filter_text = event.value
        self.refresh_console(force=True)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.set_focus(None)

    def action_clear_filter(self) -> None:
        box = self._q("#events-filter", Input)
        box.value = ""
        box.remove_class("-shown")
        self.set_focus(None)
        log = self._q("#log", EventList)
        log.filter_text, log.min_level, log.kinds = "", "debug", None
        self._describe_filter()

    def action_cycle_level(self) -> None:
        log = self._q("#log", EventList)
        log.min_level = LEVEL_CYCLE[(LEVEL_CYCLE.index(log.min_level) + 1) % len(LEVEL_CYCLE)]
        self._describe_filter()

    def action_cycle_kinds(self) -> None:
        log = self._q("#log", EventList)
        log.kinds = KIND_CYCLE[(KIND_CYCLE.index(log.kinds) + 1) % len(KIND_CYCLE)]
        self._describe_filter()

    def _describe_filter(self) -> None:
        log = self._q("#log", EventList)
        kinds = "all kinds" if log.kinds is None else ", ".join(sorted(log.kinds))
        log.border_title = f"event log (newest first) - level >= {log.min_level}, {kinds}" + (f", '{log.filter_text}'" if log.filter_text else "")
        self.refresh_console(force=True)
