"""Channel and schema descriptions shared by the MCAP writer and the live server, and
the small interface (:class:`Sink`) through which the recorder tees into both."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from logs.topics import ChunkGroup


@dataclass(frozen=True)
class SchemaSpec:
    """A schema: ``name`` (e.g. ``foxglove.PoseInFrame``), ``encoding`` (``protobuf``,
    ``jsonschema``) and ``data`` (a serialized FileDescriptorSet, or a JSON Schema)."""

    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelSpec:
    """A channel: topic, message encoding (``json``, ``protobuf``, ``mavlink``), schema
    (None: schemaless, as the raw MAVLink channels), string metadata and chunk group."""

    topic: str
    message_encoding: str
    schema: SchemaSpec | None
    metadata: dict[str, str]
    group: ChunkGroup


class Sink(Protocol):
    """Where recorded messages go besides the file (e.g. :class:`logs.live.LiveServer`).

    ``add_channel`` returns a handle (or None: the sink does not take that channel);
    ``write`` is called from the recorder's writer thread and must not block.
    """

    def add_channel(self, spec: ChannelSpec) -> Any: ...

    def write(self, handle: Any, log_time_ns: int, publish_time_ns: int, data: bytes) -> None: ...
