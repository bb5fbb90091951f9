"""Synthetic, deterministic console inputs: a small plan, snapshots and events as the run
log's dicts (docs/formats.md, "Mission state" and "Mission events"), for the console's unit and snapshot tests.

The plan is written out by hand (no planner, no solver): two vehicles along gentle arcs
past a box, a cylinder and a sphere in a 20 x 20 x 10 m area, a 9 m tether. Snapshots put
the vehicles a little off their plan, the tether as a sagging curve between them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from coralguide.planfile import FORMAT, VERSION, PlanData, parse_plan

T0_LOG_S = 1_765_780_000.0
BOOT_S = 120.0


def plan_dict(duration_s: float = 40.0, samples: int = 81) -> dict[str, Any]:
    t = np.linspace(0.0, duration_s, samples)
    u = t / duration_s
    asv = np.stack([2.0 + 14.0 * u, 3.0 + 4.0 * np.sin(math.pi * u), np.zeros_like(u)], axis=1)
    auv = np.stack([1.5 + 13.0 * u, 4.0 + 3.0 * np.sin(math.pi * u), 2.0 + 3.0 * np.sin(math.pi * u)], axis=1)

    def vel(p: np.ndarray) -> list[list[float]]:
        return np.gradient(p, t, axis=0).round(4).tolist()

    def yaw(p: np.ndarray) -> list[float]:
        d = np.gradient(p, t, axis=0)
        return np.arctan2(d[:, 1], d[:, 0]).round(4).tolist()

    waypoints = [{"t": float(t[i]), "asv": asv[i].round(3).tolist(), "auv": auv[i].round(3).tolist()} for i in range(0, samples, 10)]
    return {
        "format": FORMAT, "version": VERSION, "frame": "local_ned", "scenario": "sample", "first_vehicle": "asv",
        "origin": {"lat_deg": 43.0, "lon_deg": 5.0, "alt_m": 0.0},
        "bounds": {"north": [0.0, 20.0], "east": [0.0, 20.0], "down": [0.0, 10.0]},
        "seabed": {"depth_m": 10.0},
        "obstacles": [
            {"type": "box", "min": [8.0, 10.0, 6.0], "max": [11.0, 13.0, 10.0]},
            {"type": "cylinder", "center": [14.0, 14.0], "radius": 1.2, "down": [-1.0, 10.0]},
            {"type": "sphere", "center": [5.0, 12.0, 7.0], "radius": 1.5},
        ],
        "tether": {"length_m": 9.0, "asv_attach": [0, 0, 0], "auv_attach": [0, 0, 0], "lumped_points": 12},
        "limits": {v: {"max_speed": 1.0, "max_accel": 0.5, "clearance": 0.3, "radius": 0.3} for v in ("asv", "auv")},
        "t": t.round(4).tolist(),
        "vehicles": {"asv": {"position": asv.round(4).tolist(), "velocity": vel(asv), "yaw": yaw(asv)},
                     "auv": {"position": auv.round(4).tolist(), "velocity": vel(auv), "yaw": yaw(auv)}},
        "waypoints": waypoints,
        "metrics": {},
    }


def sample_plan() -> PlanData:
    return parse_plan(plan_dict(), "sample.json")


def _vehicle(plan: PlanData, v: str, plan_t: float, *, offset: tuple[float, float, float], link_age_s: float = 0.3,
             connected: bool = True, mode: str = "GUIDED", armed: bool = True) -> dict[str, Any]:
    i = int(np.searchsorted(plan.t_s, plan_t).clip(0, len(plan.t_s) - 1))
    p, vel = plan.position[v][i], plan.velocity[v][i]
    est = (p + np.asarray(offset)).round(3).tolist()
    return {
        "estimate": {"position_ned": est, "velocity_ned": (vel * 1.02).round(3).tolist(), "yaw_rad": 0.2, "position_std_m": [0.1, 0.1, 0.05]},
        "autopilot": {"position_ned": est, "velocity_ned": vel.round(3).tolist(), "yaw_rad": 0.2},
        "setpoint": {"position_ned": p.round(3).tolist(), "velocity_ned": vel.round(3).tolist(), "yaw_rad": 0.2},
        "plan": {"position_ned": p.round(3).tolist(), "velocity_ned": vel.round(3).tolist()},
        "deviation_ned_m": list(offset), "progress_s": round(plan_t - 0.1, 2),
        "link": {"connected": connected, "heartbeat_age_s": link_age_s, "loss_pct": 0.0 if v == "asv" else 1.5, "rtt_ms": 4.0,
                 "rx_bytes": 120000, "tx_bytes": 40000},
        "mode": mode, "armed": armed, "battery_pct": 87.0 if v == "asv" else 64.0, "battery_v": 16.1 if v == "asv" else 15.2,
        "gps_fix": 3 if v == "asv" else None, "dvl_lock": None if v == "asv" else True,
        "depth_m": round(float(p[2] + offset[2]), 3) if v == "auv" else 0.0, "ekf_ok": True,
    }


def tether(asv: list[float], auv: list[float], length_m: float = 9.0, points: int = 12) -> dict[str, Any]:
    a, b = np.asarray(asv), np.asarray(auv)
    s = np.linspace(0.0, 1.0, points)
    distance = float(np.linalg.norm(b - a))
    sag = 0.5 * max(0.0, length_m - distance)
    curve = a[None, :] + s[:, None] * (b - a)[None, :]
    curve[:, 2] += sag * 4 * s * (1 - s)
    ratio = distance / length_m
    level = "over" if ratio > 1 else "limit" if ratio >= 0.99 else "near" if ratio >= 0.96 else "ok"
    return {"distance_m": round(distance, 3), "length_m": length_m, "ratio": round(ratio, 4), "slack_m": round(length_m - distance, 3),
            "clearance_m": 0.8, "points_ned": curve.round(3).tolist(), "level": level}


def snapshot(plan: PlanData, plan_t: float, *, state: str = "running", reason: str = "plan 0 from t = 0.0 s",
             asv_offset=(0.1, -0.2, 0.0), auv_offset=(-0.3, 0.2, 0.1), **vehicle_kwargs) -> dict[str, Any]:
    asv = _vehicle(plan, "asv", plan_t, offset=asv_offset, **vehicle_kwargs.get("asv", {}))
    auv = _vehicle(plan, "auv", plan_t, offset=auv_offset, **vehicle_kwargs.get("auv", {}))
    wp = int(np.searchsorted(plan.waypoint_t_s, plan_t))
    return {
        "log_time_s": T0_LOG_S + 10.0 + plan_t, "vehicle_time_s": BOOT_S + 10.0 + plan_t, "plan_id": 0,
        "plan_time_s": plan_t, "plan_duration_s": float(plan.t_s[-1]), "clock_rate": 1.0, "state": state, "reason": reason,
        "waypoint_index": wp, "waypoint_count": len(plan.waypoint_t_s), "skew_s": 0.18, "replans": 0,
        "vehicles": {"asv": asv, "auv": auv},
        "tether": tether(asv["estimate"]["position_ned"], auv["estimate"]["position_ned"]),
    }


def event(t_s: float, kind: str, text: str, level: str = "info", vehicle: str | None = None, **data) -> dict[str, Any]:
    return {"log_time_s": T0_LOG_S + t_s, "vehicle_time_s": BOOT_S + t_s, "kind": kind, "level": level, "vehicle": vehicle,
            "text": text, "data": data}


PREFLIGHT = [
    ("link", "asv", True, True, "heard, system 1"), ("link", "auv", True, True, "heard, system 2"),
    ("distinct_ids", None, True, True, "systems 1 and 2"), ("firmware", "asv", True, True, "ArduRover, MAV_TYPE 11"),
    ("firmware", "auv", True, True, "ArduSub, MAV_TYPE 12"), ("rov_origin", "auv", True, True, "EKF origin set by CoralGuide"),
    ("estimator", "auv", True, True, "EKF has a position"), ("estimator", "asv", True, True, "EKF has a position"),
    ("gps_fix", "asv", True, True, "GPS fix type 3, 12 satellites"), ("battery", "asv", True, True, "87 % 16.1 V (need 30 %)"),
    ("battery", "auv", True, True, "64 % 15.2 V (need 30 %)"), ("param FS_GCS_ENABLE", "auv", False, False, "0: suggest 1 (hold on GCS loss)"),
    ("plan_check", None, True, True, "sample.json: clean (81 samples, 40.0 s)"), ("start_position", "asv", True, True, "0.21 m from its plan start"),
    ("start_position", "auv", True, True, "0.34 m from its plan start"),
]


def preflight_events(t0_s: float = 0.0, count: int | None = None) -> list[dict[str, Any]]:
    out = [event(t0_s, "state", "preflight: checking both vehicles", state="preflight", reason="checking both vehicles")]
    for k, (item, vehicle, passed, blocking, reason) in enumerate(PREFLIGHT[:count]):
        mark = "PASS" if passed else ("FAIL" if blocking else "WARN")
        out.append(event(t0_s + 0.2 * (k + 1), "preflight", f"[{mark}] {item} {reason}", "info" if passed else "warning", vehicle,
                         item=item, passed=passed, blocking=blocking, reason=reason))
    return out


def mission_events() -> list[dict[str, Any]]:
    """A mission to the middle of its run: preflight, arming, approach, running, a STATUSTEXT, a sync warning."""
    out = preflight_events()
    q_arm = "Preflight passed (1 warning). Arm both vehicles for sample.json?"
    q_start = "Both vehicles armed and holding. Fly them to the plan's start and run the plan?"
    out += [
        event(3.2, "state", "ready: preflight passed", state="ready", reason="preflight passed"),
        event(3.3, "command", f"waiting for the operator: {q_arm}", gate="arm", question=q_arm),
        event(5.0, "command", "operator confirmed: arm", gate="arm", answer=True),
        event(5.1, "state", "arming: GUIDED and arming both vehicles", state="arming", reason="GUIDED and arming both vehicles"),
        event(5.4, "arming", "GUIDED: accepted", vehicle="asv"), event(5.6, "arming", "GUIDED: accepted", vehicle="auv"),
        event(6.0, "arming", "arm: accepted", vehicle="auv"), event(6.3, "arming", "arm: accepted", vehicle="asv"),
        event(6.4, "statustext", "Arming motors", "info", "auv", severity=6),
        event(6.5, "command", f"waiting for the operator: {q_start}", gate="start", question=q_start),
        event(8.0, "command", "operator confirmed: start", gate="start", answer=True),
        event(8.1, "state", "approach: to the plan: asv 0.2 m, auv 0.3 m", state="approach", reason="to the plan: asv 0.2 m, auv 0.3 m"),
        event(10.0, "state", "running: plan 0 from t = 0.0 s", state="running", reason="plan 0 from t = 0.0 s"),
        event(14.0, "sync", "asv 0.6 s ahead: plan clock x0.85", "info"),
        event(18.5, "statustext", "EKF3 IMU0 is using GPS", "info", "asv", severity=6),
        event(21.0, "tether", "tether near its length (96%): the leader waits", "warning"),
    ]
    return out


class DisplayOnlyControl:
    """Stands in for ``LiveControl`` where a test only looks at the screen (snapshots): it
    says which gate is open and whether the mission started; it commands nothing."""

    live = True

    def __init__(self, *, started: bool = True, finished: bool = False, pending_gate: str | None = None, question: str = "") -> None:
        from types import SimpleNamespace

        from mission.tui.model import Prompt

        self.started = started
        self.finished = finished
        self.pending_gate = pending_gate
        self.gate = SimpleNamespace(pending=Prompt(pending_gate, question) if pending_gate else None)  # shown, never answered


def console_model(plan: PlanData, *, until_s: float = 21.0, events: list[dict[str, Any]] | None = None, **snapshot_kwargs):
    """A model fed a mission up to ``until_s`` of plan time (one snapshot a second)."""
    from mission.tui.model import ConsoleModel

    model = ConsoleModel(plan, quiet_alarm_s=None)
    for e in mission_events() if events is None else events:
        model.add_event(e)
    for t in range(0, int(until_s) + 1):
        model.add_snapshot(snapshot(plan, float(t), **snapshot_kwargs))
    return model


# ---------------------------------------------------------------------- issue 19: contacts, registration, the hold at the goals

REGISTRATION_QUESTION = ("The ROV's two positions disagree by 1.8 m (its EKF N 2.1 E 3.0, the boat's fix N 0.4 E 2.4). "
                         "Arm on the registration at the start?")


def contact_event(t_s: float, report: str, vehicle: str = "auv") -> dict[str, Any]:
    """A contact or tether snag the vehicle reported after arming, as the executor publishes it."""
    return event(t_s, "contact", f"contact after arming: {report}", "error", vehicle, report=report)


def registration_event(t_s: float, how: str = "start", sigma_m: float | None = 0.3, *, level: str = "info",
                       shift_m: float = 0.0) -> dict[str, Any]:
    sigma = "sigma unknown" if sigma_m is None else f"1-sigma {sigma_m:.2f} m"
    return event(t_s, "registration", f"ROV registered ({how}, {sigma})", level, "auv", how=how, sigma_m=sigma_m,
                 offset_ned=[0.2, -0.1, 0.0], shift_m=shift_m)


def done_holding_events() -> list[dict[str, Any]]:
    """The sample mission flown to its end; the executor keeps both at their goals."""
    reason = "mission complete; both holding at their goals until released"
    return mission_events() + [registration_event(5.2), event(52.0, "state", f"done: {reason}", state="done", reason=reason)]


class FakeExecutor:
    """Stands in for ``MissionExecutor`` under a ``LiveControl`` where a test drives the
    console's keys: ``run`` blocks (bounded) until ``release`` or ``stop``, as the executor
    holding both at their goals does; every command is recorded in ``calls``."""

    def __init__(self, *, max_run_s: float = 60.0) -> None:
        import threading

        self.calls: list[str] = []
        self.result = None
        self._ended = threading.Event()
        self.max_run_s = max_run_s

    def run(self):
        self.calls.append("run")
        self._ended.wait(self.max_run_s)
        return None

    def release(self) -> None:
        self.calls.append("release")
        self._ended.set()

    def stop(self) -> None:
        self.calls.append("stop")
        self._ended.set()

    def __getattr__(self, name: str):
        if name in ("pause", "resume", "hold", "abort", "return_to_start", "interrupt"):
            return lambda: self.calls.append(name)
        raise AttributeError(name)
