"""The console's widgets: each draws one part of a ``ConsoleView`` (text from ``format``,
geometry from ``scene``). The app calls ``show(view)``; the widgets keep no other state."""

from __future__ import annotations

from contextlib import ExitStack
from typing import Sequence

from rich.text import Text
from textual.widgets import Static
from textual_hires_canvas import Canvas
from textual_plot import HiResMode, PlotWidget
from textual_plot.axis_formatter import NumericAxisFormatter

from mission.tui import format as fmt
from mission.tui import scene
from mission.tui.model import Alarm, ConsoleView
from mission.tui.notices import Notice

# RGB so that a snapshot of the screen does not depend on the terminal's palette.
STYLE_COLOURS = {
    "bounds": (110, 110, 110), "obstacle": (220, 220, 220), "seabed": (170, 120, 60), "surface": (70, 140, 220),
    "plan-asv": (0, 120, 140), "track-asv": (0, 230, 255), "now-asv": (0, 230, 255),
    "plan-auv": (150, 90, 0), "track-auv": (255, 170, 0), "now-auv": (255, 170, 0),
    "tether-ok": (0, 200, 0), "tether-near": (230, 230, 0), "tether-limit": (255, 50, 50), "tether-over": (255, 50, 50),
}
LEGEND_WIDE = ("[rgb(0,120,140)]━━[/] ASV plan  [rgb(0,230,255)]━━ ●[/] ASV flown, now   [rgb(150,90,0)]━━[/] AUV plan  "
               "[rgb(255,170,0)]━━ ●[/] AUV flown, now   [rgb(0,200,0)]━━[/] tether   [rgb(220,220,220)]━━[/] obstacles")
LEGEND_NARROW = ("[rgb(0,230,255)]━[/]ASV [rgb(255,170,0)]━[/]AUV: dim plan, bright flown "
                 "[rgb(0,200,0)]━[/]tether")


class StatusBar(Static):
    """The top line: state, plan time, waypoint, the screen, the mode (live / replay)."""

    DEFAULT_CSS = "StatusBar { height: 1; background: $panel; }"

    _last: object = None
    _args: tuple | None = None

    def on_resize(self) -> None:
        if self._args is not None:
            self.show(*self._args[:1], mode=self._args[1], screen=self._args[2])

    def show(self, view: ConsoleView, *, mode: str, screen: str) -> None:
        self._args = (view, mode, screen)
        text = fmt.status_line(view, mode=mode, screen=screen, width=self.size.width or None)
        if (text.plain, tuple(text.spans)) != self._last:
            self._last = (text.plain, tuple(text.spans))
            self.update(text, layout=False)


class AlarmBar(Static):
    """Lost links, acting failsafes, the tether at its limit: in colour, hidden when none."""

    DEFAULT_CSS = "AlarmBar { height: auto; max-height: 3; display: none; }"

    def show_alarms(self, alarms: tuple[Alarm, ...]) -> None:
        self.display = bool(alarms)
        self.update(fmt.alarm_line(alarms))


class PromptBar(Static):
    """The question the executor waits on, and the key that answers it; or, the plan flown,
    that both hold at their goals and the key that releases them."""

    DEFAULT_CSS = "PromptBar { height: auto; max-height: 3; display: none; background: $boost; }"

    _shown: object = ()

    def show(self, view: ConsoleView, *, live: bool, holding_at_goals: bool = False) -> None:
        if (view.prompt, live, holding_at_goals) == self._shown:
            return  # its height may change with it: no layout pass unless it did
        self._shown = (view.prompt, live, holding_at_goals)
        self.display = view.prompt is not None or holding_at_goals
        self.update(fmt.prompt_text(view.prompt, live=live, holding_at_goals=holding_at_goals))


class NoticeBar(Static):
    """The newest notice, one line in its severity's colour, hidden when none is due: in the
    flow of the top bars, so that it never covers the views or the event log."""

    DEFAULT_CSS = "NoticeBar { height: 1; display: none; background: $panel; text-wrap: nowrap; text-overflow: ellipsis; }"

    _shown: int | None = -1

    def show_notice(self, notice: Notice | None) -> None:
        seq = None if notice is None else notice.seq
        if seq == self._shown:
            return
        self._shown = seq
        self.display = notice is not None
        if notice is not None:
            self.update(fmt.notice_text(notice.message, title=notice.title, severity=notice.severity))


class Panel(Static):
    """A titled block of text (titles in the top border, to save rows). A panel whose height
    the layout fixes (``fixed``) redraws without a layout pass: updating it costs its own
    lines, not the screen's."""

    def __init__(self, *, fixed: bool = True, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fixed = fixed

    _last: object = None

    def update(self, content="", *, layout: bool | None = None) -> None:
        key = (content.plain, tuple(content.spans)) if isinstance(content, Text) else content
        if key == self._last:
            return  # unchanged: no repaint
        self._last = key
        super().update(content, layout=not self.fixed if layout is None else layout)

    DEFAULT_CSS = """
    Panel { border: none; border-top: solid $primary-darken-1; border-title-color: $text; border-title-style: bold;
            height: auto; padding: 0 0 0 1; text-wrap: nowrap; text-overflow: ellipsis; }
    """


class MissionPanel(Panel):
    def show(self, view: ConsoleView, *, live: bool, idle_hint: str) -> None:
        self.update(fmt.mission_lines(view, live=live, idle_hint=idle_hint))


class VehiclePanel(Panel):
    def __init__(self, vehicle: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.vehicle = vehicle
        self.border_title = fmt.VEHICLE_NAMES[vehicle]

    def show(self, view: ConsoleView, *, link_alarm_s: float, wide: bool) -> None:
        if self.vehicle == "auv":
            label = fmt.registration_label(view.registration, wide=wide)
            title = Text(fmt.VEHICLE_NAMES[self.vehicle])
            if label.plain:
                title.append("  ")
                title.append_text(label)
            if title.markup != getattr(self, "_title_markup", None):
                self._title_markup = title.markup
                self.border_title = title
        self.update(fmt.vehicle_lines(self.vehicle, view.vehicles.get(self.vehicle), link_alarm_s=link_alarm_s, wide=wide))


class TetherPanel(Panel):
    def show(self, view: ConsoleView) -> None:
        tether = view.snapshot.get("tether") if isinstance(view.snapshot, dict) else None
        self.update(fmt.tether_gauge(tether, width=max(20, self.size.width - 2)))


class EventList(Panel):
    """Events newest first, ``limit`` of them, through the log's filter."""

    def __init__(self, *, limit: int, **kwargs) -> None:
        super().__init__(**kwargs)
        self.limit = limit
        self.filter_text = ""
        self.min_level = "debug"
        self.kinds: frozenset[str] | None = None
        self.compact = False

    def show(self, view: ConsoleView) -> None:
        text = Text(no_wrap=True, overflow="ellipsis")
        shown = 0
        for event in view.events:
            if not fmt.matches(event, text=self.filter_text, min_level=self.min_level, kinds=self.kinds):
                continue
            if shown:
                text.append("\n")
            text.append_text(fmt.event_line(event, view.t0_log_s, compact=self.compact))
            shown += 1
            if shown >= self.limit:
                break
        if not shown:
            text.append("no events" + (" match the filter" if self.filter_text or self.kinds or self.min_level != "debug" else " yet"), "grey62")
        self.update(text)


class ChecklistPanel(Panel):
    def show(self, view: ConsoleView) -> None:
        self.update(fmt.checklist_lines(view.checklist, state=view.state))


class _DepthFormatter(NumericAxisFormatter):
    """Tick labels of the side view's vertical axis: depth, down positive (the axis runs
    upwards, so it carries minus the depth)."""

    def get_labels_for_ticks(self, ticks: Sequence[float]) -> list[str]:
        labels = super().get_labels_for_ticks([-t for t in reversed(ticks)])[::-1]  # increasing, as it expects
        return ["0" if label.lstrip("-").strip("0.") == "" else label for label in labels]


class PlanView(PlotWidget, can_focus=False):
    """The top view (x east, y north) or side view (x along the bearing, depth down) of the
    working area: obstacles, both planned paths, the flown tracks, the tether now. Drawn in
    braille on textual-plot's canvas, one scale on both axes, clipped to the view."""

    DEFAULT_CSS = "PlanView { height: 1fr; width: 1fr; min-height: 6; }"

    def __init__(self, which: str, **kwargs) -> None:
        super().__init__(allow_pan_and_zoom=False, **kwargs)
        self.which = which
        self.focus_vehicle: str | None = None
        self._view: ConsoleView | None = None

    def on_mount(self) -> None:
        self.margin_top, self.margin_bottom, self.margin_left = 0, 1, 4
        if self.which == scene.SIDE:
            self.set_y_formatter(_DepthFormatter())

    def on_resize(self) -> None:
        if self._view is not None:
            self.show(self._view)

    def show(self, view: ConsoleView) -> None:
        """Draw ``view`` (the next repaint shows it)."""
        self._view = view
        layers, x_range, y_range = scene.layers(view, self.which, focus=self.focus_vehicle)
        cols = max(4, self.size.width - self.margin_left - 2)  # the axes' box takes a cell each side
        rows = max(2, self.size.height - self.margin_top - self.margin_bottom - 2)
        (x0, x1), (y0, y1) = scene.fit_limits(x_range, y_range, cols, rows)
        flip = -1.0 if self.which == scene.SIDE else 1.0  # depth grows downwards
        y_lim = (-y1, -y0) if flip < 0 else (y0, y1)
        self.clear()
        for layer in layers:
            colour = "rgb({},{},{})".format(*STYLE_COLOURS.get(layer.style, (200, 200, 200)))
            line = scene.Polyline(layer.line.xs, flip * layer.line.ys)
            if layer.kind == "points":
                points = scene.inside(line, (x0, x1), y_lim)
                if len(points):
                    self.scatter(points.xs, points.ys, marker="●", marker_style=f"bold {colour}")
                continue
            for piece in scene.clip(line, (x0, x1), y_lim):
                self.plot(piece.xs, piece.ys, line_style=colour, hires_mode=HiResMode.BRAILLE)
        self.set_xlimits(x0, x1)
        self.set_ylimits(*y_lim)
        self._drawn = False

    def render(self):
        if getattr(self, "_drawn", True):
            return super().render()
        self._drawn = True
        # Every braille dot the library sets would refresh its cell: one refresh a canvas instead.
        with ExitStack() as stack:
            for canvas in self.query(Canvas):
                stack.enter_context(canvas.batch_refresh())
            return super().render()
