"""The console's dialogs: help, a yes/no confirmation, and a choice among a few keys.

Each dialog answers by key only (no mouse needed over SSH); Escape is always "no" / cancel.
The alarm bar is part of every dialog too, so a lost link shows whatever is open.
"""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

from mission.tui.widgets import AlarmBar

HELP_LIVE = [
    ("p", "preflight: check both vehicles (nothing moves); then the executor waits for arming"),
    ("a", "arm both vehicles (GUIDED, then arm) - asks you to confirm; again after a vehicle disarmed itself; "
          "at the registration question: fly on a registration two beliefs of the ROV's position disagree on"),
    ("s", "start: both fly to the plan's start and run the plan"),
    ("space", "pause the plan (both wait in GUIDED) / resume it"),
    ("h", "hold: both into their own hold modes"),
    ("r", "resume from a hold (re-enters GUIDED; may ask to re-arm)"),
    ("b", "back to the start: replan and fly both there - asks you to confirm"),
    ("x", "abort: both hold, then disarm or stay holding - asks you to confirm; at a gate: decline it"),
    ("L", "the plan flown, both holding at their goals: release them (each into its own hold mode; "
          "CoralGuide lets go) - asks you to confirm"),
    ("ctrl+c", "both hold at once (as on the command line)"),
]
HELP_REPLAY = [
    ("space", "pause / play the replay"),
    ("+ / -", "replay twice as fast / half as fast"),
]
HELP_COMMON = [
    ("f", "focus one vehicle: its panel alone, the views centred on it (ASV, AUV, both)"),
    ("v", "views: top, side, or both"),
    ("tab, 1 2 3", "screens: console, preflight checklist, event log"),
    ("/", "event log: filter by words (Enter keeps it, Escape clears it)"),
    ("l / k", "event log: least level shown / kinds shown"),
    ("c", "acknowledge the alarms that stay until seen (a contact after arming, a failed mission)"),
    ("?", "this help"),
    ("q", "quit (a running mission is stopped with both vehicles holding; held at their goals, they are released; asks first)"),
]


class Dialog(ModalScreen):
    """A centred box over the console, with the alarm bar on top."""

    DEFAULT_CSS = """
    Dialog { align: center middle; }
    Dialog > #box { width: 72; max-width: 100%; height: auto; max-height: 90%; border: thick $accent; background: $surface; padding: 0 1; }
    Dialog > #box Static { width: 100%; height: auto; }
    Dialog > #box VerticalScroll { height: auto; max-height: 20; }
    """

    def compose(self) -> ComposeResult:
        yield AlarmBar()
        with Vertical(id="box"):
            yield from self.body()

    def body(self) -> ComposeResult:
        yield from ()


class HelpScreen(Dialog):
    BINDINGS = [Binding("escape,question_mark,q", "dismiss", "Close", show=False)]

    def __init__(self, *, live: bool) -> None:
        super().__init__()
        self.live = live

    def body(self) -> ComposeResult:
        table = Table(box=None, show_header=False, padding=(0, 1), expand=True)
        table.add_column("key", style="bold cyan", no_wrap=True, justify="right")
        table.add_column("what", ratio=1)
        for key, what in (HELP_LIVE if self.live else HELP_REPLAY) + HELP_COMMON:
            table.add_row(key, what)
        legend = Text()
        legend.append("\nViews: ", "bold")
        legend.append("cyan", "rgb(0,230,255)")
        legend.append(" ASV, ")
        legend.append("orange", "rgb(255,170,0)")
        legend.append(" AUV (dim: the plan, bright: flown, dot: now), ")
        legend.append("green/yellow/red", "rgb(0,200,0)")
        legend.append(" the tether by how taut, white the obstacles.\n")
        legend.append("Nothing moves a vehicle without one of these keys. Red on the top lines: act now.\n", "yellow")
        legend.append("Escape or ? closes this help.", "grey62")
        with VerticalScroll():
            yield Static(Text("CoralGuide console - keys", "bold"))
            yield Static(table)
            yield Static(legend)


class ConfirmScreen(Dialog):
    """Yes (y) or no (n, Escape); dismisses with a bool."""

    BINDINGS = [Binding("y", "answer(True)", "Yes"), Binding("n,escape", "answer(False)", "No")]

    def __init__(self, title: str, question: str) -> None:
        super().__init__()
        self.title_text = title
        self.question = question

    def body(self) -> ComposeResult:
        text = Text()
        text.append(self.title_text + "\n", "bold yellow")
        text.append(self.question + "\n\n")
        text.append(" y ", "bold black on green")
        text.append(" yes    ")
        text.append(" n ", "bold white on red3")
        text.append(" no (Escape)")
        yield Static(text)

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class ChoiceScreen(Dialog):
    """One of a few keyed choices, or None on Escape. ``choices``: (key, value, label)."""

    def __init__(self, title: str, question: str, choices: list[tuple[str, str, str]]) -> None:
        super().__init__()
        self.title_text = title
        self.question = question
        self.choices = choices
        for key, value, label in choices:
            self._bindings.bind(key, f"choose('{value}')", label)
        self._bindings.bind("escape", "choose('')", "Cancel")

    def body(self) -> ComposeResult:
        text = Text()
        text.append(self.title_text + "\n", "bold yellow")
        text.append(self.question + "\n\n")
        for key, _value, label in self.choices:
            text.append(f" {key} ", "bold black on yellow")
            text.append(f" {label}\n")
        text.append(" Escape ", "bold")
        text.append(" cancel: nothing changes")
        yield Static(text)

    def action_choose(self, value: str) -> None:
        self.dismiss(value or None)
