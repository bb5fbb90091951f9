"""Synthetic runs written through the public recorder API, with a known flight model.

A plan comes from CoralGuide's own planner; the "flown" trajectories are a closed-form
model around it, so the tests can compute the expected analysis numbers on their own:

- the mission clock runs ``speedup`` times faster than the wall clock (a simulator
  sped up), the plan clock at rate 1 on the mission clock after ``lead_s`` of approach;
- the ASV (ground truth) is the plan plus ``asv_cross_m`` to the right of its planned
  direction and a heave of ``asv_heave_m`` (sine, period ``heave_period_s``);
- the AUV (ground truth) is the plan ``auv_lag_s`` plan-seconds late;
- the executor's estimate is the truth plus a constant error per vehicle;
- with ``replan_at_s``, plan 1 (the rest of plan 0, moved ``replan_shift_ned``) takes
  over at that plan time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.planfile import PlanData, parse_plan, to_json_safe
from coralguide.tether import catenary_points

SYSID = {"auv": 1, "asv": 2}
LOG0_NS = 1_765_780_000 * 10**9
MISSION0_S = 100.0


@lru_cache(maxsize=4)
def planned(scenario: str = "bop", first: str | None = None) -> dict[str, Any]:
    """A CoralGuide plan dict (JSON-safe) for a built-in scenario."""
    from coralguide.planner import PlannerOptions, plan
    from coralguide.scenario import load_scenario

    return to_json_safe(plan(load_scenario(scenario), PlannerOptions(first_vehicle=first), stopwatch=time.perf_counter).plan)


def shifted_rest(plan: dict[str, Any], from_s: float, shift_ned: tuple[float, float, float]) -> dict[str, Any]:
    """Plan 1 of a replan: plan's samples from ``from_s`` on, re-timed to start at 0 and moved."""
    t = np.asarray(plan["t"], float)
    k = int(np.searchsorted(t, from_s))
    out = dict(plan)
    out["t"] = (t[k:] - t[k]).tolist()
    shift = np.asarray(shift_ned, float)
    out["vehicles"] = {
        v: {"position": (np.asarray(e["position"])[k:] + shift).tolist(), "velocity": np.asarray(e["velocity"])[k:].tolist(),
            "yaw": np.asarray(e["yaw"])[k:].tolist()}
        for v, e in plan["vehicles"].items()
    }  # fmt: skip
    wps = [w for w in plan["waypoints"] if w["t"] >= t[k]]
    out["waypoints"] = [{"t": w["t"] - t[k], "asv": (np.asarray(w["asv"]) + shift).tolist(), "auv": (np.asarray(w["auv"]) + shift).tolist()} for w in wps]
    return out


def interp_rows(t: np.ndarray, tp: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, tp, rows[:, a]) for a in range(rows.shape[1])])


@dataclass
class FlightModel:
    plan: dict[str, Any] = field(default_factory=planned)
    speedup: float = 2.0
    lead_s: float = 2.0
    tail_s: float = 2.0
    asv_cross_m: float = 0.3
    asv_heave_m: float = 0.05
    heave_period_s: float = 7.0
    auv_lag_s: float = 0.5
    estimate_error: dict[str, tuple[float, float, float]] = field(default_factory=lambda: {"asv": (0.0, 0.0, 0.0), "auv": (0.02, -0.03, 0.01)})
    state_rate_hz: float = 10.0
    truth_rate_hz: float = 20.0
    replan_at_s: float | None = None
    replan_shift_ned: tuple[float, float, float] = (0.5, 0.0, 0.0)

    def __post_init__(self) -> None:
        self.plans: dict[int, dict[str, Any]] = {0: self.plan}
        if self.replan_at_s is not None:
            self.plans[1] = shifted_rest(self.plan, self.replan_at_s, self.replan_shift_ned)
        self.data: dict[int, PlanData] = {k: parse_plan(p) for k, p in self.plans.items()}
        self.run0_s = MISSION0_S + self.lead_s  # mission time at which plan 0's clock starts
        first = self.data[0]
        if self.replan_at_s is not None:
            self.replan_mission_s = self.run0_s + float(first.t_s[int(np.searchsorted(first.t_s, self.replan_at_s))])
            self.run_end_s = self.replan_mission_s + float(self.data[1].t_s[-1])
        else:
            self.replan_mission_s = math.inf
            self.run_end_s = self.run0_s + float(first.t_s[-1])
        self.end_s = self.run_end_s + self.tail_s

    # -- clocks ---------------------------------------------------------------------
    def log_ns(self, mission_s: np.ndarray | float) -> np.ndarray:
        return LOG0_NS + np.round((np.asarray(mission_s) - MISSION0_S) / self.speedup * 1e9).astype(np.int64)

    def plan_clock(self, mission_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(plan_id, plan_time_s) in force at each mission time (clamped to the plan)."""
        m = np.asarray(mission_s, float)
        pid = np.where(m >= self.replan_mission_s, 1, 0)
        tau = np.where(pid == 1, m - self.replan_mission_s, m - self.run0_s)
        dur = np.array([self.data[int(k)].t_s[-1] for k in pid]) if pid.size else np.zeros(0)
        return pid, np.clip(tau, 0.0, dur)

    def states(self, mission_s: np.ndarray) -> list[str]:
        return ["approach" if m < self.run0_s else "done" if m > self.run_end_s + 1e-9 else "running" for m in np.asarray(mission_s)]

    # -- positions ------------------------------------------------------------------
    def plan_position(self, vehicle: str, pid: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.empty((len(tau), 3))
        for k, d in self.data.items():
            sel = pid == k
            out[sel] = interp_rows(tau[sel], d.t_s, d.position[vehicle])
        return out

    def plan_velocity(self, vehicle: str, pid: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.empty((len(tau), 3))
        for k, d in self.data.items():
            sel = pid == k
            out[sel] = interp_rows(tau[sel], d.t_s, d.velocity[vehicle])
        return out

    def asv_offset(self, pid: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Cross-track offset to the right of the planned direction (held where it stops), plus heave."""
        vel = self.plan_velocity("asv", pid, tau)
        speed = np.hypot(vel[:, 0], vel[:, 1])
        right = np.zeros((len(tau), 2))
        for k, d in self.data.items():
            sel = pid == k
            # Where the plan stands still: the direction of its nearest moving sample before
            # (or, before it first moves, after); a function of the plan time alone.
            pv = d.velocity["asv"]
            ps = np.hypot(pv[:, 0], pv[:, 1])
            normals = np.where(ps[:, None] > 1e-3, np.column_stack([-pv[:, 1], pv[:, 0]]) / np.maximum(ps, 1e-12)[:, None], np.nan)
            moving = np.flatnonzero(ps > 1e-3)
            filled = normals.copy()
            filled[: moving[0]] = normals[moving[0]]
            for i in range(moving[0] + 1, len(filled)):
                if not np.isfinite(filled[i, 0]):
                    filled[i] = filled[i - 1]
            idx = np.clip(np.searchsorted(d.t_s, tau[sel], side="right") - 1, 0, len(filled) - 1)
            right[sel] = filled[idx]
        live = speed > 1e-3
        right[live] = np.column_stack([-vel[live, 1], vel[live, 0]]) / speed[live, None]
        heave = self.asv_heave_m * np.sin(2 * math.pi * tau / self.heave_period_s)
        return np.column_stack([self.asv_cross_m * right, heave])

    def truth(self, vehicle: str, mission_s: np.ndarray) -> np.ndarray:
        pid, tau = self.plan_clock(mission_s)
        if vehicle == "asv":
            return self.plan_position("asv", pid, tau) + self.asv_offset(pid, tau)
        return self.plan_position("auv", pid, np.maximum(tau - self.auv_lag_s, 0.0))

    def truth_velocity(self, vehicle: str, mission_s: np.ndarray, h: float = 1e-3) -> np.ndarray:
        return (self.truth(vehicle, mission_s + h) - self.truth(vehicle, mission_s - h)) / (2 * h)

    def estimate(self, vehicle: str, mission_s: np.ndarray) -> np.ndarray:
        return self.truth(vehicle, mission_s) + np.asarray(self.estimate_error[vehicle])

    # -- sample times ---------------------------------------------------------------
    def state_times(self) -> np.ndarray:
        return MISSION0_S + np.arange(0.0, self.end_s - MISSION0_S, 1.0 / self.state_rate_hz)

    def truth_times(self) -> np.ndarray:
        return MISSION0_S + 0.013 + np.arange(0.0, self.end_s - MISSION0_S, 1.0 / self.truth_rate_hz)


def _pack(msg: Any, vehicle: str, seq: list[int]) -> tuple[bytes, Any]:
    mav = mavlink2.MAVLink(None, srcSystem=SYSID[vehicle], srcComponent=1)
    mav.seq = seq[0] % 256
    seq[0] += 1
    raw = bytes(msg.pack(mav))
    return raw, msg


def sim_state(model: FlightModel, vehicle: str, mission_s: float) -> Any:
    origin = model.plan["origin"]
    n, e, d = model.truth(vehicle, np.array([mission_s]))[0]
    vn, ve, vd = model.truth_velocity(vehicle, np.array([mission_s]))[0]
    lat, lon, alt = pymap3d.ned2geodetic(n, e, d, origin["lat_deg"], origin["lon_deg"], origin["alt_m"])
    yaw = math.atan2(ve, vn) if math.hypot(vn, ve) > 1e-3 else 0.0
    return mavlink2.MAVLink_sim_state_message(
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, float(lat), float(lon), float(alt), 0.0, 0.0,
        vn, ve, vd, int(round(lat * 1e7)), int(round(lon * 1e7)))  # fmt: skip


def global_position(model: FlightModel, vehicle: str, mission_s: float) -> Any:
    origin = model.plan["origin"]
    n, e, d = model.estimate(vehicle, np.array([mission_s]))[0]
    vn, ve, vd = model.truth_velocity(vehicle, np.array([mission_s]))[0]
    lat, lon, alt = pymap3d.ned2geodetic(n, e, d, origin["lat_deg"], origin["lon_deg"], origin["alt_m"])
    cm_s = [int(np.clip(round(100 * x), -32767, 32767)) for x in (vn, ve, vd)]
    return mavlink2.MAVLink_global_position_int_message(int(mission_s * 1000), int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                        int(round(alt * 1000)), int(round(-d * 1000)), *cm_s, 65535)  # fmt: skip


def snapshot(model: FlightModel, mission_s: float, replans: int) -> dict[str, Any]:
    m = np.array([mission_s])
    pid, tau = model.plan_clock(m)
    plan = model.data[int(pid[0])]
    vehicles = {}
    est = {}
    for v in ("asv", "auv"):
        p = model.estimate(v, m)[0]
        est[v] = p
        planned_p = model.plan_position(v, pid, tau)[0]
        vehicles[v] = {
            "estimate": {"position_ned": p.tolist(), "velocity_ned": model.truth_velocity(v, m)[0].tolist(), "yaw_rad": 0.1, "position_std_m": [0.05, 0.05, 0.02]},
            "autopilot": {"position_ned": p.tolist(), "velocity_ned": [0.0, 0.0, 0.0], "yaw_rad": 0.1},
            "setpoint": None,
            "plan": {"position_ned": planned_p.tolist(), "velocity_ned": model.plan_velocity(v, pid, tau)[0].tolist()},
            "deviation_ned_m": (p - planned_p).tolist(), "progress_s": None,
            "link": {"connected": True, "heartbeat_age_s": 0.3, "loss_pct": 0.0, "rtt_ms": 4.0, "rx_bytes": 1, "tx_bytes": 1},
            "mode": "GUIDED", "armed": True, "battery_pct": 95.0, "battery_v": 16.1,
            "gps_fix": 3 if v == "asv" else None, "dvl_lock": True if v == "auv" else None, "depth_m": float(p[2]), "ekf_ok": True,
        }  # fmt: skip
    a, b = est["asv"] + plan.asv_attach_ned, est["auv"] + plan.auv_attach_ned
    dist = float(np.linalg.norm(a - b))
    points = catenary_points(a, b, plan.tether_length_m, 8)
    return {
        "log_time_s": float(model.log_ns(mission_s)) / 1e9, "vehicle_time_s": float(mission_s),
        "plan_id": int(pid[0]), "plan_time_s": float(tau[0]), "plan_duration_s": float(plan.t_s[-1]), "clock_rate": 1.0,
        "state": model.states(m)[0], "reason": "", "waypoint_index": 0, "waypoint_count": len(plan.waypoint_t_s),
        "skew_s": None, "replans": replans, "vehicles": vehicles,
        "tether": {"distance_m": dist, "length_m": plan.tether_length_m, "ratio": dist / plan.tether_length_m,
                   "slack_m": plan.tether_length_m - dist, "clearance_m": None, "points_ned": points.tolist()},
        "future_key": {"tolerated": True},
    }  # fmt: skip


def write_run(path: Path, model: FlightModel, *, recorder_kwargs: dict[str, Any] | None = None, other_telemetry: bool = True) -> dict[str, int]:
    """Write the model's run through ``RunRecorder``; returns counts of what was written."""
    from logs.recorder import RunRecorder

    items: list[tuple[int, int, str, Any]] = []  # (log_ns, order, kind, payload)
    items.append((int(model.log_ns(MISSION0_S)) - 1, 0, "plan", 0))
    if model.replan_at_s is not None:
        items.append((int(model.log_ns(model.replan_mission_s)) - 1, 0, "plan", 1))
        items.append((int(model.log_ns(model.replan_mission_s)) - 1, 1, "event",
                      {"kind": "replan", "level": "warning", "vehicle": None, "text": "replanned from the current positions", "data": {"plan_id": 1}}))  # fmt: skip
    for m in model.state_times():
        items.append((int(model.log_ns(m)), 2, "state", float(m)))
    seqs = {v: [0] for v in SYSID}
    counts = {"mavlink": 0, "state": 0}
    for v in SYSID:
        for m in model.truth_times():
            items.append((int(model.log_ns(m)), 3, "rx", (v, _pack(sim_state(model, v, float(m)), v, seqs[v]))))
        if other_telemetry:
            for m in MISSION0_S + np.arange(0.0, model.end_s - MISSION0_S, 0.2):
                items.append((int(model.log_ns(m)) + 7, 3, "rx", (v, _pack(global_position(model, v, float(m)), v, seqs[v]))))
            for m in MISSION0_S + np.arange(0.0, model.end_s - MISSION0_S, 1.0):
                hb = mavlink2.MAVLink_heartbeat_message(12 if v == "auv" else 11, 3, 0x81, 4, 4, 3)
                items.append((int(model.log_ns(m)) + 11, 3, "rx", (v, _pack(hb, v, seqs[v]))))
                target = mavlink2.MAVLink_set_position_target_local_ned_message(int(m * 1000), SYSID[v], 1, 1, 0x0DC0, 1.0, 2.0, 3.0, 0.1, 0.0, 0.0, 0, 0, 0, 0, 0)
                gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
                items.append((int(model.log_ns(m)) + 13, 3, "tx", (v, (bytes(target.pack(gcs)), None))))
    items.sort(key=lambda item: (item[0], item[1]))
    replans = 0
    with RunRecorder.open(path, {"scenario": model.plan.get("scenario", ""), "plan_source": "synthetic",
                                 "vehicles": {v: {"system_id": s} for v, s in SYSID.items()}}, **(recorder_kwargs or {})) as rec:  # fmt: skip
        rec.write_parameters("auv", {"FS_PILOT_TIMEOUT": 3.0, "MAV_SYSID": 1})
        for log_ns, _order, kind, payload in items:
            if kind == "plan":
                replans = payload
                rec.write_plan(model.plans[payload], log_ns, plan_id=payload)
            elif kind == "event":
                rec.write_event({"log_time_s": log_ns / 1e9, "vehicle_time_s": None, **payload}, log_ns)
            elif kind == "state":
                rec.write_state(snapshot(model, payload, replans), log_ns)
                counts["state"] += 1
            else:
                v, (raw, msg) = payload
                rec.write_mavlink(v, kind, raw, log_ns, msg=msg)
                counts["mavlink"] += 1
    return counts


def write_tlog(path: Path, model: FlightModel, *, sysids: dict[str, int] | None = None) -> None:
    """The model's SIM_STATE and GLOBAL_POSITION_INT as a .tlog (8-byte big-endian UNIX µs, then the frame),
    with a ground station's heartbeats (system 255) among them."""
    ids = sysids or SYSID
    records: list[tuple[int, bytes]] = []
    for v in ids:
        mav = mavlink2.MAVLink(None, srcSystem=ids[v], srcComponent=1)
        for m in model.truth_times():
            records.append((int(model.log_ns(m)), bytes(sim_state(model, v, float(m)).pack(mav))))
        for m in MISSION0_S + np.arange(0.0, model.end_s - MISSION0_S, 0.2):
            records.append((int(model.log_ns(m)) + 7, bytes(global_position(model, v, float(m)).pack(mav))))
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    for m in MISSION0_S + np.arange(0.0, model.end_s - MISSION0_S, 1.0):
        records.append((int(model.log_ns(m)) + 3, bytes(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(gcs))))
    records.sort(key=lambda r: r[0])
    with open(path, "wb") as f:
        for log_ns, frame in records:
            f.write(int(log_ns // 1000).to_bytes(8, "big") + frame)
