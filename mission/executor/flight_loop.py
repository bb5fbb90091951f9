"""The executor's flying loop: a track streamed cycle by cycle until it is flown or something
stops it (a part of the executor).

``FlightLoop`` is the phase of ``mission.executor.mission_executor.MissionExecutor`` between
arming and the plan's end, kept in a module of its own: the approach to the plan's start
(``mission.executor.approach``), then the plan itself. Each cycle, on the vehicles' clock: the
estimates and the tether, the failsafe round (``mission.executor.failsafe_watch``), the
operator's commands, each vehicle's lag, the plan clock's rate (``mission.executor.sync``),
the setpoints (``mission.executor.vehicle_guidance``), a replan when a vehicle strays, and the
snapshot on the bus. Each flying phase ends with an outcome (``COMPLETE``, ``HOLD``, ``ABORT``,
``RETURN``, ``REPLAN``, ``STOP``) that ``MissionExecutor`` acts on.
"""

from __future__ import annotations

import numpy as np

from coralguide.vehicles import VEHICLES
from mission.events import Kinematics, MissionState
from mission.executor.approach import ApproachError, ApproachTrack, into_bounds, settled
from mission.executor.failsafes import Action, Trigger
from mission.executor.plan_track import PlanPoint, PlanTrack
from mission.executor.replan import strayed_from_plan


class _Outcome(str):
    """How a flying phase ended."""


COMPLETE, HOLD, ABORT, RETURN, REPLAN, STOP = (_Outcome(x) for x in ("complete", "hold", "abort", "return", "replan", "stop"))


class FlightLoop:
    """The executor's methods from the approach to the plan's end (mixed into ``MissionExecutor``)."""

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
                # A vehicle that drifted out of the plan's bounds (disarmed, in a current) starts its
                # leg at the nearest point inside them: the setpoint envelope sends nothing outside.
                approach = ApproachTrack(self._track.plan, {v: into_bounds(self._track.plan.world.bounds, p) for v, p in here.items()},
                                         {v: targets[v].position_ned for v in VEHICLES}, {v: targets[v].yaw_rad for v in VEHICLES},
                                         roles=self.roles)
            except ApproachError as exc:
                self._event("failsafe", str(exc), "error")
                # At most max_replans: a replan whose approach is refused again (a boat against a
                # monopile may not move closer to it, and every new plan starts beyond it) would
                # replan for ever, while no vehicle second passes.
                if self.replans < self.options.max_replans and self._replan_to(str(exc)):
                    return REPLAN
                tried = f" ({self.replans} replans did not clear it)" if self.replans >= self.options.max_replans else ""
                self._safe_hold(str(exc) + tried)
                return HOLD
            self._set_state(MissionState.APPROACH, "to the plan: " + ", ".join(f"{v} {d:.1f} m" for v, d in far.items()))
            outcome = self._fly(approach, approach=True)
            if outcome is not COMPLETE:
                return outcome
        self.failsafes.reset({"geofence", "tether"})  # judged afresh now that the vehicles are on the plan
        problem = self.registration.problem("right before the plan starts")
        if problem is not None:
            self._safe_hold(problem)
            return HOLD
        self._set_state(MissionState.RUNNING, f"plan {self._track.plan_id} from t = {self._t_plan:.1f} s")
        return self._fly(self._track, approach=False)

    def _send(self, vehicle: str, point: PlanPoint, rate: float, estimate: Kinematics | None, dt_s: float,
              lead: PlanPoint | None = None) -> None:
        self._setpoints[vehicle] = self.guidance[vehicle].send(point, rate, estimate, dt_s, lead_point=lead)

    def _fly(self, track: PlanTrack | ApproachTrack, *, approach: bool) -> _Outcome:
        """Stream ``track`` until it is flown, or something stops it."""
        o = self.options
        period = 1.0 / o.rate_hz
        t = 0.0 if approach else self._t_plan
        self.governor.reset(0.0 if approach else self.governor.rate)
        for guidance in self.guidance.values():
            guidance.reset()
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
            trigger = self.watch.check(states, estimates, tether, now_v, approach=approach)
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
                elif command == "obstacle" and not approach:
                    with self._obstacles_lock:
                        seen, self._new_obstacles = self._new_obstacles, []
                    if self._replan_to(f"{len(seen)} obstacle(s) reported", extra_obstacles=seen):
                        return REPLAN
            elif command == "resume" and self._paused:
                self._paused = False
                self._set_state(MissionState.APPROACH if approach else MissionState.RUNNING, "resumed by the operator")
            lags = {}
            for v in VEHICLES:
                if estimates[v] is not None and estimates[v].position_ned is not None:
                    position = np.asarray(estimates[v].position_ned)
                    lags[v] = track.behind_s(v, t, position)
            near = tether is not None and tether.level == "near" and not approach  # the approach is what closes it up
            rate = self.governor.update(lags, dt, tether_near=near, paused=self._paused)
            t = min(t + rate * dt, track.duration_s)
            points = {v: track.at(v, t) for v in VEHICLES}
            for v in VEHICLES:
                lead = self.guidance[v].lead_plan_s(rate)
                self._send(v, points[v], rate, estimates[v], dt, track.at(v, t + lead) if lead > 0 else None)
            if not approach:
                self._t_plan = t
                strayed = strayed_from_plan(points, estimates, o.replan_deviation_m)
                if strayed is not None:
                    strayed_since = strayed_since if strayed_since is not None else now_v
                    if now_v - strayed_since >= o.replan_after_s and self.replans < o.max_replans:
                        if self._replan_to(strayed):
                            return REPLAN
                        strayed_since = None
                else:
                    strayed_since = None
            self._publish_snapshot(estimates=estimates, states=states, tether=tether, lags=lags, rate=rate, in_plan=not approach)
            if t >= track.duration_s - 1e-9:
                ended_at = ended_at if ended_at is not None else now_v
                tolerance = o.approach_tolerance_m if approach else o.goal_tolerance_m
                arrived = all(settled(estimates[v], points[v].position_ned, tolerance, o.settled_speed_m_s) for v in VEHICLES)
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
        rate = max(self.clock.rate, 1e-3)
        if now_v is None:
            self._sleep(0.01)
            return
        self._sleep(min(max(0.0, (next_v - now_v) / rate), 0.5))

    def _on_failsafe(self, trigger: Trigger) -> _Outcome:
        if trigger.action is Action.ABORT:
            self._safe_hold(trigger.text)
            return ABORT
        self._safe_hold(trigger.text, surface_rov=trigger.action is Action.SURFACE)
        return HOLD

