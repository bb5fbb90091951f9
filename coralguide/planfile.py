"""The plan file (JSON, ``"format": "coralguide-plan"``, version 1): read, validate, write.

The plan file is the contract between the planner and everything after it (the
checker, the exporter, the mission executor, outside tools). Fields, all in local
NED metres, seconds and radians unless the name says otherwise:

- ``origin``: geodetic origin of the NED frame (``lat_deg``, ``lon_deg``, ``alt_m``; read as a
  ``coralguide.geodesy.GeoPoint``).
- ``bounds``: ``north`` and ``east`` [min, max], ``down`` [0, deepest seabed].
- ``seabed``: ``{"depth_m"}`` or a grid ``{"north_m", "east_m", "depths_m"}``.
- ``tether``: ``length_m``, ``asv_attach`` / ``auv_attach`` (NED offsets of the
  attachment points from each vehicle's reference point), ``lumped_points``.
- ``limits``: per vehicle ``max_speed`` [m/s], ``max_accel`` [m/s^2, total: along
  and across the path], ``clearance`` [m kept beyond the body], ``radius`` [m, body
  as a sphere], optionally ``min_turn_radius`` [m, the boat's; 0 or absent: none].
- ``t``: shared sample times (s, from 0, spacing <= 0.1 s); ``vehicles``: per vehicle
  ``position``, ``velocity`` (NED rows, one per ``t``) and ``yaw`` (0 north,
  clockwise positive).
- ``waypoints``: synchronized waypoints ``{"t", "asv", "auv"}``: both vehicles are at
  these positions at that time.
- ``obstacles``: as in scenario files; ``metrics``: the plan's Table I figures.
- ``uncertainty`` (optional; its own ``version``, 1): the position-uncertainty budget the plan
  was made with (``coralguide.uncertainty``): ``k`` and per vehicle ``sigma_h_m`` / ``sigma_v_m``
  (1-sigma per axis, m), ``source``. Absent: a plan without a budget, as before it existed.
- ``asv_vehicle`` (optional, default ``"blueboat"``): the platform flying the surface role,
  ``"blueboat"`` (ArduRover) or ``"bluerov2"`` (ArduSub held at the surface); files written
  before it existed are BlueBoat plans.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coralguide.errors import SourcedError
from coralguide.geodesy import GeoPoint
from coralguide.obstacles import obstacle_from_dict
from coralguide.platforms import DEFAULT_ASV_PLATFORM, check_asv_platform
from coralguide.uncertainty import UncertaintyBudget, UncertaintyError, budget_from_dict
from coralguide.vehicles import VEHICLES
from coralguide.world import Bounds, Seabed, World

FORMAT = "coralguide-plan"
VERSION = 1
MAX_SAMPLE_SPACING_S = 0.1


class PlanFileError(SourcedError, ValueError):
    """A plan file that cannot be used, with where and why."""


@dataclass(frozen=True)
class VehicleLimits:
    max_speed_m_s: float
    max_accel_m_s2: float
    clearance_m: float
    radius_m: float
    min_turn_radius_m: float = 0.0


@dataclass
class PlanData:
    """A parsed plan: arrays ready for checking, exporting or flying."""

    source: str
    scenario: str
    first_vehicle: str
    origin: GeoPoint
    world: World
    tether_length_m: float
    asv_attach_ned: np.ndarray
    auv_attach_ned: np.ndarray
    lumped_points: int
    limits: dict[str, VehicleLimits]
    t_s: np.ndarray
    position: dict[str, np.ndarray]
    velocity: dict[str, np.ndarray]
    yaw: dict[str, np.ndarray]
    waypoint_t_s: np.ndarray
    waypoints: dict[str, np.ndarray]
    metrics: dict[str, Any]
    raw: dict[str, Any]
    asv_vehicle: str = DEFAULT_ASV_PLATFORM  # the surface role's platform (coralguide.platforms)
    uncertainty: UncertaintyBudget | None = None  # the budget the plan was made with, if any


def _get(data: Any, key: str, source: str, field: str) -> Any:
    if not isinstance(data, dict) or key not in data:
        raise PlanFileError(source, f"{field}{key}", "required field is missing")
    return data[key]


def _array(value: Any, source: str, field: str, shape_tail: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlanFileError(source, field, "must be numbers") from None
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        want = "a list of numbers" if not shape_tail else f"a list of [{', '.join(['x'] * shape_tail[0])}] rows"
        raise PlanFileError(source, field, f"must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PlanFileError(source, field, "contains non-finite numbers")
    return arr


def _number(value: Any, source: str, field: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise PlanFileError(source, field, f"must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise PlanFileError(source, field, f"must be positive, got {value!r}")
    return float(value)


def _vector(value: Any, source: str, field: str, size: int) -> np.ndarray:
    arr = _array(value, source, field, ())
    if len(arr) != size:
        raise PlanFileError(source, field, f"must be {size} numbers, got {len(arr)}")
    return arr


def _interval(value: Any, source: str, field: str) -> np.ndarray:
    arr = _vector(value, source, field, 2)
    if not arr[0] < arr[1]:
        raise PlanFileError(source, field, f"must be [min, max] with min < max, got {arr.tolist()}")
    return arr


def parse_plan(data: Any, source: str = "<plan>") -> PlanData:
    """Validate a plan dict against the contract; raises ``PlanFileError``."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise PlanFileError(source, "format", f"not a CoralGuide plan (expected \"format\": \"{FORMAT}\")")
    if data.get("version") != VERSION:
        raise PlanFileError(source, "version", f"unsupported version {data.get('version')!r}; this CoralGuide reads version {VERSION}")
    if data.get("frame") != "local_ned":
        raise PlanFileError(source, "frame", "must be \"local_ned\"")
    origin = _get(data, "origin", source, "")
    origin_point = GeoPoint(*(_number(_get(origin, k, source, "origin."), source, f"origin.{k}") for k in ("lat_deg", "lon_deg", "alt_m")))
    bounds = _get(data, "bounds", source, "")
    north = _interval(_get(bounds, "north", source, "bounds."), source, "bounds.north")
    east = _interval(_get(bounds, "east", source, "bounds."), source, "bounds.east")
    down = _interval(_get(bounds, "down", source, "bounds."), source, "bounds.down")
    seabed_data = data.get("seabed", {"depth_m": float(down[1])})
    if not isinstance(seabed_data, dict):
        raise PlanFileError(source, "seabed", f"must be an object, got {seabed_data!r}")
    try:
        if "depths_m" in seabed_data:
            seabed = Seabed(north_m=seabed_data["north_m"], east_m=seabed_data["east_m"], depths_m=seabed_data["depths_m"])
        else:
            seabed = Seabed(float(seabed_data["depth_m"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFileError(source, "seabed", str(exc)) from None
    obstacles = []
    obstacle_list = _get(data, "obstacles", source, "")
    if not isinstance(obstacle_list, list):
        raise PlanFileError(source, "obstacles", "must be a list of obstacle objects")
    for i, item in enumerate(obstacle_list):
        try:
            obstacles.append(obstacle_from_dict(item))
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanFileError(source, f"obstacles[{i}]", str(exc)) from None
    world = World(Bounds((float(north[0]), float(north[1])), (float(east[0]), float(east[1])), float(down[1])), seabed, obstacles)

    tether = _get(data, "tether", source, "")
    length = _number(_get(tether, "length_m", source, "tether."), source, "tether.length_m", positive=True)
    lumped = tether.get("lumped_points", 32)
    if isinstance(lumped, bool) or not isinstance(lumped, int) or lumped < 2:
        raise PlanFileError(source, "tether.lumped_points", f"must be an integer >= 2, got {lumped!r}")
    limits = {}
    for v in VEHICLES:
        lim = _get(_get(data, "limits", source, ""), v, source, "limits.")
        f = f"limits.{v}."
        radius = _number(lim.get("radius", 0.0), source, f + "radius")
        if radius < 0:
            raise PlanFileError(source, f + "radius", f"must not be negative, got {radius}")
        turn = _number(lim.get("min_turn_radius", 0.0), source, f + "min_turn_radius")
        if turn < 0:
            raise PlanFileError(source, f + "min_turn_radius", f"must not be negative, got {turn}")
        limits[v] = VehicleLimits(
            max_speed_m_s=_number(_get(lim, "max_speed", source, f), source, f + "max_speed", positive=True),
            max_accel_m_s2=_number(_get(lim, "max_accel", source, f), source, f + "max_accel", positive=True),
            clearance_m=_number(_get(lim, "clearance", source, f), source, f + "clearance"),
            radius_m=radius,
            min_turn_radius_m=turn,
        )
    t = _array(_get(data, "t", source, ""), source, "t", ())
    if len(t) < 2 or abs(t[0]) > 1e-9 or np.any(np.diff(t) <= 0):
        raise PlanFileError(source, "t", "must start at 0 and increase, with at least two samples")
    vehicles = _get(data, "vehicles", source, "")
    position, velocity, yaw = {}, {}, {}
    for v in VEHICLES:
        entry = _get(vehicles, v, source, "vehicles.")
        position[v] = _array(_get(entry, "position", source, f"vehicles.{v}."), source, f"vehicles.{v}.position", (3,))
        velocity[v] = _array(_get(entry, "velocity", source, f"vehicles.{v}."), source, f"vehicles.{v}.velocity", (3,))
        yaw[v] = _array(_get(entry, "yaw", source, f"vehicles.{v}."), source, f"vehicles.{v}.yaw", ())
        for name, arr in (("position", position[v]), ("velocity", velocity[v]), ("yaw", yaw[v])):
            if len(arr) != len(t):
                raise PlanFileError(source, f"vehicles.{v}.{name}", f"has {len(arr)} rows but t has {len(t)}; one row per sample")
    wps = _get(data, "waypoints", source, "")
    if not isinstance(wps, list) or not wps:
        raise PlanFileError(source, "waypoints", "must be a non-empty list")
    try:
        wp_t = np.array([float(w["t"]) for w in wps])
        wp = {v: np.array([[float(x) for x in w[v]] for w in wps]) for v in VEHICLES}
    except (KeyError, TypeError, ValueError):
        raise PlanFileError(source, "waypoints", "each waypoint needs \"t\", \"asv\" [n,e,d] and \"auv\" [n,e,d]") from None
    if any(arr.shape != (len(wps), 3) for arr in wp.values()) or not all(np.all(np.isfinite(a)) for a in (wp_t, *wp.values())):
        raise PlanFileError(source, "waypoints", "each waypoint needs a finite \"t\" and \"asv\" / \"auv\" as 3 finite numbers [n,e,d]")
    metrics = data.get("metrics", {})
    if not isinstance(metrics, dict):
        raise PlanFileError(source, "metrics", "must be an object")
    first = data.get("first_vehicle")
    if first not in VEHICLES:
        raise PlanFileError(source, "first_vehicle", "must be \"asv\" or \"auv\"")
    asv_vehicle = data.get("asv_vehicle", DEFAULT_ASV_PLATFORM)
    if check_asv_platform(asv_vehicle):
        raise PlanFileError(source, "asv_vehicle", check_asv_platform(asv_vehicle) or "")
    try:
        budget = budget_from_dict(data["uncertainty"], source) if "uncertainty" in data else None
    except UncertaintyError as exc:
        raise PlanFileError(source, exc.field, exc.reason) from None
    return PlanData(
        source=source,
        scenario=str(data.get("scenario", "")),
        first_vehicle=first,
        origin=origin_point,
        world=world,
        tether_length_m=length,
        asv_attach_ned=_vector(tether.get("asv_attach", [0, 0, 0]), source, "tether.asv_attach", 3),
        auv_attach_ned=_vector(tether.get("auv_attach", [0, 0, 0]), source, "tether.auv_attach", 3),
        lumped_points=lumped,
        limits=limits,
        t_s=t,
        position=position,
        velocity=velocity,
        yaw=yaw,
        waypoint_t_s=wp_t,
        waypoints=wp,
        metrics=dict(metrics),
        raw=data,
        asv_vehicle=asv_vehicle,
        uncertainty=budget,
    )


def load_plan(path: str | Path) -> PlanData:
    """Read and validate a plan file; raises ``PlanFileError`` naming the file and field."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise PlanFileError(str(p), "(file)", f"cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise PlanFileError(str(p), "(file)", "not UTF-8 text; a plan file is JSON") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(str(p), "(syntax)", f"not valid JSON: {exc}") from None
    return parse_plan(data, str(p))


def _clean(value: Any) -> Any:
    """JSON-safe copy: numpy to lists, non-finite floats to null."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f" and np.isfinite(value).all():
            return np.round(value, 6).tolist()  # the common case, without a Python loop
        return _clean(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return round(f, 6) if math.isfinite(f) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def save_plan(data: dict[str, Any], path: str | Path) -> None:
    """Write a plan dict as JSON (written to a temporary file, then renamed)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    text = json.dumps(_clean(data), separators=(",", ":"))
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(p)
    except BaseException:
        tmp.unlink(missing_ok=True)  # never leave a half-written file behind
        raise


def to_json_safe(data: dict[str, Any]) -> dict[str, Any]:
    return _clean(data)
