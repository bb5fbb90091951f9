"""Schemas of the run log's channels.

- Foxglove's well-known types are **protobuf**, from the maintained
  ``foxglove-schemas-protobuf`` package (FileDescriptorSets built by
  ``mcap-protobuf-support``), never typed by hand: they are what Foxglove's 3-D, map
  and log panels read, the same bytes go to the live server, and points (paths, the
  tether) are far smaller than in JSON.
- This project's own records (plan, state, events) and decoded MAVLink messages are
  **JSON** with a JSON Schema: they are JSON dicts in the contract already, extra keys
  must be tolerated, and any tool reads them without generated code. The JSON Schemas
  of decoded MAVLink messages are generated from pymavlink's field lists.
"""

from __future__ import annotations

import json
from functools import lru_cache
from typing import Any

from logs.channels import SchemaSpec

_NUM = {"type": ["number", "null"]}
_INT = {"type": ["integer", "null"]}
_STR = {"type": ["string", "null"]}
_BOOL = {"type": ["boolean", "null"]}
_VEC3 = {"type": ["array", "null"], "items": {"type": "number"}, "minItems": 3, "maxItems": 3}


def _json_schema(title: str, description: str, properties: dict[str, Any]) -> SchemaSpec:
    schema = {"title": title, "description": description, "type": "object", "properties": properties}
    return SchemaSpec(title, "jsonschema", json.dumps(schema, separators=(",", ":")).encode())


_POSE = {"type": ["object", "null"], "properties": {"position_ned": _VEC3, "velocity_ned": _VEC3, "yaw_rad": _NUM}}

PLAN_SCHEMA = _json_schema(
    "coralguide.Plan",
    "A plan file's dict (format coralguide-plan) and its id: 0 first, +1 after each replan.",
    {"plan_id": {"type": "integer"}, "plan": {"type": "object"}},
)

STATE_SCHEMA = _json_schema(
    "coralguide.MissionState",
    "The executor's state snapshot (docs/formats.md, 'Mission state'). Plan-frame NED metres, seconds, radians; any field may be null.",
    {
        "log_time_s": _NUM, "vehicle_time_s": _NUM, "plan_id": _INT, "plan_time_s": _NUM, "plan_duration_s": _NUM,
        "clock_rate": _NUM, "state": _STR, "reason": _STR, "waypoint_index": _INT, "waypoint_count": _INT,
        "skew_s": _NUM, "replans": _INT,
        "vehicles": {
            "type": ["object", "null"],
            "additionalProperties": {
                "type": "object",
                "properties": {
                    "estimate": {**_POSE, "properties": {**_POSE["properties"], "position_std_m": _VEC3}},
                    "autopilot": _POSE, "setpoint": _POSE, "plan": _POSE,
                    "deviation_ned_m": _VEC3, "progress_s": _NUM, "link": {"type": ["object", "null"]},
                    "mode": _STR, "armed": _BOOL, "battery_pct": _NUM, "battery_v": _NUM, "gps_fix": _INT,
                    "dvl_lock": _BOOL, "depth_m": _NUM, "ekf_ok": _BOOL,
                },
            },
        },
        "tether": {
            "type": ["object", "null"],
            "properties": {"distance_m": _NUM, "length_m": _NUM, "ratio": _NUM, "slack_m": _NUM, "clearance_m": _NUM,
                           "points_ned": {"type": ["array", "null"], "items": _VEC3}},
        },
    },
)  # fmt: skip

EVENT_SCHEMA = _json_schema(
    "coralguide.MissionEvent",
    "An executor event (docs/formats.md, 'Mission events').",
    {"log_time_s": _NUM, "vehicle_time_s": _NUM, "kind": {"type": "string"}, "level": {"type": "string"},
     "vehicle": _STR, "text": {"type": "string"}, "data": {"type": ["object", "null"]}},
)  # fmt: skip

@lru_cache(maxsize=None)
def mavlink_schema(msg_class: type) -> SchemaSpec:
    """JSON Schema of a decoded MAVLink message type, from pymavlink's field lists."""
    props: dict[str, Any] = {"mavpackettype": {"type": "string"}, "_sysid": {"type": "integer"}, "_compid": {"type": "integer"}}
    lengths = getattr(msg_class, "array_lengths", None) or [0] * len(msg_class.fieldnames)
    units = getattr(msg_class, "fieldunits_by_name", {}) or {}
    for name, ftype, length in zip(msg_class.fieldnames, msg_class.fieldtypes, lengths):
        base = "number" if ftype in ("float", "double") else "integer"
        if ftype == "char":
            prop: dict[str, Any] = {"type": "string"}
        elif length:
            prop = {"type": "array", "items": {"type": [base, "null"]}}
        else:
            prop = {"type": [base, "null"]}
        if name in units:
            prop["description"] = f"[{units[name]}]"
        props[name] = prop
    name = msg_class.msgname if hasattr(msg_class, "msgname") else msg_class.__name__
    return _json_schema(f"mavlink.{name}", f"MAVLink {name} (id {msg_class.id}) decoded by pymavlink", props)


@lru_cache(maxsize=None)
def foxglove_schema(message_class: type) -> SchemaSpec:
    """Protobuf schema (FileDescriptorSet) of a foxglove-schemas-protobuf message class."""
    from mcap_protobuf.schema import build_file_descriptor_set

    fds = build_file_descriptor_set(message_class)
    return SchemaSpec(message_class.DESCRIPTOR.full_name, "protobuf", fds.SerializeToString())
