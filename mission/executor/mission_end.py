"""The end of a mission: done, the hold at the goals, the release, an abort (a part of the executor).

``MissionEnd`` is the phase of ``mission.executor.mission_executor.MissionExecutor`` that follows the plan's
end, kept in a module of its own: with ``--on-done hold`` both vehicles stay in GUIDED on
their goals, CoralGuide still sending heartbeats and the ROV's pilot input, until the operator
releases them (``release``; unattended: after ``done_hold_s`` of vehicle time); a failsafe
meanwhile puts them in their hold modes. Releasing puts both in their hold modes and says, from
their own parameters, what each vehicle's failsafes will do once CoralGuide has left
(``mission.executor.release``). ``--on-done disarm`` disarms both at once; ``release`` releases at once.
An outcome with contacts after arming is a failure (``mission.executor.contact_watch``).
"""

from __future__ import annotations

import numpy as np

from coralguide.vehicles import VEHICLES
from mission.events import MissionState
from mission.executor.options import MissionResult
from mission.executor.failsafes import Action
from mission.executor.plan_track import PlanPoint
from mission.executor.release import read_release_params, release_statement



class MissionEnd:
    """The executor's methods from the plan's end on (mixed into ``MissionExecutor``)."""

    def _abort(self) -> MissionResult:
        if self._state is not MissionState.HOLDING:
            self._safe_hold("abort")
        if self._ask("disarm", "Both vehicles hold. Disarm both and end the mission?"):
            self._disarm_all()
            return self._finish(MissionState.ABORTED, "aborted: both disarmed")
        return self._finish(MissionState.ABORTED, "aborted: both left holding")

    def _done(self) -> MissionResult:
        what = "returned to the start" if self._returning else ("plan flown" if self.contacts.contacts else "mission complete")
        self._event("info", f"plan flown ({self._track.duration_s:.1f} s of plan, {self.replans} replans)")
        if self.options.on_done == "disarm":
            self._safe_hold(what, level="info")
            self._disarm_all()
            return self._finish(MissionState.DONE, what + ", both disarmed")
        if self.options.on_done == "hold" and self._hold_at_goals(what) == "abort":
            self.control.hold_both("abort, after the mission")
            if self._ask("disarm", "The plan is flown and both hold. Disarm both and end the mission?"):
                self._disarm_all()
                return self._finish(MissionState.DONE, what + "; both disarmed")
        return self._release(what)

    def _hold_at_goals(self, what: str) -> str:
        """Keep both on their goals in GUIDED (heartbeats and pilot input go on) until released,
        for ``done_hold_s`` of vehicle time when set; a failsafe puts them in their hold modes."""
        state = MissionState.FAILED if self.contacts.contacts else MissionState.DONE
        limit = self.options.done_hold_s
        self._set_state(state, (self.contacts.failure_reason(what) or what) + "; both holding at their goals until released"
                        + (f" (at most {limit:g} s)" if limit is not None else ""))
        goals = {v: self._track.at(v, self._track.duration_s) for v in VEHICLES}
        goals = {v: PlanPoint(p.position_ned, np.zeros(3), p.yaw_rad) for v, p in goals.items()}
        for guidance in self.guidance.values():
            guidance.reset()
        since = last_v = self._vehicle_now()
        in_guided = True
        while True:
            command = self._next_command()
            if command in ("release", "stop", "abort"):
                self._event("command", f"{command} (holding after the mission)", "info")
                return command
            if command == "hold" and in_guided:
                self.control.hold_both("hold by the operator, after the mission")
                in_guided = False
            now_v = self._vehicle_now()
            if limit is not None and since is not None and now_v is not None and now_v - since >= limit:
                self._event("command", f"nobody released the vehicles within {limit:g} s of holding at their goals: releasing them", "warning")
                return "release"
            states, estimates = self._estimates()
            tether = self._tether(estimates)
            if now_v is not None:
                trigger = self.watch.check(states, estimates, tether, now_v, holding=not in_guided)
                if trigger is not None:
                    self.control.hold_both(trigger.text, surface_rov=trigger.action is Action.SURFACE)
                    in_guided = False
            if in_guided and now_v is not None and last_v is not None:
                dt = min(max(0.0, now_v - last_v), 0.5)
                for v in VEHICLES:
                    self._send(v, goals[v], 1.0, estimates[v], dt)
            last_v = now_v if now_v is not None else last_v
            self._publish_snapshot(estimates=estimates, states=states, tether=tether, rate=0.0, in_plan=False)
            if now_v is None:
                self._sleep(0.01)
            else:
                self._wait_tick(now_v + 1.0 / self.options.rate_hz)

    def _release(self, what: str) -> MissionResult:
        """Both into their hold modes, what each vehicle's own failsafes will do said, and CoralGuide leaves."""
        self.control.hold_both("released after the mission", level="info")
        params = read_release_params(self.adapters, self.preflight_parameters, self.control.reachable)
        fates = {v: self.profiles[v].after_release(params.get(v, {})) for v in VEHICLES}
        statement = release_statement(fates["asv"], fates["auv"])
        self._event("release", statement, "warning")
        return self._finish(MissionState.DONE, what + "; both released", release=statement)
