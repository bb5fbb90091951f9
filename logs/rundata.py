"""What the analysis needs from a run, as arrays: plans, the executor's state stream,
ground truth and autopilot positions per vehicle, events.

:func:`load_mcap` reads a run log topic by topic (:class:`logs.reader.LogReader`):
``/plan``, ``/mission/state``, ``/mission/events`` and the decoded ``SIM_STATE`` and
``GLOBAL_POSITION_INT`` from each vehicle, and none of the rest. All positions are
plan-frame NED metres; geodetic positions are mapped with pymap3d from plan 0's origin.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d

from coralguide.planfile import PlanData, parse_plan
from logs.reader import LogFileError, LogReader
from logs.topics import EVENTS_TOPIC, PLAN_TOPIC, STATE_TOPIC, VEHICLES, decoded_topic


@dataclass
class Track:
    """One vehicle's positions over time: ``log_ns`` (N,) sorted wall-clock UNIX ns,
    ``position_ned`` (N, 3) metres, ``velocity_ned`` (N, 3) m/s or None."""

    log_ns: np.ndarray
    position_ned: np.ndarray
    velocity_ned: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.log_ns)


@dataclass
class StateSeries:
    """The executor's ``/mission/state`` stream as arrays (NaN / -1 / "" where unknown)."""

    log_ns: np.ndarray
    vehicle_time_s: np.ndarray
    plan_id: np.ndarray
    plan_time_s: np.ndarray
    state: np.ndarray  # of str
    replans: np.ndarray
    estimate: dict[str, Track]


@dataclass
class RunData:
    source: str
    kind: str  # "mcap" or "tlog"
    plans: dict[int, PlanData]
    plan_log_ns: dict[int, int]
    states: StateSeries | None
    truth: dict[str, Track]
    autopilot: dict[str, Track]
    events: list[dict[str, Any]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def scenario(self) -> str:
        return self.plans[min(self.plans)].scenario if self.plans else ""


def _num(value: Any) -> float:
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return math.nan


def _vec(value: Any) -> tuple[float, float, float]:
    if isinstance(value, (list, tuple)) and len(value) == 3:
        return (_num(value[0]), _num(value[1]), _num(value[2]))
    return (math.nan, math.nan, math.nan)


def geodetic_to_plan(lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray, origin: dict[str, float]) -> np.ndarray:
    """(N, 3) plan-frame NED of geodetic points (pymap3d, exact tangent plane)."""
    if len(lat_deg) == 0:
        return np.zeros((0, 3))
    n, e, d = pymap3d.geodetic2ned(np.asarray(lat_deg, float), np.asarray(lon_deg, float), np.asarray(alt_m, float),
                                   origin["lat_deg"], origin["lon_deg"], origin["alt_m"])  # fmt: skip
    return np.column_stack([n, e, d])


def _sorted_track(log_ns: list[int], positions: list, velocities: list | None) -> Track:
    t = np.asarray(log_ns, dtype=np.int64)
    order = np.argsort(t, kind="stable")
    p = np.asarray(positions, float).reshape(-1, 3)[order]
    v = np.asarray(velocities, float).reshape(-1, 3)[order] if velocities is not None else None
    return Track(t[order], p, v)


def truth_track(rows: list[tuple[int, dict[str, Any]]], origin: dict[str, float]) -> Track:
    """Ground truth from decoded SIM_STATE dicts (1e-7 degree integers when present)."""
    t, lat, lon, alt, vel = [], [], [], [], []
    for log_ns, f in rows:
        la, lo = f.get("lat_int") or 0, f.get("lon_int") or 0
        if la or lo:
            la, lo = la * 1e-7, lo * 1e-7
        else:
            la, lo = _num(f.get("lat")), _num(f.get("lon"))
        t.append(log_ns)
        lat.append(la)
        lon.append(lo)
        alt.append(_num(f.get("alt")))
        vel.append((_num(f.get("vn")), _num(f.get("ve")), _num(f.get("vd"))))
    track = _sorted_track(t, geodetic_to_plan(np.array(lat), np.array(lon), np.array(alt), origin), vel)
    ok = np.all(np.isfinite(track.position_ned), axis=1)
    return Track(track.log_ns[ok], track.position_ned[ok], track.velocity_ned[ok] if track.velocity_ned is not None else None)


def autopilot_track(rows: list[tuple[int, dict[str, Any]]], origin: dict[str, float]) -> Track:
    """The autopilot's position (GLOBAL_POSITION_INT: 1e-7 degrees, mm AMSL, cm/s)."""
    t = [r[0] for r in rows]
    lat = np.array([_num(f.get("lat")) * 1e-7 for _, f in rows])
    lon = np.array([_num(f.get("lon")) * 1e-7 for _, f in rows])
    alt = np.array([_num(f.get("alt")) * 1e-3 for _, f in rows])
    vel = [(_num(f.get("vx")) / 100, _num(f.get("vy")) / 100, _num(f.get("vz")) / 100) for _, f in rows]
    track = _sorted_track(t, geodetic_to_plan(lat, lon, alt, origin), vel)
    ok = np.all(np.isfinite(track.position_ned), axis=1)
    return Track(track.log_ns[ok], track.position_ned[ok], track.velocity_ned[ok])  # type: ignore[index]


def _states(rows: list[tuple[int, dict[str, Any]]]) -> StateSeries:
    rows.sort(key=lambda r: r[0])
    n = len(rows)
    log_ns = np.array([r[0] for r in rows], dtype=np.int64)
    vt = np.array([_num(s.get("vehicle_time_s")) for _, s in rows])
    pid = np.array([int(s["plan_id"]) if isinstance(s.get("plan_id"), int) and not isinstance(s.get("plan_id"), bool) else -1 for _, s in rows], dtype=np.int64)
    tau = np.array([_num(s.get("plan_time_s")) for _, s in rows])
    state = np.array([str(s.get("state") or "") for _, s in rows], dtype=object)
    replans = np.array([int(s["replans"]) if isinstance(s.get("replans"), int) else -1 for _, s in rows], dtype=np.int64)
    estimate = {}
    for v in VEHICLES:
        pos = np.full((n, 3), np.nan)
        vel = np.full((n, 3), np.nan)
        for i, (_, s) in enumerate(rows):
            entry = (s.get("vehicles") or {}).get(v)
            if isinstance(entry, dict) and isinstance(entry.get("estimate"), dict):
                pos[i] = _vec(entry["estimate"].get("position_ned"))
                vel[i] = _vec(entry["estimate"].get("velocity_ned"))
        ok = np.all(np.isfinite(pos), axis=1)
        estimate[v] = Track(log_ns[ok], pos[ok], vel[ok])
    return StateSeries(log_ns, vt, pid, tau, state, replans, estimate)


def load_mcap(path: str | Path, plan_override: PlanData | None = None) -> RunData:
    """Read a run log (complete or cut short) into :class:`RunData`; raises
    ``LogFileError`` / ``PlanFileError`` naming the file and what to do."""
    source = str(path)
    sim_topics = {decoded_topic(v, "rx", "SIM_STATE"): v for v in VEHICLES}
    gpi_topics = {decoded_topic(v, "rx", "GLOBAL_POSITION_INT"): v for v in VEHICLES}
    plans_raw: dict[int, tuple[int, dict[str, Any]]] = {}
    state_rows: list[tuple[int, dict[str, Any]]] = []
    events: list[dict[str, Any]] = []
    sim_rows: dict[str, list] = {v: [] for v in VEHICLES}
    gpi_rows: dict[str, list] = {v: [] for v in VEHICLES}
    bad_json = 0
    with LogReader(path) as reader:
        wanted = [PLAN_TOPIC, STATE_TOPIC, EVENTS_TOPIC, *sim_topics, *gpi_topics]
        for message in reader.messages(wanted):
            try:
                data = json.loads(message.data)
            except ValueError:
                bad_json += 1
                continue
            if not isinstance(data, dict):
                bad_json += 1
                continue
            topic = message.topic
            if topic == STATE_TOPIC:
                state_rows.append((message.log_time_ns, data))
            elif topic in sim_topics:
                sim_rows[sim_topics[topic]].append((message.log_time_ns, data))
            elif topic in gpi_topics:
                gpi_rows[gpi_topics[topic]].append((message.log_time_ns, data))
            elif topic == PLAN_TOPIC:
                pid = data.get("plan_id")
                if isinstance(pid, int) and isinstance(data.get("plan"), dict):
                    plans_raw[pid] = (message.log_time_ns, data["plan"])
            elif topic == EVENTS_TOPIC:
                events.append({**data, "_log_ns": message.log_time_ns})
        warnings = list(reader.warnings)
        metadata = dict(reader.metadata)
        topics_seen = reader.topics()
    if bad_json:
        warnings.append(f"{source}: {bad_json} messages of the analysed topics are not JSON objects; skipped")
    plans = {pid: parse_plan(raw, f"{source} {PLAN_TOPIC} plan_id {pid}") for pid, (_, raw) in sorted(plans_raw.items())}
    plan_log_ns = {pid: log_ns for pid, (log_ns, _) in plans_raw.items()}
    if plan_override is not None:
        plans[0] = plan_override
        plan_log_ns.setdefault(0, 0)
    if not plans:
        if not topics_seen:
            why = f" ({warnings[0].split(': ', 1)[1]})" if warnings else ""
            raise LogFileError(source, "(file)", f"holds no messages{why}: a run that stopped before it recorded anything, or not a run log")
        raise LogFileError(source, PLAN_TOPIC, "the log holds no plan (not a CoralGuide run log, or cut short before its plan); "
                           "pass the plan flown with --plan plan.json")  # fmt: skip
    origin = plans[min(plans)].origin
    events.sort(key=lambda e: e["_log_ns"])
    return RunData(
        source=source, kind="mcap", plans=plans, plan_log_ns=plan_log_ns,
        states=_states(state_rows) if state_rows else None,
        truth={v: truth_track(rows, origin) for v, rows in sim_rows.items() if rows},
        autopilot={v: autopilot_track(rows, origin) for v, rows in gpi_rows.items() if rows},
        events=events, metadata=metadata, warnings=warnings,
    )  # fmt: skip
