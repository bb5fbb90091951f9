"""Foxglove well-known messages (protobuf) for the 3-D scene, map and log panels.

Everything is drawn in the ``plan_ned`` frame (NED metres from the plan's origin);
``world`` above it is ENU with z up, the orientation Foxglove's 3-D panel expects.
Vehicle attitudes are yaw only (0 north, clockwise seen from above, about NED's
down axis).
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.LocationFix_pb2 import LocationFix
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.TriangleListPrimitive_pb2 import TriangleListPrimitive
from google.protobuf.timestamp_pb2 import Timestamp

from logs.topics import PLAN_FRAME, ROOT_FRAME, VEHICLES

MESSAGE_CLASSES = (FrameTransforms, PoseInFrame, LocationFix, SceneUpdate, Log)

_COLORS = {"asv": (0.12, 0.47, 0.71), "auv": (1.0, 0.5, 0.05)}
_HALF_SQRT2 = math.sqrt(0.5)
_LOG_LEVELS = {"debug": Log.DEBUG, "info": Log.INFO, "warning": Log.WARNING, "error": Log.ERROR, "critical": Log.FATAL}


def _stamp(log_time_ns: int) -> Timestamp:
    return Timestamp(seconds=log_time_ns // 1_000_000_000, nanos=log_time_ns % 1_000_000_000)


def _color(rgb: Sequence[float], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)


def _pose(position_ned: Sequence[float], yaw_rad: float | None = None) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position_ned)
    half = 0.5 * (yaw_rad or 0.0)
    pose.orientation.z, pose.orientation.w = math.sin(half), math.cos(half)
    return pose


def _points(points_ned: Iterable[Sequence[float]]) -> list[Point3]:
    return [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points_ned]


def _valid_vec3(value: Any) -> bool:
    return isinstance(value, (list, tuple)) and len(value) == 3 and all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)


def frame_transforms(log_time_ns: int, poses: dict[str, tuple[Sequence[float], float | None]]) -> bytes:
    """``world`` -> ``plan_ned`` (NED to ENU) and ``plan_ned`` -> each vehicle's body frame."""
    stamp = _stamp(log_time_ns)
    root = FrameTransform(timestamp=stamp, parent_frame_id=ROOT_FRAME, child_frame_id=PLAN_FRAME)
    # NED -> ENU is the half turn about the axis (1, 1, 0) / sqrt(2): x_enu = y_ned, y_enu = x_ned, z_enu = -z_ned.
    root.rotation.x, root.rotation.y, root.rotation.z, root.rotation.w = _HALF_SQRT2, _HALF_SQRT2, 0.0, 0.0
    out = FrameTransforms(transforms=[root])
    for frame, (position_ned, yaw_rad) in poses.items():
        pose = _pose(position_ned, yaw_rad)
        out.transforms.append(FrameTransform(timestamp=stamp, parent_frame_id=PLAN_FRAME, child_frame_id=frame,
                                             translation=pose.position, rotation=pose.orientation))  # fmt: skip
    return out.SerializeToString()


def pose_in_frame(log_time_ns: int, position_ned: Sequence[float], yaw_rad: float | None) -> bytes:
    return PoseInFrame(timestamp=_stamp(log_time_ns), frame_id=PLAN_FRAME, pose=_pose(position_ned, yaw_rad)).SerializeToString()


def location_fix(log_time_ns: int, lat_deg: float, lon_deg: float, alt_m: float, frame_id: str) -> bytes:
    return LocationFix(timestamp=_stamp(log_time_ns), frame_id=frame_id, latitude=lat_deg, longitude=lon_deg, altitude=alt_m).SerializeToString()


def log_entry(log_time_ns: int, event: dict[str, Any]) -> bytes:
    level = _LOG_LEVELS.get(str(event.get("level", "info")), Log.UNKNOWN)
    name = "coralguide/" + str(event.get("kind") or "event") + (f"/{event['vehicle']}" if event.get("vehicle") else "")
    return Log(timestamp=_stamp(log_time_ns), level=level, message=str(event.get("text", "")), name=name).SerializeToString()


def _entity(log_time_ns: int, entity_id: str) -> SceneEntity:
    return SceneEntity(timestamp=_stamp(log_time_ns), frame_id=PLAN_FRAME, id=entity_id)


def world_scene(log_time_ns: int, plan: dict[str, Any]) -> bytes:
    """Obstacles (grey), the seabed (sand) and the world's bounds (a dashed box outline)."""
    grey = _color((0.55, 0.55, 0.55), 0.7)
    entity = _entity(log_time_ns, "world/obstacles")
    for item in plan.get("obstacles", []):
        kind = item.get("type")
        if kind == "box":
            lo, hi = item["min"], item["max"]
            center = [(a + b) / 2 for a, b in zip(lo, hi)]
            cube = CubePrimitive(pose=_pose(center), color=grey)
            cube.size.x, cube.size.y, cube.size.z = (b - a for a, b in zip(lo, hi))
            entity.cubes.append(cube)
        elif kind == "cylinder":
            (n, e), r, (top, bottom) = item["center"], float(item["radius"]), item["down"]
            cyl = CylinderPrimitive(pose=_pose([n, e, (top + bottom) / 2]), bottom_scale=1.0, top_scale=1.0, color=grey)
            cyl.size.x, cyl.size.y, cyl.size.z = 2 * r, 2 * r, bottom - top
            entity.cylinders.append(cyl)
        elif kind == "sphere":
            r = float(item["radius"])
            sphere = SpherePrimitive(pose=_pose(item["center"]), color=grey)
            sphere.size.x = sphere.size.y = sphere.size.z = 2 * r
            entity.spheres.append(sphere)
    bounds = plan.get("bounds", {})
    (n0, n1), (e0, e1) = bounds.get("north", (0, 0)), bounds.get("east", (0, 0))
    seabed = _entity(log_time_ns, "world/seabed")
    sand = _color((0.85, 0.77, 0.6), 0.8)
    bed = plan.get("seabed", {})
    if "depths_m" in bed:
        north, east, depths = bed["north_m"], bed["east_m"], bed["depths_m"]
        tri = TriangleListPrimitive(pose=_pose([0, 0, 0]), color=sand)
        for i in range(len(north) - 1):
            for j in range(len(east) - 1):
                a, b = [north[i], east[j], depths[i][j]], [north[i + 1], east[j], depths[i + 1][j]]
                c, d = [north[i + 1], east[j + 1], depths[i + 1][j + 1]], [north[i], east[j + 1], depths[i][j + 1]]
                tri.points.extend(_points([a, b, c, a, c, d]))
        seabed.triangles.append(tri)
    else:
        depth = float(bed.get("depth_m", bounds.get("down", (0, 10))[1]))
        cube = CubePrimitive(pose=_pose([(n0 + n1) / 2, (e0 + e1) / 2, depth + 0.05]), color=sand)
        cube.size.x, cube.size.y, cube.size.z = n1 - n0, e1 - e0, 0.1
        seabed.cubes.append(cube)
    outline = _entity(log_time_ns, "world/bounds")
    corners = [[n0, e0, 0.0], [n1, e0, 0.0], [n1, e1, 0.0], [n0, e1, 0.0], [n0, e0, 0.0]]
    outline.lines.append(LinePrimitive(type=LinePrimitive.LINE_STRIP, thickness=2, scale_invariant=True,
                                       points=_points(corners), color=_color((0.3, 0.3, 0.3), 0.8)))  # fmt: skip
    return SceneUpdate(entities=[entity, seabed, outline]).SerializeToString()


def plan_scene(log_time_ns: int, plan: dict[str, Any], plan_id: int) -> bytes:
    """Each vehicle's planned path (a line, entity ``plan/{vehicle}``) and its synchronized waypoints."""
    update = SceneUpdate()
    for v in VEHICLES:
        entity = _entity(log_time_ns, f"plan/{v}")
        entity.metadata.add(key="plan_id", value=str(plan_id))
        positions = plan.get("vehicles", {}).get(v, {}).get("position", [])
        entity.lines.append(LinePrimitive(type=LinePrimitive.LINE_STRIP, thickness=3, scale_invariant=True,
                                          points=_points(positions), color=_color(_COLORS[v], 0.9)))  # fmt: skip
        for w in plan.get("waypoints", []):
            if _valid_vec3(w.get(v)):
                sphere = SpherePrimitive(pose=_pose(w[v]), color=_color(_COLORS[v], 0.6))
                sphere.size.x = sphere.size.y = sphere.size.z = 0.12
                entity.spheres.append(sphere)
        update.entities.append(entity)
    return update.SerializeToString()


def tether_scene(log_time_ns: int, points_ned: Sequence[Sequence[float]], ratio: float | None) -> bytes:
    """The tether's lumped points as a line (entity ``tether``); red above 90 % of its length."""
    rgb = (0.85, 0.1, 0.1) if ratio is not None and ratio > 0.9 else (0.1, 0.6, 0.2)
    entity = _entity(log_time_ns, "tether")
    entity.lines.append(LinePrimitive(type=LinePrimitive.LINE_STRIP, thickness=0.03, points=_points(points_ned), color=_color(rgb)))
    return SceneUpdate(entities=[entity]).SerializeToString()
