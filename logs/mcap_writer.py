"""An MCAP file written with the ``mcap`` package, one chunk group at a time.

The ``mcap`` writer puts whatever arrives into its current chunk. Here messages are
buffered per :class:`~logs.topics.ChunkGroup` and handed to it group by group, each
group closed as its own chunk, so that a chunk holds one group's channels only (and
the Schema and Channel records of the channels it introduces). A reader that needs
the mission topics then skips the raw-telemetry chunks without decompressing them,
even in a file cut short, where there is no summary.

Chunks may overlap in time (the MCAP specification allows it; readers order by log
time). ``flush()`` closes every group's chunk and hands the bytes to the operating
system, so after it a process killed with SIGKILL leaves a file readable up to there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import IO

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from logs.channels import ChannelSpec, SchemaSpec
from logs.topics import ChunkGroup

PROFILE = "coralguide"


@dataclass
class _Group:
    new_channels: list[int] = field(default_factory=list)
    messages: list[tuple[int, int, bytes, int, int]] = field(default_factory=list)
    size: int = 0


class GroupedMcapWriter:
    """Chunked, compressed MCAP with one chunk group per chunk (not thread-safe: the
    recorder serialises calls)."""

    def __init__(self, stream: IO[bytes], *, chunk_size: int = 1 << 20, compression: CompressionType = CompressionType.ZSTD) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        # The writer's own limit is never reached: groups are closed here first.
        self._writer = Writer(stream, chunk_size=4 * chunk_size + (1 << 16), compression=compression)
        self._writer.start(profile=PROFILE, library=f"coralguide logs; {LIBRARY_IDENTIFIER}")
        self._specs: list[ChannelSpec] = []
        self._mcap_ids: list[int] = []
        self._schema_ids: dict[SchemaSpec, int] = {}
        self._sequence: list[int] = []
        self._groups: dict[ChunkGroup, _Group] = {g: _Group() for g in ChunkGroup}
        self._finished = False

    def add_channel(self, spec: ChannelSpec) -> int:
        """Register a channel; returns its handle (the record is written with its first chunk)."""
        handle = len(self._specs)
        self._specs.append(spec)
        self._mcap_ids.append(-1)
        self._sequence.append(0)
        self._groups[spec.group].new_channels.append(handle)
        return handle

    def add_message(self, handle: int, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        group = self._groups[self._specs[handle].group]
        seq = self._sequence[handle] = self._sequence[handle] + 1
        group.messages.append((handle, log_time_ns, data, publish_time_ns, seq))
        group.size += len(data) + 31
        if group.size > self._chunk_size:
            self._write_group(group)
            self._stream.flush()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A Metadata record (written at once, outside the chunks)."""
        self._writer.add_metadata(name, data)

    def _register(self, handle: int) -> None:
        spec = self._specs[handle]
        schema_id = 0
        if spec.schema is not None:
            schema_id = self._schema_ids.get(spec.schema, 0)
            if not schema_id:
                schema_id = self._writer.register_schema(spec.schema.name, spec.schema.encoding, spec.schema.data)
                self._schema_ids[spec.schema] = schema_id
        self._mcap_ids[handle] = self._writer.register_channel(spec.topic, spec.message_encoding, schema_id, spec.metadata)

    def _write_group(self, group: _Group) -> None:
        if not group.messages:
            return
        for handle in group.new_channels:
            self._register(handle)
        group.new_channels.clear()
        ids = self._mcap_ids
        add = self._writer.add_message
        for handle, log_time, data, publish_time, seq in group.messages:
            add(ids[handle], log_time, data, publish_time, seq)
        group.messages.clear()
        group.size = 0
        self._writer.flush()

    def flush(self) -> None:
        """Close every group's open chunk and pass all bytes to the operating system."""
        for group in self._groups.values():
            self._write_group(group)
        self._stream.flush()

    def finish(self) -> None:
        """Write the remaining chunks, the summary (indexes, statistics) and the footer."""
        if self._finished:
            return
        self.flush()
        self._writer.finish()
        self._stream.flush()
        self._finished = True
