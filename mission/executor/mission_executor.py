"""The mission executor: one plan flown by both vehicles at once, in GUIDED, kept in step.

``MissionExecutor.run()`` goes through the phases, each a module of its own:
preflight (``mission.executor.preflight``) and the operator's confirmation; arming (GUIDED, then
arm, every ACK matched); the approach to the plan's start (``mission.executor.approach``); the plan
itself, streamed as setpoints at ``rate_hz`` of **vehicle** time (``mission.executor.guidance``),
with the plan clock slowed for both when one lags and stopped when the tether nears its
length (``mission.executor.sync``); failsafes watched every cycle (``mission.executor.failsafe_watch``); replans
when a vehicle strays too far (``mission.executor.replan``). It ends done, aborted or failed, and
always with both vehicles in a safe state. This module holds the set-up, the operator's commands,
the run from preflight through arming, the holds, replanning and the snapshots; the flying loop
(approach and plan, cycle by cycle) is ``mission.executor.flight_loop.FlightLoop`` and what
follows the plan's end ``mission.executor.mission_end.MissionEnd``, both mixed into
``MissionExecutor``.

Operators (the command line, the TUI, tests) act only through the thread-safe commands
``pause``, ``resume``, ``hold``, ``abort``, ``return_to_start`` and ``interrupt``, and learn
everything through the ``EventBus`` (``mission.events``).
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from dataclasses import replace
from typing import Callable

import numpy as np

from coralguide.planfile import PlanData
from coralguide.vehicles import VEHICLES
from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.vehicle import VehicleAdapter
from mission.events import EventBus, Kinematics, MavlinkFrame, MissionEvent, MissionSnapshot, MissionState, TetherSnapshot
from mission.executor.contact_watch import ContactWatch
from mission.executor.envelope import EnvelopeGuards
from mission.executor.estimation import VehicleEstimates
from mission.executor.failsafe_watch import FailsafeWatch
from mission.executor.failsafes import FailsafeMonitor
from mission.executor.flight_loop import ABORT, COMPLETE, REPLAN, RETURN, STOP, FlightLoop
from mission.executor.mission_clock import MissionClock
from mission.executor.mission_end import MissionEnd
from mission.executor.options import ExecutorOptions, MissionResult
from mission.executor.plan_track import PlanPoint, PlanTrack
from mission.executor.preflight import Preflight, PreflightItem, PreflightReport
from mission.executor.registration import RegistrationKeeper
from mission.executor.replan import replanned_track, yaw_or
from mission.executor.snapshot import vehicle_snapshot
from mission.executor.sync import ClockGovernor, plan_rate_for_current
from mission.executor.tether_monitor import TetherMonitor
from mission.executor.vehicle_control import VehicleControl
from mission.executor.vehicle_guidance import VehicleGuidance, guidance_for
from mission.executor.vehicle_profile import Role, VehicleProfile

log = logging.getLogger(__name__)
__all__ = ["MissionExecutor"]
# confirm(gate, question) -> yes? Gates: "registration" (the ROV's registration disagrees with its EKF
# origin's map), "arm" (after preflight), "start" (both armed: fly to the plan and run it), "rearm" (a
# vehicle its own failsafe disarmed, to resume), "disarm" (after an abort).
Confirm = Callable[[str, str], bool]
GATES = ("registration", "arm", "start", "rearm", "disarm")


class MissionExecutor(FlightLoop, MissionEnd):
    """Flies one plan on a surface vehicle (a BlueBoat on ArduRover, or a BlueROV2 on ArduSub
    held at the surface) and a ROV (ArduSub)."""

    def __init__(self, adapters: dict[str, VehicleAdapter], plan: PlanData, *, options: ExecutorOptions = ExecutorOptions(),
                 bus: EventBus | None = None, confirm: Confirm = lambda _gate, _question: False) -> None:
        if not isinstance(adapters.get("asv"), (ArduRoverAdapter, ArduSubAdapter)) or not isinstance(adapters.get("auv"), ArduSubAdapter):
            raise TypeError("adapters must be {'asv': ArduRoverAdapter or ArduSubAdapter (a BlueROV2 at the surface), 'auv': ArduSubAdapter}")
        self.adapters = adapters
        self.original_plan = plan
        self.options = options
        # The executor lives in its links' time (hardware.timebase): the computer's, or a virtual flight's.
        self.timebase = adapters["auv"].link.timebase
        self.bus = bus or EventBus(timebase=self.timebase)
        self._confirm = confirm
        self._wall = self.timebase.monotonic
        self._unix = self.timebase.time
        self._sleep = self.timebase.sleep
        self._track = PlanTrack(plan)
        self._t_plan = 0.0
        self._state = MissionState.PREFLIGHT
        self._reason = ""
        self._commands: deque[str] = deque()  # operator commands, from any thread (deque's append and popleft are atomic)
        self._paused = False
        self.replans = 0
        sync = options.sync
        if options.current_reserve_m_s > 0:  # speed in hand against a current (mission.executor.sync)
            sync = replace(sync, max_rate=min(sync.max_rate, plan_rate_for_current(plan, options.current_reserve_m_s)))
        self.governor = ClockGovernor(sync)
        self.tether = TetherMonitor(plan, options.tether)
        self.failsafes = FailsafeMonitor(plan.world.bounds, options.failsafes)
        self.estimates = VehicleEstimates(plan.origin,
                                          float(plan.position["asv"][0][2]))
        # One guidance per vehicle, chosen once by its adapter and role (mission.executor.vehicle_guidance).
        self.guidance: dict[str, VehicleGuidance] = {v: guidance_for(adapters[v], surface=v == "asv", boat=options.boat) for v in VEHICLES}
        # What the other phases need of each vehicle's role and firmware (mission.executor.vehicle_profile).
        self.profiles: dict[str, VehicleProfile] = {v: self.guidance[v].profile for v in VEHICLES}
        self._setpoints: dict[str, Kinematics | None] = {v: None for v in VEHICLES}
        self.clock = MissionClock(adapters, self._wall)
        self.control = VehicleControl(adapters, self.profiles, self._event, options.failsafes)
        self._expect = self.control.expect
        self._last_snapshot_v = -1e9
        self.preflight_report: PreflightReport | None = None
        self.preflight_parameters: dict[str, dict[str, float]] = {}
        self.result: MissionResult | None = None
        self._returning = False
        self.contacts = ContactWatch()  # contacts the vehicles report from arming on (mission.executor.contact_watch)
        self.registration = RegistrationKeeper(adapters["auv"], options.preflight.registration, self._event)
        self._ugps = None  # (UgpsFixes, LocalHistory) once attached
        self.ugps_corrector = None  # mission.executor.ugps.MapCorrector, from the registration on
        self._new_obstacles: list = []
        self._obstacles_lock = threading.Lock()
        for vehicle, adapter in adapters.items():
            adapter.on_statustext(lambda text, v=vehicle: self._on_statustext(v, text))
            adapter.link.on_event(lambda ev, v=vehicle: self._event("link", ev.text, "warning" if ev.kind in ("lost", "foreign_autopilot", "dropped", "stalled") else "info", v))
        # The setpoint envelope (mission.executor.envelope): every target any code sends is judged on its way to the link.
        self.envelope = EnvelopeGuards.install(adapters, plan, options.envelope, roles=self.roles, report=lambda v, text, data: self._event(
            "failsafe", text, "error", v, failsafe="envelope", **data))
        # The plan's margins cover each vehicle's uncertainty up to its budget (coralguide.uncertainty): beyond it, hold.
        budget = plan.uncertainty
        budget_m = {v: budget.sigma_h_m(v) for v in VEHICLES if budget.sigma_h_m(v) > 0} if budget is not None and not budget.is_zero else None
        self.watch = FailsafeWatch(adapters, self.profiles, self.failsafes, self.envelope, self.estimates, self._expect, self._event, budget_m)

    # ------------------------------------------------------------------ operator commands (any thread)

    def pause(self) -> None:
        self._commands.append("pause")

    def resume(self) -> None:
        self._commands.append("resume")

    def hold(self) -> None:
        self._commands.append("hold")

    def abort(self) -> None:
        self._commands.append("abort")

    def return_to_start(self) -> None:
        self._commands.append("return")

    def report_obstacle(self, obstacle: dict) -> None:
        """An obstacle seen during the mission (a scenario-file obstacle table: box, cylinder or
        sphere, plan-frame metres): the executor replans around it from where both are."""
        from coralguide.obstacles import obstacle_from_dict

        parsed = obstacle_from_dict(obstacle)  # a bad description fails here, in the caller's thread
        with self._obstacles_lock:
            self._new_obstacles.append(parsed)
        self._commands.append("obstacle")

    def interrupt(self) -> None:
        """Ctrl-C: both hold; what next is the operator's call (resume, abort, return)."""
        self._commands.append("hold")

    def stop(self) -> None:
        """End the executor (leaving the vehicles holding) from any state."""
        self._commands.append("stop")

    def release(self) -> None:
        """After the mission: end the hold at the goals; each vehicle into its hold mode, then its own
        failsafes (what they will do is said first: ``mission.executor.release``)."""
        self._commands.append("release")

    @property
    def state(self) -> MissionState:
        return self._state

    @property
    def plan(self) -> PlanData:
        return self._track.plan

    @property
    def track(self) -> PlanTrack:
        return self._track

    @property
    def roles(self) -> dict[str, Role]:
        """Each vehicle's role (``mission.executor.vehicle_profile.Role``)."""
        return {v: p.role for v, p in self.profiles.items()}

    # ------------------------------------------------------------------ events and state

    def _vehicle_now(self) -> float | None:
        return self.clock.now_s()

    def _event(self, kind: str, text: str, level: str = "info", vehicle: str | None = None, **data) -> None:
        event = MissionEvent(self._unix(), kind, text, level, vehicle, self._vehicle_now(), data)
        log.debug("%s", event)  # the bus is the channel; logging only for debugging
        self.bus.publish_event(event)

    def _set_state(self, state: MissionState, reason: str = "") -> None:
        if state is self._state and reason == self._reason:
            return
        self._state, self._reason = state, reason
        self._event("state", f"{state.value}" + (f": {reason}" if reason else ""), "info", state=state.value, reason=reason)
        self._publish_snapshot(force=True)

    def _on_statustext(self, vehicle: str, text) -> None:
        self.failsafes.note_text(vehicle, text.text)
        level = "error" if text.severity <= 3 else ("warning" if text.severity == 4 else "info")
        self._event("statustext", text.text, level, vehicle, severity=text.severity)
        if self.contacts.note(vehicle, text.text, self._wall()) is not None:
            self._event("contact", f"contact after arming: {text.text}", "error", vehicle, report=text.text)

    def attach_dvl(self, client) -> None:
        """Use a DVL (``hardware.dvl_a50.DvlA50Client``) for the ROV's independent dead reckoning;
        it starts at the ROV's position when the vehicles are armed."""
        self.estimates.attach_dvl(client)

    def attach_ugps(self, fixes) -> None:
        """Use the ROV's Water Linked UGPS fixes (``mission.executor.ugps.UgpsFixes``): to register it
        (``--auv-registration ugps``) and, in flight, to keep its map on them (``MapCorrector``)."""
        from mission.executor.ugps import LocalHistory

        self._ugps = (fixes, LocalHistory(self.adapters["auv"]))

    def attach_frames(self) -> None:
        """Publish every MAVLink frame of both links on the bus (for the run log)."""
        for vehicle, adapter in self.adapters.items():
            adapter.link.add_tap(lambda direction, raw, msg, ns, v=vehicle: self.bus.publish_frame(MavlinkFrame(v, direction, raw, msg, ns)))

    # ------------------------------------------------------------------ the mission

    def run(self) -> MissionResult:
        """Fly the mission from preflight to its end; never raises for a vehicle problem."""
        try:
            self.result = self._run()
        except Exception as exc:  # noqa: BLE001 - a bug here must still leave both vehicles holding
            log.exception("executor failed")
            self._safe_hold(f"internal error: {exc}")
            self._set_state(MissionState.FAILED, f"internal error: {exc}")
            self.result = MissionResult(MissionState.FAILED, f"internal error: {exc}", self.preflight_report, self.replans, self._t_plan, list(self.watch.triggered))
        return self.result

    def _finish(self, state: MissionState, reason: str, *, release: str | None = None) -> MissionResult:
        if self.contacts.contacts and state is not MissionState.FAILED:
            state, reason = MissionState.FAILED if state is MissionState.DONE else state, self.contacts.failure_reason(reason) or reason
        self._set_state(state, reason)
        return MissionResult(state, reason, self.preflight_report, self.replans, self._t_plan, list(self.watch.triggered),
                             len(self.contacts.contacts), release)

    def _run(self) -> MissionResult:
        self._set_state(MissionState.PREFLIGHT, "checking both vehicles")
        preflight = Preflight(self.adapters, self.profiles, self.original_plan, self.options.preflight, self._preflight_item,
                              confirm=self._ask, ugps=self._ugps)
        self.preflight_report = preflight.run()
        self.preflight_parameters = preflight.parameters
        if preflight.registration is not None:
            self.registration.registered(preflight.registration, preflight.rov_track)
            self._keep_map_on_ugps(preflight.registration.sigma_m)
        if not self.preflight_report.ok:
            reasons = "; ".join(f"{i.vehicle + ': ' if i.vehicle else ''}{i.reason}" for i in self.preflight_report.failures)
            return self._finish(MissionState.FAILED, f"preflight failed: {reasons}")
        self._set_state(MissionState.READY, "preflight passed")
        warnings = len(self.preflight_report.warnings)
        question = f"Preflight passed ({warnings} warning{'s' if warnings != 1 else ''}). Arm both vehicles for {self.original_plan.source}?"
        if not self._ask("arm", question):
            return self._finish(MissionState.ABORTED, "the operator did not confirm arming")
        problem = self.registration.problem("right before arming")
        if problem is not None:
            return self._finish(MissionState.FAILED, problem)
        arming = self._arm_both()
        if arming is not None:
            return self._finish(MissionState.FAILED, arming)
        if not self._ask("start", "Both vehicles armed and holding. Fly them to the plan's start and run the plan?"):
            self._disarm_all()
            return self._finish(MissionState.ABORTED, "the operator did not start: both disarmed")
        while True:
            outcome = self._approach_and_fly()
            if outcome is COMPLETE:
                return self._done()
            if outcome is STOP:
                self._safe_hold("executor stopped")
                return self._finish(MissionState.ABORTED, "stopped by the operator")
            if outcome is ABORT:
                return self._abort()
            if outcome is RETURN:
                if not self._replan_to("return to start", goals=self._starts()):
                    self._safe_hold("cannot plan the way back to the start")
                continue
            if outcome is REPLAN:
                continue
            # HOLD: wait for the operator
            decision = self._wait_in_hold()
            if decision == "resume":
                problem = self._rearm_for_resume()
                if problem is not None:
                    self._event("command", f"cannot resume: {problem}", "error")
                    self._set_state(MissionState.HOLDING, f"cannot resume: {problem}")
                    continue
                self._maybe_replan_on_resume()
                continue
            if decision == "return":
                problem = self._rearm_for_resume()
                if problem is not None:
                    self._event("command", f"cannot return: {problem}", "error")
                    self._set_state(MissionState.HOLDING, f"cannot return: {problem}")
                    continue
                if not self._replan_to("return to start", goals=self._starts()):
                    self._safe_hold("cannot plan the way back to the start")
                continue
            if decision == "abort":
                return self._abort()
            self._safe_hold("executor stopped")
            return self._finish(MissionState.ABORTED, "stopped while holding")

    def _starts(self) -> dict[str, np.ndarray]:
        self._returning = True
        return {v: np.asarray(self.original_plan.position[v][0], dtype=float) for v in VEHICLES}

    def _ask(self, gate: str, question: str) -> bool:
        """The operator's decision at ``gate`` (the executor waits for it; nothing moves meanwhile)."""
        self._event("command", f"waiting for the operator: {question}", "info", gate=gate, question=question)
        answer = bool(self._confirm(gate, question))
        self._event("command", f"operator {'confirmed' if answer else 'declined'}: {gate}", "info", gate=gate, answer=answer)
        return answer

    def _preflight_item(self, item: PreflightItem) -> None:
        level = "info" if item.passed else ("error" if item.blocking else "warning")
        self._event("preflight", str(item), level, item.vehicle, item=item.name, passed=item.passed, blocking=item.blocking, reason=item.reason)

    # ------------------------------------------------------------------ arming

    def _arm_both(self) -> str | None:
        """GUIDED and armed on both (or None after disarming whatever was armed, and why not)."""
        self._set_state(MissionState.ARMING, "GUIDED and arming both vehicles")
        self.contacts.start()
        problem = self.control.arm_both(force=self.options.force_arm)
        if problem is not None:
            return problem
        for vehicle in VEHICLES:
            self._hold_here(vehicle)
        rov = self.adapters["auv"]
        self.estimates.start_rov_check(rov.state(), rov.link.clock.now_s(), rov.link.clock)
        return None

    def _hold_here(self, vehicle: str) -> None:
        """A stationary GUIDED target where the vehicle is (no plan motion yet)."""
        state = self.adapters[vehicle].state()
        if state.position_plan_ned is None:
            return
        self._send(vehicle, PlanPoint(np.asarray(state.position_plan_ned, dtype=float), np.zeros(3), yaw_or(state.yaw_rad, 0.0)), 0.0, None, 0.0)

    def _disarm_all(self) -> None:
        self.control.disarm_all()

    def _rearm_for_resume(self) -> str | None:
        problem = self.control.rearm(self._ask, force=self.options.force_arm)
        if problem is None:
            self.failsafes.reset()
        return problem

    def _keep_map_on_ugps(self, sigma_m: float | None) -> None:
        if self._ugps is None:
            return
        from mission.executor.ugps import MapCorrector

        fixes, history = self._ugps
        self.ugps_corrector = MapCorrector(self.adapters["auv"], fixes, history, self.options.preflight.ugps, self._event,
                                           sigma_m=sigma_m if sigma_m is not None else 2.0,
                                           on_correction=self.registration.shift,
                                           on_fix=self.estimates.ugps_fix, antenna_ne=self._boat_ne)

    def _boat_ne(self) -> np.ndarray | None:
        """The boat's position now (it carries the UGPS topside's antenna), plan north/east."""
        state = self.adapters["asv"].state()
        return None if state.position_plan_ned is None else np.asarray(state.position_plan_ned[:2], dtype=float)

    def _estimates(self) -> tuple[dict, dict]:
        if self.ugps_corrector is not None:
            self.ugps_corrector.step(self._vehicle_now())
        states = {v: self.adapters[v].state() for v in VEHICLES}
        return states, self.estimates.update(states)

    def _next_command(self) -> str | None:
        try:
            return self._commands.popleft()
        except IndexError:
            return None

    def _tether(self, estimates: dict) -> TetherSnapshot | None:
        """The tether now: its chord every cycle, its catenary and clearance at 5 Hz of vehicle time."""
        if estimates["asv"] is None or estimates["auv"] is None:
            return None
        return self.tether.watch(estimates["asv"].position_ned, estimates["auv"].position_ned, self._vehicle_now())

    # ------------------------------------------------------------------ holds

    def _safe_hold(self, reason: str, *, surface_rov: bool = False, level: str = "warning") -> None:
        """Both vehicles into their hold modes at once (each reachable one)."""
        self.control.hold_both(reason, surface_rov=surface_rov, level=level)
        self._paused = False
        self._set_state(MissionState.HOLDING, reason)

    def _wait_in_hold(self) -> str:
        """Wait (publishing) for the operator: resume, abort, return or stop; unattended, abort
        after ``unattended_hold_s``."""
        since = self._vehicle_now()
        limit = self.options.unattended_hold_s
        while True:
            command = self._next_command()
            if command in ("resume", "abort", "return", "stop"):
                self._event("command", f"{command} (while holding)", "info")
                return command
            now = self._vehicle_now()
            if limit is not None and since is not None and now is not None and now - since >= limit:
                self._event("command", f"nobody resumed within {limit:g} s of holding: abort", "warning")
                return "abort"
            states, estimates = self._estimates()
            tether = self._tether(estimates)
            if now is not None:
                self.watch.check(states, estimates, tether, now, holding=True)
            self._publish_snapshot(estimates=estimates, states=states, tether=tether, rate=0.0)
            self._sleep(self.options.hold_poll_s)

    # ------------------------------------------------------------------ replanning

    def _replan_to(self, why: str, *, goals: dict[str, np.ndarray] | None = None, extra_obstacles: list | None = None) -> bool:
        _, estimates = self._estimates()
        track = replanned_track(self._track, estimates, why, self._event, goals=goals, extra_obstacles=extra_obstacles or ())
        if track is None:
            return False
        self._track = track
        self.tether = TetherMonitor(track.plan, self.options.tether)
        self._t_plan = 0.0
        self.replans += 1
        return True

    def _maybe_replan_on_resume(self) -> None:
        _, estimates = self._estimates()
        limit = self.options.replan_deviation_m
        if limit is None or any(estimates[v] is None for v in VEHICLES):
            return
        worst = max(float(np.linalg.norm(np.asarray(estimates[v].position_ned) - self._track.at(v, self._t_plan).position_ned)) for v in VEHICLES)
        if worst > limit:
            self._replan_to(f"resuming {worst:.1f} m from the plan")

    # ------------------------------------------------------------------ snapshots

    def _publish_snapshot(self, *, estimates: dict | None = None, states: dict | None = None, tether: TetherSnapshot | None = None,
                          lags: dict | None = None, rate: float | None = None, in_plan: bool = True, force: bool = False) -> None:
        """The whole picture on the bus, at most ``snapshot_rate_hz`` of vehicle time (``force``: now)."""
        now_v = self._vehicle_now()
        if not force and now_v is not None and now_v - self._last_snapshot_v < 1.0 / self.options.snapshot_rate_hz:
            return
        self._last_snapshot_v = now_v if now_v is not None else self._last_snapshot_v
        if states is None or estimates is None:
            states, estimates = self._estimates()
            tether = self._tether(estimates)
        lags = lags or {}
        vehicles = {}
        for v in VEHICLES:
            progress = self._t_plan - lags[v] if v in lags and in_plan else None
            vehicles[v] = vehicle_snapshot(self.adapters[v], states[v], estimates[v], self._setpoints[v], self._track.at(v, self._t_plan),
                                           progress, check=self.estimates.results.get(v))
        skew = abs(lags["asv"] - lags["auv"]) if "asv" in lags and "auv" in lags and in_plan else None
        self.bus.publish_snapshot(MissionSnapshot(
            log_time_s=self._unix(), vehicle_time_s=now_v, plan_id=self._track.plan_id, plan_time_s=self._t_plan,
            plan_duration_s=self._track.duration_s, clock_rate=self.governor.rate if rate is None else rate,
            state=self._state, reason=self._reason or self.governor.reason, waypoint_index=self._track.waypoint_index(self._t_plan),
            waypoint_count=self._track.waypoint_count, skew_s=skew, replans=self.replans, vehicles=vehicles, tether=tether,
        ))
