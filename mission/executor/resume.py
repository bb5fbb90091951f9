"""``coralguide run --resume run.mcap``: finish a mission whose executor was killed.

The run log holds all a new executor needs (``ResumePoint.from_log``): the plan being flown (the
newest ``/plan``, after any replan), where the mission was (the last ``/mission/state``), how the
vehicles were reached (the ``vehicles`` metadata: connection strings), the newest time each
vehicle stamped (to tell a vehicle that rebooted since), and the ROV's registration: the offset
between its EKF frame and the plan frame, as the pairs of its reported LOCAL_POSITION_NED and the
plan-frame position the executor made of it (median over the last snapshots).

``reattach`` (handed to ``mission.flight.fly`` as its ``prepare``) then, on the live links: waits
for both vehicles, asks for their telemetry again, refuses a ROV that rebooted (its dead-reckoned
frame is gone), re-registers the ROV with the logged offset, waits for both positions, and replans
from where they are now to the logged plan's goals (``mission.executor.replan``). The executor flies that
plan as any other: preflight (keeping the registration), the operator's confirmations, arming
(the vehicles' own failsafes may have disarmed them or put them in HOLD), and the rest.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import orjson

from coralguide.errors import SourcedError
from coralguide.planfile import PlanData, parse_plan
from coralguide.vehicles import VEHICLES
from hardware.frames import FrameMap
from logs.reader import LogReader
from logs.topics import PLAN_TOPIC, STATE_TOPIC, decoded_topic
from mission.executor.replan import replan, yaw_or

_TIMESTAMPED = ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYSTEM_TIME")
_REGISTRATION_SNAPSHOTS = 50


class ResumeError(SourcedError):
    """The log cannot be resumed from, or the vehicles are not as it left them; names the fix."""


@dataclass(frozen=True)
class ResumePoint:
    """Where a logged mission stood (see the module docstring). Positions plan-frame NED [m]."""

    source: str
    plan: PlanData
    plan_id: int
    plan_time_s: float
    state: str
    reason: str
    endpoints: dict[str, str]
    gcs_system_id: int | None
    rov_frame: FrameMap | None
    vehicle_time_s: dict[str, float]
    estimates: dict[str, np.ndarray | None]
    log_end_unix_s: float

    @classmethod
    def from_log(cls, path: str | Path) -> "ResumePoint":
        """Read ``path`` (complete, or cut short by a kill); ``ResumeError`` if it cannot be resumed."""
        source = str(path)
        plans: dict[int, dict[str, Any]] = {}
        states: list[tuple[int, dict[str, Any]]] = []
        local: list[tuple[int, tuple[float, float, float]]] = []
        newest: dict[str, float] = {}
        local_topic = decoded_topic("auv", "rx", "LOCAL_POSITION_NED")
        stamped = {decoded_topic(v, "rx", t): v for v in VEHICLES for t in _TIMESTAMPED}
        with LogReader(path) as reader:
            metadata = dict(reader.metadata)
            for message in reader.messages([PLAN_TOPIC, STATE_TOPIC, local_topic, *stamped]):
                try:
                    data = orjson.loads(message.data)
                except orjson.JSONDecodeError:
                    continue
                if not isinstance(data, dict):
                    continue
                if message.topic == PLAN_TOPIC and isinstance(data.get("plan_id"), int) and isinstance(data.get("plan"), dict):
                    plans[data["plan_id"]] = data["plan"]
                elif message.topic == STATE_TOPIC:
                    states.append((message.log_time_ns, data))
                else:
                    vehicle = stamped.get(message.topic, "auv")
                    if message.publish_time_ns != message.log_time_ns:
                        newest[vehicle] = max(newest.get(vehicle, 0.0), message.publish_time_ns / 1e9)
                    if message.topic == local_topic and data.get("_compid") == 1:
                        local.append((message.log_time_ns, (float(data["x"]), float(data["y"]), float(data["z"]))))
        if not plans:
            raise ResumeError(source, PLAN_TOPIC, "the log holds no plan: not a CoralGuide run log, or cut before its plan")
        if not states:
            raise ResumeError(source, STATE_TOPIC, "the log holds no mission state: the executor never started; run the plan afresh")
        states.sort(key=lambda s: s[0])
        local.sort(key=lambda s: s[0])
        last = states[-1][1]
        if last.get("state") == "done":
            raise ResumeError(source, STATE_TOPIC, "the mission in this log completed: there is nothing to resume")
        plan_id = max(plans)
        if last.get("plan_id") in plans:
            plan_id = int(last["plan_id"])
        plan = parse_plan(plans[plan_id], f"{source} {PLAN_TOPIC} plan_id {plan_id}")
        coralguide = _metadata(metadata.get("coralguide", {}))
        endpoints = {v: coralguide[v] for v in ("asv", "auv", "radio") if isinstance(coralguide.get(v), str)}
        gcs = coralguide.get("gcs_system_id")
        return cls(
            source=source, plan=plan, plan_id=plan_id, plan_time_s=float(last.get("plan_time_s") or 0.0),
            state=str(last.get("state", "")), reason=str(last.get("reason", "")), endpoints=endpoints,
            gcs_system_id=int(gcs) if isinstance(gcs, (int, float, str)) and str(gcs).isdigit() else None,
            rov_frame=_rov_frame(states, local), vehicle_time_s=newest,
            estimates={v: _estimate(last, v) for v in VEHICLES}, log_end_unix_s=states[-1][0] / 1e9,
        )


def _metadata(record: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in record.items():
        try:
            out[key] = orjson.loads(value)
        except (orjson.JSONDecodeError, TypeError):
            out[key] = value
    return out


def _estimate(snapshot: dict[str, Any], vehicle: str) -> np.ndarray | None:
    try:
        position = snapshot["vehicles"][vehicle]["estimate"]["position_ned"]
        return np.array([float(x) for x in position])
    except (KeyError, TypeError, ValueError):
        return None


def _rov_frame(states: list[tuple[int, dict[str, Any]]], local: list[tuple[int, tuple[float, float, float]]]) -> FrameMap | None:
    """The ROV's plan-minus-EKF offset: each snapshot's autopilot position against the newest
    LOCAL_POSITION_NED logged before it, the median over the last snapshots that have both."""
    if not local:
        return None
    times = np.array([t for t, _ in local])
    offsets = []
    for log_ns, snapshot in reversed(states):
        try:
            plan_p = np.array([float(x) for x in snapshot["vehicles"]["auv"]["autopilot"]["position_ned"]])
        except (KeyError, TypeError, ValueError):
            continue
        i = int(np.searchsorted(times, log_ns, side="right")) - 1
        if i < 0 or not np.all(np.isfinite(plan_p)):
            continue
        offsets.append(plan_p - np.array(local[i][1]))
        if len(offsets) >= _REGISTRATION_SNAPSHOTS:
            break
    if not offsets:
        return None
    offset = np.median(np.array(offsets), axis=0)
    return FrameMap((float(offset[0]), float(offset[1]), float(offset[2])), "log")


def reattach(point: ResumePoint, *, timeout_s: float = 30.0, say: Callable[[str], None] = print,
             sleep: Callable[[float], None] = time.sleep) -> Callable[[Any], PlanData]:
    """The ``prepare`` of ``mission.flight.fly`` for ``point``: reattach and replan (module docstring)."""

    def prepare(session) -> PlanData:
        adapters = session.adapters
        for vehicle, adapter in adapters.items():
            if adapter.wait_heartbeat(timeout_s) is None:
                raise ResumeError(point.source, vehicle, f"no HEARTBEAT on {adapter.link.spec.text} within {timeout_s:g} s: is it on and reachable?")
            adapter.streams.request()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not all(a.link.clock.last_vehicle_s is not None for a in adapters.values()):
            sleep(0.05)
        rov = adapters["auv"]
        now = {v: a.link.clock.last_vehicle_s for v, a in adapters.items()}
        logged = point.vehicle_time_s
        if "auv" in logged and now["auv"] is not None and now["auv"] < logged["auv"] - 1.0:
            raise ResumeError(point.source, "auv", f"the ROV rebooted since the log ended (its clock is at {now['auv']:.0f} s, the log "
                              f"saw {logged['auv']:.0f} s): its dead-reckoned frame is gone; run a plan afresh with --auv-registration")
        if "asv" in logged and now["asv"] is not None and now["asv"] < logged["asv"] - 1.0:
            say("the boat rebooted since the log ended; its GPS places it again")
        if point.rov_frame is None:
            raise ResumeError(point.source, "/mavlink/auv/rx/LOCAL_POSITION_NED", "the log has no ROV position to re-register it by")
        rov.set_frame_map(point.rov_frame)
        say(f"ROV re-registered from the log: plan = EKF + ({', '.join(f'{x:.2f}' for x in point.rov_frame.offset_ned)}) m")
        while time.monotonic() < deadline and not all(a.state().position_plan_ned is not None for a in adapters.values()):
            sleep(0.05)
        states = {v: a.state() for v, a in adapters.items()}
        missing = [v for v, s in states.items() if s.position_plan_ned is None]
        if missing:
            raise ResumeError(point.source, ", ".join(missing), f"no position within {timeout_s:g} s: cannot replan from where it is")
        starts = {v: np.asarray(s.position_plan_ned, dtype=float) for v, s in states.items()}
        yaws = {v: yaw_or(states[v].yaw_rad, 0.0) for v in states}
        plan_id = point.plan_id + 1
        resumed = replan(point.plan, starts, yaws, plan_id=plan_id)
        far = {v: float(np.linalg.norm(starts[v][:2] - point.plan.position[v][-1][:2])) for v in starts}
        say(f"replanned from where they are ({', '.join(f'{v} {d:.1f} m from its goal' for v, d in far.items())}): "
            f"{resumed.t_s[-1]:.1f} s to go (the log stopped {point.state} at plan {point.plan_id} t = {point.plan_time_s:.1f} s)")
        return resumed

    return prepare


def describe(point: ResumePoint) -> str:
    """One line: what the log left, for the operator."""
    where = ", ".join(f"{v} at ({', '.join(f'{x:.1f}' for x in p)})" for v, p in point.estimates.items() if p is not None)
    age = max(0.0, time.time() - point.log_end_unix_s)
    return (f"resuming {point.source}: it ended {point.state or 'mid-mission'}"
            + (f" ({point.reason})" if point.reason else "") + f" at plan {point.plan_id} t = {point.plan_time_s:.1f} s, "
            + (f"{where}, " if where else "") + f"{age:.0f} s ago")


