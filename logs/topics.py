"""The run log's topics, frames and chunk groups: one place that names them all.

Topics (docs/formats.md, "Run logs", lists them with their schemas):

- ``/mavlink/{vehicle}/{rx|tx}``: every MAVLink frame's bytes exactly as on the wire,
  one channel per vehicle and direction (message encoding ``mavlink``, no schema);
- ``/mavlink/{vehicle}/{rx|tx}/{TYPE}``: the same frames decoded, one JSON channel
  per message type;
- ``/plan``, ``/mission/state``, ``/mission/events``: the executor's plan, state and
  events (JSON, docs/formats.md "Mission state" and "Mission events");
- Foxglove well-known schemas (protobuf) for the 3-D scene: ``/tf``, ``/{vehicle}/pose``,
  ``/{vehicle}/plan/pose``, ``/{vehicle}/truth/pose``, ``/asv/location``,
  ``/scene/world``, ``/scene/plan``, ``/scene/tether``, ``/mission/log``.

Frames: ``world`` (ENU, z up, what Foxglove's 3-D panel expects) is the root; its child
``plan_ned`` is the plan frame (NED metres from the plan's origin); each vehicle's
body frame (FRD) hangs below ``plan_ned``.
"""

from __future__ import annotations

from enum import Enum

from coralguide.vehicles import VEHICLES

DIRECTIONS = ("rx", "tx")

PLAN_TOPIC = "/plan"
STATE_TOPIC = "/mission/state"
EVENTS_TOPIC = "/mission/events"
LOG_TOPIC = "/mission/log"
TF_TOPIC = "/tf"
SCENE_WORLD_TOPIC = "/scene/world"
SCENE_PLAN_TOPIC = "/scene/plan"
SCENE_TETHER_TOPIC = "/scene/tether"
LOCATION_TOPIC = "/asv/location"

ROOT_FRAME = "world"
PLAN_FRAME = "plan_ned"

RAW_ENCODING = "mavlink"

# Decoded message types the analysis reads: kept in chunks of their own so that it
# never decompresses the bulk of the telemetry.
POSITION_TYPES = frozenset({"SIM_STATE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "HEARTBEAT"})


class ChunkGroup(Enum):
    """Channels that share chunks. A chunk holds one group only, so a reader that
    wants the mission topics decompresses only the mission chunks."""

    MISSION = "mission"
    POSITION = "position"
    DECODED = "decoded"
    RAW = "raw"
    SCENE = "scene"


def check_vehicle(vehicle: str) -> str:
    if vehicle not in VEHICLES:
        raise ValueError(f"vehicle {vehicle!r}: must be one of {', '.join(VEHICLES)}")
    return vehicle


def check_direction(direction: str) -> str:
    if direction not in DIRECTIONS:
        raise ValueError(f"direction {direction!r}: must be 'rx' (from the vehicle) or 'tx' (to it)")
    return direction


def raw_topic(vehicle: str, direction: str) -> str:
    return f"/mavlink/{vehicle}/{direction}"


def decoded_topic(vehicle: str, direction: str, msg_type: str) -> str:
    return f"/mavlink/{vehicle}/{direction}/{msg_type}"


def pose_topic(vehicle: str) -> str:
    """The executor's estimate of the vehicle's pose (foxglove.PoseInFrame)."""
    return f"/{vehicle}/pose"


def plan_pose_topic(vehicle: str) -> str:
    """Where the plan has the vehicle at the plan clock (foxglove.PoseInFrame)."""
    return f"/{vehicle}/plan/pose"


def truth_pose_topic(vehicle: str) -> str:
    """The simulator's ground truth (SIM_STATE) in the plan frame (foxglove.PoseInFrame)."""
    return f"/{vehicle}/truth/pose"


def body_frame(vehicle: str) -> str:
    return vehicle


def group_of_decoded(msg_type: str) -> ChunkGroup:
    return ChunkGroup.POSITION if msg_type in POSITION_TYPES else ChunkGroup.DECODED
