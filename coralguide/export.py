"""Export a plan's synchronized waypoints as ground-station mission files.

The fallback for flying a plan without CoralGuide's executor: load one mission per
vehicle into QGroundControl or Mission Planner and fly it in AUTO. Two formats:

- ``qgc``: QGroundControl ``.plan`` JSON (``fileType`` "Plan", version 1; mission
  version 2, ``firmwareType`` 3 = ArduPilot, ``vehicleType`` 11 = surface boat for the
  ASV, 12 = submarine for the AUV), written to ``<stem>.asv.plan`` and ``<stem>.auv.plan``.
- ``waypoints``: the plain-text "QGC WPL 110" format (tab separated; line 0 is home),
  written to ``<stem>.asv.waypoints`` and ``<stem>.auv.waypoints``.

Each mission is: ``MAV_CMD_DO_CHANGE_SPEED`` with the first leg's speed, then one
``MAV_CMD_NAV_WAYPOINT`` per kept waypoint, with a further ``DO_CHANGE_SPEED`` after a
waypoint wherever the next leg's speed differs notably from the last one commanded.
Waypoints use frame 3 (``MAV_FRAME_GLOBAL_RELATIVE_ALT``) with ``alt = -down``: zero at
the surface, negative underwater (ArduSub's convention for depth below home).
A leg's speed is its straight-line length divided by its planned duration, so that a
vehicle flying straight legs in AUTO reaches each waypoint near its planned time.

Latitude and longitude come from the plan's NED positions and geodetic origin through
``coralguide.geodesy`` (WGS84, the exact tangent plane).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from coralguide.geodesy import GeoPoint, plan_to_geodetic_exact
from coralguide.obstacles import FloatArray
from coralguide.vehicles import VEHICLES

PLAN_FORMAT = "coralguide-plan"
PLAN_VERSION = 1


class MavCmd(IntEnum):
    """MAVLink ``MAV_CMD`` values used here (common.xml)."""

    NAV_WAYPOINT = 16
    DO_CHANGE_SPEED = 178


class MavFrame(IntEnum):
    """MAVLink ``MAV_FRAME`` values used here (common.xml)."""

    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3


class MavType(IntEnum):
    """MAVLink ``MAV_TYPE`` of each vehicle (common.xml)."""

    SURFACE_BOAT = 11
    SUBMARINE = 12


MAV_AUTOPILOT_ARDUPILOTMEGA = 3
_SPEED_TYPE_GROUND = 1.0  # DO_CHANGE_SPEED param1
_VEHICLE_TYPE = {"asv": MavType.SURFACE_BOAT, "auv": MavType.SUBMARINE}


class ExportFormat(str, Enum):
    """Mission file formats ``export_plan`` writes."""

    QGC = "qgc"
    WAYPOINTS = "waypoints"

    @property
    def suffix(self) -> str:
        return ".plan" if self is ExportFormat.QGC else ".waypoints"


class PlanError(ValueError):
    """A plan dict that cannot be used, naming the field and what to do about it."""

    def __init__(self, field: str, reason: str, fix: str) -> None:
        super().__init__(f"plan field '{field}': {reason}; {fix}")
        self.field = field
        self.reason = reason
        self.fix = fix


_REPLAN = "re-create the plan file with `coralguide plan`"


def _lookup(plan: Any, field: str) -> Any:
    node = plan
    walked: list[str] = []
    for key in field.split("."):
        walked.append(key)
        if not isinstance(node, dict):
            raise PlanError(".".join(walked[:-1]), f"must be a JSON object, got {type(node).__name__}", _REPLAN)
        if key not in node:
            raise PlanError(".".join(walked), "is missing", _REPLAN)
        node = node[key]
    return node


def check_plan_header(plan: Any) -> None:
    """Raise ``PlanError`` unless ``plan`` is a coralguide-plan dict of a supported version."""
    if not isinstance(plan, dict):
        raise PlanError("<root>", f"a plan is a JSON object, got {type(plan).__name__}", "pass the contents of a plan.json")
    fmt = plan.get("format")
    if fmt != PLAN_FORMAT:
        raise PlanError(
            "format",
            f"this is not a CoralGuide plan (format is {fmt!r}, expected {PLAN_FORMAT!r})",
            "pass a plan.json written by `coralguide plan`",
        )
    version = plan.get("version")
    if isinstance(version, bool) or version != PLAN_VERSION:
        raise PlanError(
            "version",
            f"plan version {version!r} is not supported (this CoralGuide reads version {PLAN_VERSION})",
            "re-plan the scenario with this version of `coralguide plan`",
        )


def plan_number(plan: dict, field: str, *, positive: bool = False) -> float:
    """The finite number at dotted ``field`` of ``plan``, or ``PlanError``."""
    value = _lookup(plan, field)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PlanError(field, f"must be a finite number, got {value!r}", _REPLAN)
    if positive and value <= 0:
        raise PlanError(field, f"must be positive, got {value}", _REPLAN)
    return float(value)


def plan_array(plan: dict, field: str, shape: tuple[int | None, ...], what: str) -> FloatArray:
    """The finite float array at dotted ``field`` with ``shape`` (None = any length).

    ``what`` describes the expected content for the error message, e.g.
    "one [north, east, down] row per entry of 't'".
    """
    return _as_array(_lookup(plan, field), field, shape, what)


def _as_array(value: Any, field: str, shape: tuple[int | None, ...], what: str) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlanError(field, f"must be numbers: {what}", _REPLAN) from None
    if arr.ndim != len(shape) or any(want is not None and got != want for got, want in zip(arr.shape, shape)):
        raise PlanError(field, f"has shape {arr.shape}, expected {what}", _REPLAN)
    if not np.all(np.isfinite(arr)):
        raise PlanError(field, "contains a non-finite number", _REPLAN)
    return arr


def plan_times(plan: dict) -> FloatArray:
    """The plan's shared time samples ``t`` [s], checked to be increasing."""
    t = plan_array(plan, "t", (None,), "a list of at least 2 times in seconds")
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise PlanError("t", "must hold at least 2 strictly increasing times", _REPLAN)
    return t


def plan_positions(plan: dict, vehicle: str, n_samples: int) -> FloatArray:
    """(len(t), 3) planned NED positions [m] of ``vehicle``."""
    return plan_array(
        plan, f"vehicles.{vehicle}.position", (n_samples, 3), f"({n_samples}, 3): one [north, east, down] row per entry of 't'"
    )


# ----------------------------------------------------------------------------------
# Mission construction


@dataclass(frozen=True)
class ExportOptions:
    """How waypoints become mission items.

    Attributes:
        min_spacing_m: consecutive waypoints closer than this are thinned (first and
            last are always kept).
        acceptance_radius_m: NAV_WAYPOINT param2.
        hold_s: NAV_WAYPOINT param1 (time to hold at each waypoint).
        speed_change_ratio: a leg whose speed differs from the last commanded speed by
            more than this fraction of it gets a new DO_CHANGE_SPEED ...
        speed_change_min_m_s: ... provided the difference is also at least this.
        min_speed_m_s: floor of commanded speeds (ArduRover's WP_SPEED minimum).
    """

    min_spacing_m: float = 0.5
    acceptance_radius_m: float = 1.0
    hold_s: float = 0.0
    speed_change_ratio: float = 0.1
    speed_change_min_m_s: float = 0.02
    min_speed_m_s: float = 0.05


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item: ``params`` are param1..param7 (x = lat deg, y = lon deg, z = alt m)."""

    command: MavCmd
    frame: MavFrame
    params: tuple[float, float, float, float, float, float, float]
    autocontinue: bool = True


@dataclass(frozen=True)
class VehicleMission:
    """A vehicle's AUTO mission, home not included in ``items``.

    Attributes:
        vehicle: "asv" or "auv".
        vehicle_type: MAVLink MAV_TYPE.
        home_lat_deg, home_lon_deg: planned home (the vehicle's first waypoint).
        home_alt_m: home altitude above mean sea level (the plan origin's altitude).
        cruise_speed_m_s: mean planned speed over the mission.
        items: DO_CHANGE_SPEED and NAV_WAYPOINT items in mission order.
        waypoint_indices: indices into the plan's ``waypoints`` that were kept.
    """

    vehicle: str
    vehicle_type: MavType
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float
    cruise_speed_m_s: float
    items: tuple[MissionItem, ...]
    waypoint_indices: tuple[int, ...]


def thin_waypoints(points_ned: FloatArray, min_spacing_m: float) -> list[int]:
    """Indices of ``points_ned`` (N, 3) to keep so that consecutive kept points are at
    least ``min_spacing_m`` apart; the first and the last point are always kept (the
    only pair allowed to be closer, when nothing else is kept)."""
    p = np.asarray(points_ned, float)
    n = p.shape[0]
    if n == 0:
        return []
    kept = [0]
    for i in range(1, n - 1):
        if np.linalg.norm(p[i] - p[kept[-1]]) >= min_spacing_m:
            kept.append(i)
    if n > 1:
        while len(kept) > 1 and np.linalg.norm(p[n - 1] - p[kept[-1]]) < min_spacing_m:
            kept.pop()
        kept.append(n - 1)
    return kept


def _yaw_deg_at(t: FloatArray, yaw_rad: FloatArray, when_s: FloatArray) -> FloatArray:
    """Plan yaw interpolated at ``when_s``, degrees in [0, 360), 0 north, clockwise."""
    yaw = np.interp(when_s, t, np.unwrap(yaw_rad))
    return np.mod(np.degrees(yaw), 360.0)


def plan_waypoints(plan: dict, vehicle: str) -> tuple[FloatArray, FloatArray]:
    """(times [s] (W,), NED positions [m] (W, 3)) of ``vehicle`` at the plan's synchronized waypoints."""
    waypoints = _lookup(plan, "waypoints")
    if not isinstance(waypoints, list) or not waypoints:
        raise PlanError("waypoints", "must be a non-empty list of {t, asv, auv} entries", _REPLAN)
    times = np.empty(len(waypoints))
    points = np.empty((len(waypoints), 3))
    for i, wp in enumerate(waypoints):
        field = f"waypoints[{i}]"
        if not isinstance(wp, dict):
            raise PlanError(field, "must be an object {t, asv, auv}", _REPLAN)
        for key in ("t", vehicle):
            if key not in wp:
                raise PlanError(f"{field}.{key}", "is missing", _REPLAN)
        times[i] = _as_array(wp["t"], f"{field}.t", (), "a time in seconds")
        points[i] = _as_array(wp[vehicle], f"{field}.{vehicle}", (3,), "[north, east, down] in metres")
    if np.any(np.diff(times) < 0):
        raise PlanError("waypoints", "times 't' must not decrease from one waypoint to the next", _REPLAN)
    return times, points


def _speed_item(speed_m_s: float) -> MissionItem:
    return MissionItem(
        MavCmd.DO_CHANGE_SPEED, MavFrame.MISSION, (_SPEED_TYPE_GROUND, float(speed_m_s), -1.0, 0.0, 0.0, 0.0, 0.0)
    )


def vehicle_mission(plan: dict, vehicle: str, *, options: ExportOptions | None = None) -> VehicleMission:
    """The AUTO mission of ``vehicle`` ("asv" or "auv") from a plan dict.

    Raises ``PlanError`` (a ValueError) naming the field when the plan is unusable.
    """
    if vehicle not in VEHICLES:
        raise ValueError(f"unknown vehicle {vehicle!r}: use 'asv' or 'auv'")
    opts = options or ExportOptions()
    check_plan_header(plan)
    lat0 = plan_number(plan, "origin.lat_deg")
    lon0 = plan_number(plan, "origin.lon_deg")
    alt0 = plan_number(plan, "origin.alt_m")
    if not -90.0 <= lat0 <= 90.0:
        raise PlanError("origin.lat_deg", f"must be within [-90, 90], got {lat0}", "fix the scenario's origin and re-plan")
    max_speed = plan_number(plan, f"limits.{vehicle}.max_speed", positive=True)
    t = plan_times(plan)
    yaw = plan_array(plan, f"vehicles.{vehicle}.yaw", (t.size,), f"({t.size},): one yaw in radians per entry of 't'")
    wp_t, wp_ned = plan_waypoints(plan, vehicle)

    kept = thin_waypoints(wp_ned, opts.min_spacing_m)
    k_t, k_ned = wp_t[kept], wp_ned[kept]
    lat, lon, _ = plan_to_geodetic_exact(k_ned, GeoPoint(lat0, lon0, alt0))
    yaw_deg = _yaw_deg_at(t, yaw, k_t)

    chords = np.linalg.norm(np.diff(k_ned, axis=0), axis=1)
    durations = np.diff(k_t)
    # A leg with no planned duration (a malformed plan) is flown at the limit.
    raw = np.divide(chords, durations, out=np.full(chords.shape, max_speed), where=durations > 0)
    leg_speeds = np.clip(raw, opts.min_speed_m_s, max_speed)
    total_time = float(k_t[-1] - k_t[0])
    cruise = float(np.clip(chords.sum() / total_time, opts.min_speed_m_s, max_speed)) if total_time > 0 else max_speed

    def notable(v: float, commanded: float) -> bool:
        return abs(v - commanded) > max(opts.speed_change_ratio * commanded, opts.speed_change_min_m_s)

    # DO commands between two NAV_WAYPOINTs run when the vehicle leaves the first of
    # them, so each leg's speed follows the waypoint the leg starts from; the first
    # leg's speed goes before the first waypoint (it also governs the approach to it).
    items: list[MissionItem] = []
    commanded = float(leg_speeds[0]) if leg_speeds.size else None
    if commanded is not None:
        items.append(_speed_item(commanded))
    for i in range(len(kept)):
        alt_rel = 0.0 - float(k_ned[i, 2]) + 0.0  # up positive; the + 0.0 avoids writing -0.0
        items.append(
            MissionItem(
                MavCmd.NAV_WAYPOINT,
                MavFrame.GLOBAL_RELATIVE_ALT,
                (opts.hold_s, opts.acceptance_radius_m, 0.0, float(yaw_deg[i]), float(lat[i]), float(lon[i]), alt_rel),
            )
        )
        if commanded is not None and 0 < i < leg_speeds.size and notable(float(leg_speeds[i]), commanded):
            commanded = float(leg_speeds[i])
            items.append(_speed_item(commanded))
    return VehicleMission(
        vehicle=vehicle,
        vehicle_type=_VEHICLE_TYPE[vehicle],
        home_lat_deg=float(lat[0]),
        home_lon_deg=float(lon[0]),
        home_alt_m=alt0,
        cruise_speed_m_s=cruise,
        items=tuple(items),
        waypoint_indices=tuple(kept),
    )


# ----------------------------------------------------------------------------------
# Writers


def qgc_plan_document(mission: VehicleMission, *, ground_station: str = "CoralGuide") -> dict[str, Any]:
    """The QGroundControl ``.plan`` JSON document of ``mission``."""
    items = [
        {
            "type": "SimpleItem",
            "command": int(item.command),
            "frame": int(item.frame),
            "params": list(item.params),
            "autoContinue": item.autocontinue,
            "doJumpId": seq,
        }
        for seq, item in enumerate(mission.items, start=1)
    ]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": ground_station,
        "mission": {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": int(mission.vehicle_type),
            "cruiseSpeed": mission.cruise_speed_m_s,
            "hoverSpeed": mission.cruise_speed_m_s,
            "plannedHomePosition": [mission.home_lat_deg, mission.home_lon_deg, mission.home_alt_m],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def _wpl_line(index: int, current: bool, frame: int, command: int, params: Sequence[float], autocontinue: bool) -> str:
    p = [f"{v:.8f}" for v in params[:4]] + [f"{params[4]:.10f}", f"{params[5]:.10f}", f"{params[6]:.6f}"]
    return "\t".join([str(index), str(int(current)), str(frame), str(command), *p, str(int(autocontinue))])


def wpl_text(mission: VehicleMission) -> str:
    """The mission as "QGC WPL 110" text: line 0 is home (absolute altitude), then the items."""
    lines = ["QGC WPL 110"]
    home = (0.0, 0.0, 0.0, 0.0, mission.home_lat_deg, mission.home_lon_deg, mission.home_alt_m)
    lines.append(_wpl_line(0, True, int(MavFrame.GLOBAL), int(MavCmd.NAV_WAYPOINT), home, True))
    for seq, item in enumerate(mission.items, start=1):
        lines.append(_wpl_line(seq, False, int(item.frame), int(item.command), item.params, item.autocontinue))
    return "\n".join(lines) + "\n"


def _parse_format(fmt: str | ExportFormat) -> ExportFormat:
    try:
        return ExportFormat(fmt)
    except ValueError:
        choices = ", ".join(f.value for f in ExportFormat)
        raise ValueError(f"unknown export format {fmt!r}: use one of {choices}") from None


def export_plan(
    plan: dict, out_stem: Path, fmt: str | ExportFormat, *, options: ExportOptions | None = None
) -> list[Path]:
    """Write one mission file per vehicle: ``<stem>.asv<suffix>`` and ``<stem>.auv<suffix>``.

    ``fmt`` is "qgc" (QGroundControl ``.plan``) or "waypoints" ("QGC WPL 110" text).
    Missing parent folders are created. Returns the written paths, ASV first.
    Raises ``ValueError`` (``PlanError`` for plan contents) before writing anything
    when the plan or the format cannot be used.
    """
    kind = _parse_format(fmt)
    missions = [vehicle_mission(plan, v, options=options) for v in VEHICLES]
    stem = Path(out_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for mission in missions:
        path = stem.with_name(f"{stem.name}.{mission.vehicle}{kind.suffix}")
        if kind is ExportFormat.QGC:
            text = json.dumps(qgc_plan_document(mission), indent=4) + "\n"
        else:
            text = wpl_text(mission)
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written
