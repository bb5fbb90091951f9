"""The mission executor: one plan flown by both vehicles at once, in GUIDED, kept in step.

``MissionExecutor.run()`` goes through the phases, each a module of its own:
preflight (``mission.preflight``) and the operator's confirmation; arming (GUIDED, then
arm, every ACK matched); the approach to the plan's start (``mission.approach``); the plan
itself, streamed as setpoints at ``rate_hz`` of **vehicle** time (``mission.guidance``),
with the plan clock slowed for both when one lags and stopped when the tether nears its
length (``mission.sync``); failsafes watched every cycle (``mission.failsafes``); replans
when a vehicle strays too far (``mission.replan``). It ends done, aborted or failed, and
always with both vehicles in a safe state.

Operators (the command line, the TUI, tests) act only through the thread-safe commands
``pause``, ``resume``, ``hold``, ``abort``, ``return_to_start`` and ``interrupt``, and learn
everything through the ``EventBus`` (``mission.events``).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from coralguide.planfile import PlanData
from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.vehicle import VehicleAdapter
from mission.approach import ApproachError, ApproachTrack
from mission.envelope import EnvelopeGuards, EnvelopeOptions
from mission.estimation import AutopilotEstimator, BoatCrossCheck, CrossCheck, CrossCheckResult, RovCrossCheck
from mission.events import EventBus, Kinematics, MavlinkFrame, MissionEvent, MissionSnapshot, MissionState, TetherSnapshot
from mission.failsafes import Action, FailsafeMonitor, FailsafeOptions, Trigger, VehicleWatch
from mission.guidance import BoatGuidance, BoatGuidanceOptions, rov_setpoint, stationary_setpoint
from mission.plan_track import PlanPoint, PlanTrack, lag_s
from mission.preflight import Preflight, PreflightItem, PreflightOptions, PreflightReport
from mission.replan import replan, yaw_or
from mission.snapshot import vehicle_snapshot
from mission.sync import ClockGovernor, SyncOptions
from mission.tether_monitor import TetherLimits, TetherMonitor

log = logging.getLogger(__name__)
VEHICLES = ("asv", "auv")
# confirm(gate, question) -> yes? Gates: "arm" (after preflight), "start" (both armed: fly to the
# plan and run it), "rearm" (a vehicle its own failsafe disarmed, to resume), "disarm" (after an abort).
Confirm = Callable[[str, str], bool]
GATES = ("arm", "start", "rearm", "disarm")


@dataclass(frozen=True)
class ExecutorOptions:
    """How a mission is flown. Times are vehicle seconds unless they say wall."""

    rate_hz: float = 10.0
    snapshot_rate_hz: float = 10.0
    preflight: PreflightOptions = field(default_factory=PreflightOptions)
    failsafes: FailsafeOptions = field(default_factory=FailsafeOptions)
    sync: SyncOptions = field(default_factory=SyncOptions)
    tether: TetherLimits = field(default_factory=TetherLimits)
    boat: BoatGuidanceOptions = field(default_factory=BoatGuidanceOptions)
    envelope: EnvelopeOptions = field(default_factory=EnvelopeOptions)  # the setpoint envelope in front of the links
    force_arm: bool = False
    approach_tolerance_m: float = 0.3
    approach_settle_s: float = 20.0
    goal_tolerance_m: float = 0.5
    goal_settle_s: float = 15.0
    replan_deviation_m: float | None = 2.5
    replan_after_s: float = 3.0
    max_replans: int = 3
    on_done: str = "hold"  # hold | disarm
    hold_poll_s: float = 0.1  # wall

    def __post_init__(self) -> None:
        if not 1.0 <= self.rate_hz <= 50.0:
            raise ValueError(f"--rate {self.rate_hz:g}: the setpoint rate must be 1-50 Hz (10 is the default)")
        if self.on_done not in ("hold", "disarm"):
            raise ValueError("on_done must be 'hold' or 'disarm'")


@dataclass
class MissionResult:
    state: MissionState
    reason: str
    preflight: PreflightReport | None = None
    replans: int = 0
    plan_time_s: float = 0.0
    failsafes: list[str] = field(default_factory=list)

    @property
    def completed(self) -> bool:
        return self.state is MissionState.DONE


class _Outcome(str):
    """How a flying phase ended."""


COMPLETE, HOLD, ABORT, RETURN, REPLAN, STOP = (_Outcome(x) for x in ("complete", "hold", "abort", "return", "replan", "stop"))


class MissionExecutor:
    """Flies one plan on a boat (ArduRover) and a ROV (ArduSub)."""

    def __init__(self, adapters: dict[str, VehicleAdapter], plan: PlanData, *, options: ExecutorOptions = ExecutorOptions(),
                 bus: EventBus | None = None, confirm: Confirm = lambda _gate, _question: False,
                 wall_clock: Callable[[], float] = time.monotonic, unix_clock: Callable[[], float] = time.time,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not isinstance(adapters.get("asv"), ArduRoverAdapter) or not isinstance(adapters.get("auv"), ArduSubAdapter):
            raise TypeError("adapters must be {'asv': ArduRoverAdapter, 'auv': ArduSubAdapter}")
        self.adapters = adapters
        self.original_plan = plan
        self.options = options
        self.bus = bus or EventBus()
        self._confirm = confirm
        self._wall = wall_clock
        self._unix = unix_clock
        self._sleep = sleep
        self._track = PlanTrack(plan)
        self._t_plan = 0.0
        self._state = MissionState.PREFLIGHT
        self._reason = ""
        self._commands: queue.Queue[str] = queue.Queue()
        self._paused = False
        self.replans = 0
        self.governor = ClockGovernor(options.sync)
        self.tether = TetherMonitor(plan, options.tether)
        self.failsafes = FailsafeMonitor(plan.world.bounds, options.failsafes)
        self.estimators = {"asv": AutopilotEstimator(surface_down_m=float(plan.position["asv"][0][2])), "auv": AutopilotEstimator()}
        origin = (plan.origin["lat_deg"], plan.origin["lon_deg"], plan.origin["alt_m"])
        self.cross_checks: dict[str, CrossCheck] = {"asv": BoatCrossCheck(origin)}
        self._checks: dict[str, CrossCheckResult | None] = {v: None for v in VEHICLES}
        self._dvl = None
        self.boat_guidance = BoatGuidance(options.boat)
        self._setpoints: dict[str, Kinematics | None] = {v: None for v in VEHICLES}
        self._expect = {v: {"guided": False, "armed": False} for v in VEHICLES}
        self._clock_lock = threading.Lock()
        self._mission_v: float | None = None
        self._clock_ref: str | None = None
        self._clock_reading: float | None = None
        self._clock_rate = 1.0
        self._clock_wall = 0.0
        self._last_snapshot_v = -1e9
        self._triggered: list[str] = []
        self.preflight_report: PreflightReport | None = None
        self.preflight_parameters: dict[str, dict[str, float]] = {}
        self.result: MissionResult | None = None
        self._returning = False
        for vehicle, adapter in adapters.items():
            adapter.on_statustext(lambda text, v=vehicle: self._on_statustext(v, text))
            adapter.link.on_event(lambda ev, v=vehicle: self._event("link", ev.text, "warning" if ev.kind in ("lost", "foreign_autopilot", "dropped") else "info", v))
        # The setpoint envelope (mission.envelope): every target any code sends is judged on its way to the link.
        self.envelope = EnvelopeGuards.install(adapters, plan, options.envelope, report=lambda v, text, data: self._event(
            "failsafe", text, "error", v, failsafe="envelope", **data))

    # ------------------------------------------------------------------ operator commands (any thread)

    def pause(self) -> None:
        self._commands.put("pause")

    def resume(self) -> None:
        self._commands.put("resume")

    def hold(self) -> None:
        self._commands.put("hold")

    def abort(self) -> None:
        self._commands.put("abort")

    def return_to_start(self) -> None:
        self._commands.put("return")

    def interrupt(self) -> None:
        """Ctrl-C: both hold; what next is the operator's call (resume, abort, return)."""
        self._commands.put("hold")

    def stop(self) -> None:
        """End the executor (leaving the vehicles holding) from any state."""
        self._commands.put("stop")

    @property
    def state(self) -> MissionState:
        return self._state

    @property
    def plan(self) -> PlanData:
        return self._track.plan

    @property
    def track(self) -> PlanTrack:
        return self._track

    # ------------------------------------------------------------------ events and state

    def _vehicle_now(self) -> float | None:
        """The mission's vehicle time [s]: continuous and never going back, advanced by the ROV's
        clock (the boat's when the ROV is not heard; the wall clock at the last rate when neither is)."""
        with self._clock_lock:
            wall = self._wall()
            readings = {}
            for vehicle in ("auv", "asv"):
                link = self.adapters[vehicle].link
                readings[vehicle] = link.clock.now_s() if link.connected and link.clock.known else None
            ref = "auv" if readings["auv"] is not None else ("asv" if readings["asv"] is not None else None)
            if self._mission_v is None:
                if ref is None:
                    return None
                self._mission_v = readings[ref]
            elif ref is not None and ref == self._clock_ref and self._clock_reading is not None:
                self._mission_v += max(0.0, readings[ref] - self._clock_reading)
            else:  # switching clocks, or none heard: carry on at the last rate
                self._mission_v += max(0.0, (wall - self._clock_wall) * self._clock_rate)
            self._clock_ref = ref
            self._clock_reading = readings[ref] if ref is not None else None
            if ref is not None:
                self._clock_rate = self.adapters[ref].link.clock.rate
            self._clock_wall = wall
            return self._mission_v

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

    def attach_dvl(self, client) -> None:
        """Use a DVL (``hardware.dvl_a50.DvlA50Client``) for the ROV's independent dead reckoning;
        it starts at the ROV's position when the vehicles are armed."""
        self._dvl = client

    def _start_rov_check(self) -> None:
        if self._dvl is None:
            return
        state = self.adapters["auv"].state()
        now = self.adapters["auv"].link.clock.now_s()
        if state.position_plan_ned is None or now is None:
            return
        check = RovCrossCheck(np.asarray(state.position_plan_ned, dtype=float), now)
        clock = self.adapters["auv"].link.clock
        self._dvl.subscribe(lambda report: check.on_dvl(clock.now_s(), report), kinds=("velocity",))
        self.cross_checks["auv"] = check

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
            self.result = MissionResult(MissionState.FAILED, f"internal error: {exc}", self.preflight_report, self.replans, self._t_plan, self._triggered)
        return self.result

    def _finish(self, state: MissionState, reason: str) -> MissionResult:
        self._set_state(state, reason)
        return MissionResult(state, reason, self.preflight_report, self.replans, self._t_plan, list(self._triggered))

    def _run(self) -> MissionResult:
        self._set_state(MissionState.PREFLIGHT, "checking both vehicles")
        preflight = Preflight(self.adapters, self.original_plan, self.options.preflight, self._preflight_item, sleep=self._sleep)
        self.preflight_report = preflight.run()
        self.preflight_parameters = preflight.parameters
        if not self.preflight_report.ok:
            reasons = "; ".join(f"{i.vehicle + ': ' if i.vehicle else ''}{i.reason}" for i in self.preflight_report.failures)
            return self._finish(MissionState.FAILED, f"preflight failed: {reasons}")
        self._set_state(MissionState.READY, "preflight passed")
        warnings = len(self.preflight_report.warnings)
        question = f"Preflight passed ({warnings} warning{'s' if warnings != 1 else ''}). Arm both vehicles for {self.original_plan.source}?"
        if not self._ask("arm", question):
            return self._finish(MissionState.ABORTED, "the operator did not confirm arming")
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
        """GUIDED and armed on both, or None after disarming whatever was armed and a reason."""
        self._set_state(MissionState.ARMING, "GUIDED and arming both vehicles")
        for vehicle in ("asv", "auv"):
            adapter = self.adapters[vehicle]
            result = adapter.set_mode("GUIDED")
            self._event("arming", str(result), "info" if result.ok else "error", vehicle)
            if not result.ok:
                self._disarm_all()
                return f"{vehicle} refused GUIDED: {result}"
            self._expect[vehicle]["guided"] = True
        for vehicle in ("auv", "asv"):
            adapter = self.adapters[vehicle]
            result = adapter.arm(force=self.options.force_arm)
            self._event("arming", str(result), "info" if result.ok else "error", vehicle)
            if not result.ok:
                self._disarm_all()
                return f"{vehicle} refused to arm: {result}; nothing was moved"
            self._expect[vehicle]["armed"] = True
            self._hold_here(vehicle)
        self._start_rov_check()
        return None

    def _hold_here(self, vehicle: str) -> None:
        """A stationary GUIDED target where the vehicle is (no plan motion yet)."""
        state = self.adapters[vehicle].state()
        if state.position_plan_ned is None:
            return
        self._send(vehicle, PlanPoint(np.asarray(state.position_plan_ned, dtype=float), np.zeros(3), yaw_or(state.yaw_rad, 0.0)), 0.0, None, 0.0)

    def _disarm_all(self) -> None:
        for vehicle, adapter in self.adapters.items():
            self._expect[vehicle] = {"guided": False, "armed": False}
            if adapter.state().armed:
                self._event("arming", str(adapter.disarm()), "info", vehicle)

    def _rearm_for_resume(self) -> str | None:
        for vehicle in ("asv", "auv"):
            adapter = self.adapters[vehicle]
            if not adapter.link.connected:
                return f"no link to {vehicle}"
            result = adapter.set_mode("GUIDED")
            self._event("command", str(result), "info" if result.ok else "error", vehicle)
            if not result.ok:
                return str(result)
            self._expect[vehicle]["guided"] = True
        for vehicle in ("auv", "asv"):
            adapter = self.adapters[vehicle]
            if not adapter.state().armed:
                if not self._ask("rearm", f"{vehicle} is disarmed. Arm it again to resume?"):
                    return f"{vehicle} stays disarmed (not confirmed)"
                result = adapter.arm(force=self.options.force_arm)
                self._event("arming", str(result), "info" if result.ok else "error", vehicle)
                if not result.ok:
                    return str(result)
            self._expect[vehicle]["armed"] = True
        self.failsafes.reset()
        return None

    # ------------------------------------------------------------------ flying

    def _estimates(self) -> tuple[dict, dict]:
        states = {v: self.adapters[v].state() for v in VEHICLES}
        estimates = {v: self.estimators[v].update(states[v]) for v in VEHICLES}
        for v, check in self.cross_checks.items():
            self._checks[v] = check.update(states[v], estimates[v])
        return states, estimates

    def _divergence(self, vehicle: str) -> str | None:
        check = self._checks.get(vehicle)
        if check is None or not check.divergent:
            return None
        return f"autopilot {check.gap_m:.1f} m ({check.gap_sigmas:.0f} sigma) from the independent filter"

    def _approach_and_fly(self) -> _Outcome:
        states, estimates = self._estimates()
        here = {v: (estimates[v].position_ned if estimates[v] else None) for v in VEHICLES}
        if any(p is None for p in here.values()):
            self._safe_hold("no position for both vehicles")
            return HOLD
        targets = {v: self._track.at(v, self._t_plan) for v in VEHICLES}
        far = {v: float(np.linalg.norm(np.asarray(here[v]) - targets[v].position_ned)) for v in VEHICLES}
        if max(far.values()) > self.options.approach_tolerance_m:
            try:
                approach = ApproachTrack(self._track.plan, here, {v: targets[v].position_ned for v in VEHICLES},
                                         {v: targets[v].yaw_rad for v in VEHICLES})
            except ApproachError as exc:
                self._event("failsafe", str(exc), "error")
                if self._replan_to(str(exc)):
                    return REPLAN
                self._safe_hold(str(exc))
                return HOLD
            self._set_state(MissionState.APPROACH, "to the plan: " + ", ".join(f"{v} {d:.1f} m" for v, d in far.items()))
            outcome = self._fly(approach, approach=True)
            if outcome is not COMPLETE:
                return outcome
        self.failsafes.reset({"geofence", "tether"})  # judged afresh now that the vehicles are on the plan
        self._set_state(MissionState.RUNNING, f"plan {self._track.plan_id} from t = {self._t_plan:.1f} s")
        return self._fly(self._track, approach=False)

    def _send(self, vehicle: str, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float) -> None:
        adapter = self.adapters[vehicle]
        if vehicle == "auv":
            setpoint = rov_setpoint(point, rate)
            adapter.send_setpoint(setpoint)
            self._setpoints[vehicle] = Kinematics(setpoint.position_ned, setpoint.velocity_ned, setpoint.yaw_rad)
            return
        assert isinstance(adapter, ArduRoverAdapter)
        command = self.boat_guidance.command(point, rate, estimate, dt_s)
        if command.position_ned is not None:
            adapter.send_setpoint(stationary_setpoint(command.position_ned, None))
            self._setpoints[vehicle] = Kinematics(command.position_ned, command.velocity_ned, None)
        else:
            adapter.send_heading_speed(command.heading_rad, command.speed_m_s)
            self._setpoints[vehicle] = Kinematics(point.position_ned, command.velocity_ned, command.heading_rad)

    def _fly(self, track: PlanTrack | ApproachTrack, *, approach: bool) -> _Outcome:
        """Stream ``track`` until it is flown, or something stops it."""
        o = self.options
        period = 1.0 / o.rate_hz
        t = 0.0 if approach else self._t_plan
        self.governor.reset(0.0 if approach else self.governor.rate)
        self.boat_guidance.reset()
        last_v = self._vehicle_now()
        ended_at: float | None = None
        strayed_since: float | None = None
        while True:
            now_v = self._vehicle_now()
            if now_v is None or last_v is None:
                self._sleep(0.01)
                last_v = now_v
                continue
            dt = min(max(0.0, now_v - last_v), 0.5)
            last_v = now_v
            states, estimates = self._estimates()
            tether = self._tether(estimates)
            trigger = self._check_failsafes(states, estimates, tether, now_v, approach=approach)
            if trigger is None and (trigger := self.envelope.trigger()) is not None:  # targets refused for too long (mission.envelope)
                self._triggered.append(trigger.text)
                self._event("failsafe", f"{trigger.text}: {trigger.action.value}", "critical", trigger.vehicle, failsafe="envelope", action=trigger.action.value)
            if trigger is not None:
                return self._on_failsafe(trigger)
            command = self._next_command()
            if command is not None and command != "resume":
                if command == "pause":
                    self._paused = True
                    self._set_state(MissionState.PAUSED, "paused by the operator: both wait in GUIDED")
                elif command == "hold":
                    self._safe_hold("hold by the operator")
                    return HOLD
                elif command == "abort":
                    return ABORT
                elif command == "return":
                    return RETURN
                elif command == "stop":
                    return STOP
            elif command == "resume" and self._paused:
                self._paused = False
                self._set_state(MissionState.APPROACH if approach else MissionState.RUNNING, "resumed by the operator")
            lags = {}
            for v in VEHICLES:
                if estimates[v] is not None and estimates[v].position_ned is not None:
                    position = np.asarray(estimates[v].position_ned)
                    lags[v] = t - track.progress_s(v, t, position) if isinstance(track, PlanTrack) else lag_s(track.at(v, t), position)
            near = tether is not None and tether.level == "near" and not approach  # the approach is what closes it up
            rate = self.governor.update(lags, dt, tether_near=near, paused=self._paused)
            t = min(t + rate * dt, track.duration_s)
            points = {v: track.at(v, t) for v in VEHICLES}
            for v in VEHICLES:
                self._send(v, points[v], rate, estimates[v], dt)
            if not approach:
                self._t_plan = t
                strayed = self._strayed(points, estimates)
                if strayed is not None:
                    strayed_since = strayed_since if strayed_since is not None else now_v
                    if now_v - strayed_since >= o.replan_after_s and self.replans < o.max_replans:
                        if self._replan_to(strayed):
                            return REPLAN
                        strayed_since = None
                else:
                    strayed_since = None
            self._publish_snapshot(points=points, estimates=estimates, states=states, tether=tether, lags=lags, rate=rate, plan_t=t, track=track)
            if t >= track.duration_s - 1e-9:
                ended_at = ended_at if ended_at is not None else now_v
                tolerance = o.approach_tolerance_m if approach else o.goal_tolerance_m
                arrived = all(estimates[v] is not None and np.linalg.norm(np.asarray(estimates[v].position_ned) - points[v].position_ned) <= tolerance
                              for v in VEHICLES)
                settle = o.approach_settle_s if approach else o.goal_settle_s
                if arrived or now_v - ended_at >= settle:
                    if not arrived:
                        gaps = {v: float(np.linalg.norm(np.asarray(estimates[v].position_ned) - points[v].position_ned)) for v in VEHICLES if estimates[v]}
                        self._event("info", f"{'approach' if approach else 'plan'} ended with {', '.join(f'{v} {d:.2f} m' for v, d in gaps.items())} to go",
                                    "warning")
                    return COMPLETE
            self._wait_tick(now_v + period)

    def _wait_tick(self, next_v: float) -> None:
        """Sleep until the vehicle clock reaches ``next_v`` (bounded, in wall time)."""
        now_v = self._vehicle_now()
        rate = max(self._clock_rate, 1e-3)
        if now_v is None:
            self._sleep(0.01)
            return
        self._sleep(min(max(0.0, (next_v - now_v) / rate), 0.5))

    def _next_command(self) -> str | None:
        try:
            return self._commands.get_nowait()
        except queue.Empty:
            return None

    def _drain_command(self, name: str) -> None:
        kept = []
        while True:
            command = self._next_command()
            if command is None:
                break
            if command != name:
                kept.append(command)
        for command in kept:
            self._commands.put(command)

    def _tether(self, estimates: dict) -> TetherSnapshot | None:
        if estimates["asv"] is None or estimates["auv"] is None:
            return None
        return self.tether.evaluate(estimates["asv"].position_ned, estimates["auv"].position_ned)

    def _strayed(self, points: dict[str, PlanPoint], estimates: dict) -> str | None:
        limit = self.options.replan_deviation_m
        if limit is None:
            return None
        for v in VEHICLES:
            e = estimates[v]
            if e is not None and e.position_ned is not None:
                distance = float(np.linalg.norm(np.asarray(e.position_ned) - points[v].position_ned))
                if distance > limit:
                    return f"{v} {distance:.1f} m from its plan"
        return None

    # ------------------------------------------------------------------ failsafes and holds

    def _check_failsafes(self, states, estimates, tether, now_v: float, *, approach: bool = False) -> Trigger | None:
        """The failsafes that just fired (each an event); the first that acts. On the approach the
        geofence and the tether are not judged: the vehicles are on their way back from wherever
        they drifted, on legs already checked clear."""
        watches = {}
        for v in VEHICLES:
            link = self.adapters[v].link
            watches[v] = VehicleWatch(states[v], estimates[v], link.silence_vehicle_s(), self._expect[v]["guided"], self._expect[v]["armed"],
                                      link.silence_wall_s(), self._divergence(v))
        first_acting = None
        for trigger in self.failsafes.check(watches, tether, now_v):
            if approach and trigger.kind in ("geofence", "tether"):
                continue
            self._triggered.append(trigger.text)
            self._event("failsafe", f"{trigger.text}: {trigger.action.value}", "warning" if trigger.action is Action.WARN else "critical",
                        trigger.vehicle, failsafe=trigger.kind, action=trigger.action.value)
            if trigger.action is not Action.WARN and first_acting is None:
                first_acting = trigger
        for kind, vehicle in self.failsafes.cleared:
            self._event("failsafe", f"{kind} failsafe cleared" + (f" on {vehicle}" if vehicle else ""), "info", vehicle, failsafe=kind, cleared=True)
        return first_acting

    def _on_failsafe(self, trigger: Trigger) -> _Outcome:
        if trigger.action is Action.ABORT:
            self._safe_hold(trigger.text)
            return ABORT
        self._safe_hold(trigger.text, surface_rov=trigger.action is Action.SURFACE)
        return HOLD

    def _reachable(self, vehicle: str) -> bool:
        link = self.adapters[vehicle].link
        silence, silence_wall = link.silence_vehicle_s(), link.silence_wall_s()
        o = self.options.failsafes
        return link.connected and silence is not None and (silence <= o.link_loss_s or silence_wall <= o.link_loss_min_wall_s)

    def _safe_hold(self, reason: str, *, surface_rov: bool = False, level: str = "warning") -> None:
        """Both vehicles into their hold modes at once (each reachable one), in parallel; each
        vehicle's result is an event the moment it is known."""
        started = self._wall()
        results: dict[str, str] = {}

        def hold(vehicle: str) -> None:
            adapter = self.adapters[vehicle]
            result = adapter.surface() if surface_rov and isinstance(adapter, ArduSubAdapter) else adapter.hold()
            results[vehicle] = str(result)
            self._event("hold", f"{result} ({reason})", level if result.ok else "error", vehicle, ok=result.ok, reason=reason)

        threads = []
        for vehicle in VEHICLES:
            self._expect[vehicle]["guided"] = False
            if self._reachable(vehicle):
                threads.append(threading.Thread(target=hold, args=(vehicle,), daemon=True))
            else:
                results[vehicle] = "unreachable: its own failsafes act"
                self._event("hold", f"{vehicle} unreachable ({reason}): it keeps its last target until its own failsafes act",
                            "warning", vehicle, ok=False, reason=reason)
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=5.0)
        self._paused = False
        took = self._wall() - started
        self._event("hold", f"both hold ({reason}) in {took:.2f} s: " + "; ".join(f"{v}: {r}" for v, r in results.items()),
                    level, None, reason=reason, wall_s=took)
        self._set_state(MissionState.HOLDING, reason)

    def _wait_in_hold(self) -> str:
        """Wait (publishing) for the operator: resume, abort, return or stop."""
        while True:
            command = self._next_command()
            if command in ("resume", "abort", "return", "stop"):
                self._event("command", f"{command} (while holding)", "info")
                return command
            states, estimates = self._estimates()
            now_v = self._vehicle_now()
            tether = self._tether(estimates)
            if now_v is not None:
                watches = {v: VehicleWatch(states[v], estimates[v], self.adapters[v].link.silence_vehicle_s(), False, self._expect[v]["armed"],
                                           self.adapters[v].link.silence_wall_s()) for v in VEHICLES}
                for trigger in self.failsafes.check(watches, tether, now_v):
                    self._triggered.append(trigger.text)
                    self._event("failsafe", f"{trigger.text} (while holding)", "warning", trigger.vehicle, failsafe=trigger.kind)
                    if trigger.kind == "disarmed":
                        self._expect[trigger.vehicle]["armed"] = False
                for kind, vehicle in self.failsafes.cleared:
                    self._event("failsafe", f"{kind} failsafe cleared" + (f" on {vehicle}" if vehicle else ""), "info", vehicle, failsafe=kind, cleared=True)
            points = {v: self._track.at(v, self._t_plan) for v in VEHICLES}
            self._publish_snapshot(points=points, estimates=estimates, states=states, tether=tether, rate=0.0, plan_t=self._t_plan, track=self._track)
            self._sleep(self.options.hold_poll_s)

    def _abort(self) -> MissionResult:
        if self._state is not MissionState.HOLDING:
            self._safe_hold("abort")
        if self._ask("disarm", "Both vehicles hold. Disarm both and end the mission?"):
            self._disarm_all()
            return self._finish(MissionState.ABORTED, "aborted: both disarmed")
        return self._finish(MissionState.ABORTED, "aborted: both left holding")

    def _done(self) -> MissionResult:
        what = "returned to the start" if self._returning else "mission complete"
        self._event("info", f"plan flown ({self._track.duration_s:.1f} s of plan, {self.replans} replans)")
        self._safe_hold(what, level="info")
        if self.options.on_done == "disarm":
            self._disarm_all()
        return self._finish(MissionState.DONE, what + (", both disarmed" if self.options.on_done == "disarm" else ", both holding"))

    # ------------------------------------------------------------------ replanning

    def _replan_to(self, why: str, *, goals: dict[str, np.ndarray] | None = None) -> bool:
        _, estimates = self._estimates()
        if any(estimates[v] is None for v in VEHICLES):
            return False
        starts = {v: np.asarray(estimates[v].position_ned, dtype=float) for v in VEHICLES}
        yaws = {v: yaw_or(estimates[v].yaw_rad, self._track.start_yaw(v)) for v in VEHICLES}
        plan_id = self._track.plan_id + 1
        self._event("replan", f"replanning ({why})", "warning", plan_id=plan_id)
        try:
            data = replan(self._track.plan, starts, yaws, goals=goals, plan_id=plan_id)
        except Exception as exc:  # noqa: BLE001 - the planner's error is reported, the mission holds
            self._event("replan", f"replan failed: {exc}", "error", plan_id=plan_id)
            return False
        self._track = PlanTrack(data, plan_id)
        self.tether = TetherMonitor(data, self.options.tether)
        self._t_plan = 0.0
        self.replans += 1
        self._event("replan", f"plan {plan_id}: {self._track.duration_s:.1f} s, {self._track.waypoint_count} waypoints", "info",
                    plan_id=plan_id, plan=data.raw)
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

    def _publish_snapshot(self, *, points: dict | None = None, estimates: dict | None = None, states: dict | None = None,
                          tether: TetherSnapshot | None = None, lags: dict | None = None, rate: float | None = None,
                          plan_t: float | None = None, track: PlanTrack | ApproachTrack | None = None, force: bool = False) -> None:
        now_v = self._vehicle_now()
        if not force and now_v is not None and now_v - self._last_snapshot_v < 1.0 / self.options.snapshot_rate_hz:
            return
        self._last_snapshot_v = now_v if now_v is not None else self._last_snapshot_v
        if states is None or estimates is None:
            states, estimates = self._estimates()
            tether = self._tether(estimates)
        plan_t = self._t_plan if plan_t is None else plan_t
        in_plan = track is None or isinstance(track, PlanTrack)
        plan_points = {v: self._track.at(v, self._t_plan) for v in VEHICLES}
        lags = lags or {}
        vehicles = {}
        for v in VEHICLES:
            progress = None if v not in lags or not in_plan else self._t_plan - lags[v]
            vehicles[v] = vehicle_snapshot(self.adapters[v], states[v], estimates[v], self._setpoints[v], plan_points[v], progress,
                                           check=self._checks.get(v))
        skew = abs(lags["asv"] - lags["auv"]) if "asv" in lags and "auv" in lags and in_plan else None
        snapshot = MissionSnapshot(
            log_time_s=self._unix(), vehicle_time_s=now_v, plan_id=self._track.plan_id, plan_time_s=self._t_plan,
            plan_duration_s=self._track.duration_s, clock_rate=self.governor.rate if rate is None else rate,
            state=self._state, reason=self._reason or self.governor.reason, waypoint_index=self._track.waypoint_index(self._t_plan),
            waypoint_count=self._track.waypoint_count, skew_s=skew, replans=self.replans, vehicles=vehicles, tether=tether,
        )
        self.bus.publish_snapshot(snapshot)

