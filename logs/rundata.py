"""What the analysis needs from a run, as arrays: plans, the executor's state stream,
ground truth and autopilot positions per vehicle, events.

:func:`load_mcap` reads a run log topic by topic (:class:`logs.reader.LogReader`):
``/plan``, ``/mission/state``, ``/mission/events`` and the decoded ``SIM_STATE`` and
``GLOBAL_POSITION_INT`` from each vehicle, and none of the rest. All positions are
plan-frame NED metres; geodetic positions are mapped from plan 0's origin on the exact tangent
plane (``coralguide.geodesy.geodetic_to_plan_exact``).
"""

from __future__ import annotations

import math
import sys
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import orjson

from coralguide.geodesy import GeoPoint, geodetic_to_plan_exact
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


_NUMBERS = (int, float)


def _num(value: Any) -> float:
    """A JSON number as a float; NaN for null, booleans, strings and the like."""
    return float(value) if value.__class__ in _NUMBERS else math.nan


def _vec(value: Any) -> tuple[float, float, float]:
    if isinstance(value, (list, tuple)) and len(value) == 3:
        return (_num(value[0]), _num(value[1]), _num(value[2]))
    return (math.nan, math.nan, math.nan)


def sim_state_row(log_ns: int, f: dict[str, Any]) -> tuple[float, ...]:
    """(log_ns, lat_deg, lon_deg, alt_m, vn, ve, vd) of a decoded SIM_STATE (1e-7 degree
    integers when the sender filled them: float32 degrees alone are good to ~0.5 m)."""
    la, lo = f.get("lat_int") or 0, f.get("lon_int") or 0
    if isinstance(la, int) and isinstance(lo, int) and (la or lo):
        lat, lon = la * 1e-7, lo * 1e-7
    else:
        lat, lon = _num(f.get("lat")), _num(f.get("lon"))
    return (log_ns, lat, lon, _num(f.get("alt")), _num(f.get("vn")), _num(f.get("ve")), _num(f.get("vd")))


def global_position_row(log_ns: int, f: dict[str, Any]) -> tuple[float, ...]:
    """(log_ns, lat_deg, lon_deg, alt_m, vn, ve, vd) of a GLOBAL_POSITION_INT (1e-7 deg, mm, cm/s)."""
    return (log_ns, _num(f.get("lat")) * 1e-7, _num(f.get("lon")) * 1e-7, _num(f.get("alt")) * 1e-3,
            _num(f.get("vx")) / 100, _num(f.get("vy")) / 100, _num(f.get("vz")) / 100)  # fmt: skip


class Columns:
    """Rows kept column by column, 8 bytes a value (log time as an exact int64, the rest
    float64), so that memory stays small however many rows a long log has."""

    def __init__(self, width: int) -> None:
        self._log_ns = array("q")
        self._cols = [array("d") for _ in range(width - 1)]

    def append(self, row: Sequence[Any]) -> None:
        self._log_ns.append(row[0])
        for col, value in zip(self._cols, row[1:]):
            col.append(value)

    def __len__(self) -> int:
        return len(self._log_ns)

    def sort_order(self) -> np.ndarray:
        """Indices that put the rows in log time order (stable)."""
        return np.argsort(np.frombuffer(self._log_ns, dtype=np.int64), kind="stable")

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(log_ns (N,), values (N, width - 1)), sorted by log time."""
        t = np.frombuffer(self._log_ns, dtype=np.int64)
        values = np.column_stack([np.frombuffer(c, dtype=float) for c in self._cols]) if self._cols else np.zeros((len(t), 0))
        order = self.sort_order()
        return t[order], values[order]


def geodetic_track(rows: Columns, origin: GeoPoint) -> Track:
    """A track from (log_ns, lat, lon, alt, vn, ve, vd) rows, in the plan frame; rows without a position dropped."""
    if not len(rows):
        return Track(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)))
    t, a = rows.arrays()
    pos = geodetic_to_plan_exact(a[:, 0], a[:, 1], a[:, 2], origin)
    ok = np.all(np.isfinite(pos), axis=1)
    return Track(t[ok], pos[ok], a[ok, 3:6])


def state_row(log_ns: int, s: dict[str, Any]) -> tuple[list[Any], str]:
    """The numbers the analysis reads from one snapshot (a :data:`STATE_WIDTH` row), and its state."""
    pid, replans = s.get("plan_id"), s.get("replans")
    row: list[Any] = [log_ns, _num(s.get("vehicle_time_s")), pid if pid.__class__ is int else -1,
                      _num(s.get("plan_time_s")), replans if replans.__class__ is int else -1]  # fmt: skip
    vehicles = s.get("vehicles") if isinstance(s.get("vehicles"), dict) else {}
    for v in VEHICLES:
        entry = vehicles.get(v)
        est = entry.get("estimate") if isinstance(entry, dict) else None
        if isinstance(est, dict):
            row += [*_vec(est.get("position_ned")), *_vec(est.get("velocity_ned"))]
        else:
            row += [math.nan] * 6
    return row, sys.intern(str(s.get("state") or ""))


STATE_WIDTH = 17  # log_ns, vehicle_time_s, plan_id, plan_time_s, replans, 2 x (position, velocity)


def _states(rows: Columns, states: list[str]) -> StateSeries:
    t, a = rows.arrays()
    state = np.array(states, dtype=object)[rows.sort_order()]
    est = a[:, 4:16]
    estimate = {}
    for k, v in enumerate(VEHICLES):
        pos, vel = est[:, 6 * k : 6 * k + 3], est[:, 6 * k + 3 : 6 * k + 6]
        ok = np.all(np.isfinite(pos), axis=1)
        estimate[v] = Track(t[ok], pos[ok], vel[ok])
    return StateSeries(t, a[:, 0], a[:, 1].astype(np.int64), a[:, 2], state, a[:, 3].astype(np.int64), estimate)


def load_mcap(path: str | Path, plan_override: PlanData | None = None) -> RunData:
    """Read a run log (complete or cut short) into :class:`RunData`; raises
    ``LogFileError`` / ``PlanFileError`` naming the file and what to do."""
    source = str(path)
    sim_topics = {decoded_topic(v, "rx", "SIM_STATE"): v for v in VEHICLES}
    gpi_topics = {decoded_topic(v, "rx", "GLOBAL_POSITION_INT"): v for v in VEHICLES}
    plans: dict[int, PlanData] = {}
    plan_log_ns: dict[int, int] = {}
    state_rows = Columns(STATE_WIDTH)
    state_names: list[str] = []
    events: list[dict[str, Any]] = []
    sim_rows = {v: Columns(7) for v in VEHICLES}
    gpi_rows = {v: Columns(7) for v in VEHICLES}
    bad_json = 0
    with LogReader(path) as reader:

        def read(topics: list[str]) -> None:
            nonlocal bad_json
            for message in reader.messages(topics):
                try:
                    data = orjson.loads(message.data)
                except orjson.JSONDecodeError:
                    bad_json += 1
                    continue
                if not isinstance(data, dict):
                    bad_json += 1
                    continue
                topic = message.topic
                if topic == STATE_TOPIC:
                    row, name = state_row(message.log_time_ns, data)
                    state_rows.append(row)
                    state_names.append(name)
                elif topic in sim_topics:
                    sim_rows[sim_topics[topic]].append(sim_state_row(message.log_time_ns, data))
                elif topic in gpi_topics:
                    gpi_rows[gpi_topics[topic]].append(global_position_row(message.log_time_ns, data))
                elif topic == PLAN_TOPIC:
                    pid = data.get("plan_id")
                    if isinstance(pid, int) and isinstance(data.get("plan"), dict):
                        plan = parse_plan(data["plan"], f"{source} {PLAN_TOPIC} plan_id {pid}")
                        # Only the first plan's dict is kept (the plots draw it): a long run may hold many plans.
                        if plans and pid > min(plans):
                            plan.raw = {}
                        elif plans:
                            plans[min(plans)].raw = {}
                        plans[pid] = plan
                        plan_log_ns[pid] = message.log_time_ns
                elif topic == EVENTS_TOPIC:
                    events.append({**data, "_log_ns": message.log_time_ns})

        # The mission chunks first; the autopilots' positions only when the executor's estimates are missing.
        read([PLAN_TOPIC, STATE_TOPIC, EVENTS_TOPIC])
        states = _states(state_rows, state_names) if len(state_rows) else None
        has_estimates = states is not None and all(len(states.estimate[v]) for v in VEHICLES)
        read([*sim_topics] + ([] if has_estimates else [*gpi_topics]))
        warnings = list(reader.warnings)
        metadata = dict(reader.metadata)
        topics_seen = reader.topics()
    if bad_json:
        warnings.append(f"{source}: {bad_json} messages of the analysed topics are not JSON objects; skipped")
    plans = dict(sorted(plans.items()))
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
        states=states,
        truth={v: geodetic_track(rows, origin) for v, rows in sim_rows.items() if len(rows)},
        autopilot={v: geodetic_track(rows, origin) for v, rows in gpi_rows.items() if len(rows)},
        events=events, metadata=metadata, warnings=warnings,
    )  # fmt: skip
