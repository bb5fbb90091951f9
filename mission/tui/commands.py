"""The console's operator commands: which keys act now, and what each does.

A mixin of ``ConsoleApp`` (``mission.tui.app``): it reads the app's last ``ConsoleView``
(``_view``), its ``control`` (a ``LiveControl``, ``RemoteControl`` or ``ReplayControl``) and
its model, and opens the confirmation dialogs (``mission.tui.screens``). Nothing here draws.
Arming, accepting a doubtful registration, returning to the start, aborting, releasing the
vehicles held at their goals and quitting a running mission ask to confirm first.
"""

from __future__ import annotations

import threading

from mission.tui.control import ARM_GATES
from mission.tui.format import REGISTRATION_RISK
from mission.tui.model import FINISHED_STATES, ConsoleView
from mission.tui.screens import ChoiceScreen, ConfirmScreen

PAUSABLE = frozenset({"approach", "running"})
HOLDABLE = frozenset({"approach", "running", "paused"})
RETURNABLE = frozenset({"approach", "running", "paused", "holding"})
RELEASE_TEXT = ("Each vehicle goes into its own hold mode and CoralGuide stops commanding it: from then on its own "
                "failsafes decide (the event log says which act, and when).")


class OperatorCommands:
    """The keys' actions and their ``check_action`` (see the module docstring)."""

    _view: ConsoleView | None
    _latched: bool
    _quitting: bool

    def _holding_at_goals(self, view: ConsoleView | None) -> bool:
        """The plan flown, the executor still attached, keeping both at their goals (a mission with
        contacts after arming holds there as "failed")."""
        return (view is not None and view.state in ("done", "failed") and self.live and bool(self.control.started)
                and not self.control.finished)

    def _state(self) -> str:
        return self._view.state if self._view is not None else "idle"

    def _pending(self) -> str | None:
        return self.control.pending_gate if self.live else None

    def _refresh_keys(self) -> None:
        state = (self._state(), self._pending(), self.live and self.control.started, self.live and self.control.finished,
                 self.current_screen, self._latched)
        if state != self._binding_state:
            self._binding_state = state
            self.refresh_bindings()

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        state, pending = self._state(), self._pending()
        live = self.live
        started = live and self.control.started and not self.control.finished
        if action == "preflight":
            return live and not self.control.started
        if action == "arm":
            return live and pending in ARM_GATES
        if action == "accept_registration":
            return live and pending == "registration"
        if action == "acknowledge":
            return self._latched
        if action == "release":
            return self._holding_at_goals(self._view)
        if action == "start":
            return live and pending == "start"
        if action == "pause_resume":
            return (live and pending is None and (state in PAUSABLE or state == "paused")) or (not live and self.control is not None)
        if action == "hold":
            return live and state in HOLDABLE
        if action == "resume":
            return live and pending is None and state == "holding"
        if action == "back":
            return live and pending is None and state in RETURNABLE
        if action == "abort":
            return started and state not in FINISHED_STATES
        if action in ("faster", "slower"):
            return not live and self.control is not None
        if action in ("filter", "cycle_level", "cycle_kinds", "clear_filter"):
            return self.current_screen == "events"
        return True

    # ------------------------------------------------------------------ operator actions

    def action_preflight(self) -> None:
        if self.control.preflight():
            self.action_show_screen("preflight")
            self.notify("preflight running: nothing moves; then a to arm", timeout=4)

    def action_arm(self) -> None:
        prompt = self.control.gate.pending
        if prompt is None or prompt.gate not in ARM_GATES:
            return
        what = "Arm both vehicles" if prompt.gate == "arm" else "Arm again"

        def answered(yes: bool | None) -> None:
            if yes:
                self.control.arm()
                self.notify("arming: GUIDED, then arm; both hold where they are", timeout=4)
        self.push_screen(ConfirmScreen(f"{what}?", prompt.question), answered)

    def action_accept_registration(self) -> None:
        prompt = self.control.gate.pending
        if prompt is None or prompt.gate != "registration":
            return

        def answered(yes: bool | None) -> None:
            if yes and self.control.accept_registration():
                self.notify("registration accepted: flying on it (a to arm next)", severity="warning", timeout=6)
        self.push_screen(ConfirmScreen("Fly on this registration?", f"{prompt.question}\n\n{REGISTRATION_RISK}"), answered)

    def action_acknowledge(self) -> None:
        if self.model.acknowledge():
            self.notify("alarms acknowledged (the event log keeps them; a new contact raises the alarm again)", timeout=4)
        self.refresh_console(force=True)

    def action_release(self) -> None:
        if not self._holding_at_goals(self._view):
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self.control.release()
                self.notify("releasing: each vehicle into its own hold mode, CoralGuide lets go", severity="warning", timeout=8)
        self.push_screen(ConfirmScreen("Release both vehicles?", RELEASE_TEXT), answered)

    def action_start(self) -> None:
        if self.control.start():
            self.action_show_screen("console")
            self.notify("started: both fly to the plan's start, then the plan", timeout=4)

    def action_pause_resume(self) -> None:
        if not self.live:
            self.control.toggle_pause()
            self.refresh_console(force=True)
            return
        if self._state() == "paused":
            self.control.resume()
        else:
            self.control.pause()

    def action_hold(self) -> None:
        self.control.hold()
        self.notify("hold: both into their hold modes (r resume, b back, x abort)", timeout=4)

    def action_resume(self) -> None:
        self.control.resume()

    def action_back(self) -> None:
        def answered(yes: bool | None) -> None:
            if yes:
                self.control.return_to_start()
        self.push_screen(ConfirmScreen("Back to the start?", "Both vehicles replan from where they are and fly back to their starts."), answered)

    def action_abort(self) -> None:
        pending = self._pending()
        if pending in ("arm", "start", "registration"):
            what = {"arm": "arming", "start": "starting", "registration": "flying on this registration"}[pending]
            question = ("Nothing has moved; both vehicles are disarmed again." if pending == "start"
                        else "Nothing has moved; both stay disarmed.")

            def declined(yes: bool | None) -> None:
                if yes:
                    self.control.abort(disarm=True)
            self.push_screen(ConfirmScreen(f"End the mission without {what}?", question), declined)
            return

        def chosen(choice: str | None) -> None:
            if choice in ("disarm", "hold"):
                self.control.abort(disarm=choice == "disarm")
                self.notify(f"abort: both hold, then {'disarm' if choice == 'disarm' else 'stay holding'}", severity="warning", timeout=5)
        self.push_screen(ChoiceScreen("Abort the mission?", "Both vehicles go into their hold modes first.",
                                      [("d", "disarm", "abort, then disarm both"), ("h", "hold", "abort, leave both holding")]), chosen)

    def action_interrupt(self) -> None:
        if self.live and self._state() in HOLDABLE:
            self.control.interrupt()
            self.notify("both hold (r resume, b back to start, x abort, q quit)", severity="warning", timeout=6)
        elif self._holding_at_goals(self._view):
            self.notify("both hold at their goals: L releases them, q quits (releasing them)", severity="warning", timeout=6)
        else:
            self.notify("q quits the console", timeout=3)

    def action_faster(self) -> None:
        self.control.faster()
        self.refresh_console(force=True)

    def action_slower(self) -> None:
        self.control.slower()
        self.refresh_console(force=True)

    def action_quit_console(self) -> None:
        if self._quitting:
            return
        running = self.live and self.control.started and not self.control.finished
        if not running:
            self._quitting = True
            self.exit()
            return
        if self._holding_at_goals(self._view):
            def release(yes: bool | None) -> None:
                if yes:
                    self._quitting = True
                    self.control.release()
                    self.notify("releasing both vehicles, then quitting ...", severity="warning", timeout=30)
                    threading.Thread(target=self._stop_then_exit, name="tui-quit", daemon=True).start()
            self.push_screen(ConfirmScreen("Quit and release both vehicles?",
                                           "CoralGuide holds both at their goals until you release them; the console "
                                           f"cannot quit and keep holding them. {RELEASE_TEXT}"), release)
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self._quitting = True
                self.notify("stopping: both vehicles hold ...", severity="warning", timeout=30)
                threading.Thread(target=self._stop_then_exit, name="tui-quit", daemon=True).start()
        self.push_screen(ConfirmScreen("Quit the console?", "The mission stops here: both vehicles hold (they stay armed)."), answered)

    def _stop_then_exit(self) -> None:
        self.control.stop()
        self.call_from_thread(self.exit)
