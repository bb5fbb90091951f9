"""Reading run logs topic by topic, whole or cut short.

:class:`LogReader` makes one pass over the file's records without decompressing
anything: it notes each chunk with the channel ids that its message indexes list, and
reads the metadata records. :meth:`LogReader.messages` then decompresses only the
chunks that hold a wanted topic (or that introduce a channel not seen yet), so asking
for the mission topics of a long log never touches its bulk telemetry. The summary at
the end of a complete file is not needed, which is what lets a file cut short by a
crash (SIGKILL, power loss) be read up to its last whole chunk; the reader then says
so in :attr:`LogReader.warnings`.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Metadata

from coralguide.errors import SourcedError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_HEAD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQI")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


class LogFileError(SourcedError, ValueError):
    """A log file that cannot be read, naming the file, the place and the fix."""


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    message_encoding: str
    schema_name: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class LogMessage:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class _Chunk:
    offset: int  # of the record body
    length: int
    channel_ids: set[int] | None = None  # from the message indexes that follow it; None: unknown


@dataclass
class _Scan:
    chunks: list[_Chunk] = field(default_factory=list)
    loose: list[tuple[int, int, int]] = field(default_factory=list)  # (opcode, offset, length) outside chunks
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False


def is_mcap(path: str | Path) -> bool:
    with open(path, "rb") as f:
        return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise ValueError(f"unsupported chunk compression {compression!r}")


class LogReader:
    """Per-topic reading of an MCAP file (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.source = str(path)
        self.warnings: list[str] = []
        self.channels: dict[int, ChannelInfo] = {}
        self._schemas: dict[int, str] = {}
        try:
            self._file = open(self.path, "rb")
        except OSError as exc:
            raise LogFileError(self.source, "(file)", f"cannot read: {exc.strerror}") from None
        try:
            self._size = self.path.stat().st_size
            if self._file.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise LogFileError(self.source, "(file)", "not an MCAP file (no MCAP magic at its start); "
                                   "`coralguide analyze` reads run logs (.mcap) and MAVLink telemetry logs (.tlog with --plan)")  # fmt: skip
            self._scan = self._scan_records()
        except BaseException:
            self._file.close()
            raise

    @property
    def complete(self) -> bool:
        """True when the file ends properly (its data section closed by the writer)."""
        return self._scan.complete

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        return self._scan.metadata

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _truncated(self, offset: int, what: str) -> None:
        self.warnings.append(f"{self.source}: the file is cut short at byte {offset} of {self._size} ({what}); "
                             "the analysis covers what was written before (a run that crashed or was killed)")  # fmt: skip

    def _scan_records(self) -> _Scan:
        scan = _Scan()
        f = self._file
        pos = len(MCAP_MAGIC)
        pending: _Chunk | None = None
        while True:
            head = f.read(_HEAD.size)
            if len(head) < _HEAD.size:
                if pos < self._size or not scan.complete:
                    self._truncated(pos, "no end-of-data record" if len(head) == 0 else "a record header is incomplete")
                break
            opcode, length = _HEAD.unpack(head)
            body = pos + _HEAD.size
            if body + length > self._size:
                self._truncated(pos, f"the last {Opcode(opcode).name.lower() if opcode in Opcode._value2member_map_ else 'record'} is incomplete")
                break
            if opcode == Opcode.MESSAGE_INDEX and pending is not None:
                (channel_id,) = _U16.unpack(f.read(2))
                if pending.channel_ids is None:
                    pending.channel_ids = set()
                pending.channel_ids.add(channel_id)
                f.seek(body + length)
            else:
                pending = None
                if opcode == Opcode.CHUNK:
                    pending = _Chunk(body, length)
                    scan.chunks.append(pending)
                    f.seek(body + length)
                elif opcode == Opcode.METADATA:
                    record = Metadata.read(ReadDataStream(io.BytesIO(f.read(length))))
                    scan.metadata[record.name] = dict(record.metadata)
                elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                    scan.loose.append((opcode, body, length))
                    f.seek(body + length)
                elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    scan.complete = True
                    break
                elif opcode == Opcode.HEADER or opcode in Opcode._value2member_map_:
                    f.seek(body + length)
                else:
                    f.seek(body + length)  # unknown records are skipped, as the specification says
            pos = body + length
        return scan

    # -- records inside chunks ------------------------------------------------------
    def _read_channel(self, data: bytes | memoryview, off: int) -> None:
        (channel_id,) = _U16.unpack_from(data, off)
        (schema_id,) = _U16.unpack_from(data, off + 2)
        off += 4
        (n,) = _U32.unpack_from(data, off)
        topic = bytes(data[off + 4 : off + 4 + n]).decode()
        off += 4 + n
        (n,) = _U32.unpack_from(data, off)
        encoding = bytes(data[off + 4 : off + 4 + n]).decode()
        off += 4 + n
        (meta_len,) = _U32.unpack_from(data, off)
        off += 4
        end = off + meta_len
        meta: dict[str, str] = {}
        while off < end:
            (n,) = _U32.unpack_from(data, off)
            key = bytes(data[off + 4 : off + 4 + n]).decode()
            off += 4 + n
            (n,) = _U32.unpack_from(data, off)
            meta[key] = bytes(data[off + 4 : off + 4 + n]).decode()
            off += 4 + n
        self.channels[channel_id] = ChannelInfo(channel_id, topic, encoding, self._schemas.get(schema_id, ""), meta)

    def _read_schema(self, data: bytes | memoryview, off: int) -> None:
        (schema_id,) = _U16.unpack_from(data, off)
        (n,) = _U32.unpack_from(data, off + 2)
        self._schemas[schema_id] = bytes(data[off + 6 : off + 6 + n]).decode()

    def _walk(self, data: bytes, wanted_topics: set[str]) -> Iterator[LogMessage]:
        off, end = 0, len(data)
        mv = memoryview(data)
        channels = self.channels
        while off + _HEAD.size <= end:
            opcode, length = _HEAD.unpack_from(data, off)
            body = off + _HEAD.size
            if opcode == Opcode.MESSAGE:
                channel_id, _seq, log_time, publish_time = _MESSAGE.unpack_from(data, body)
                channel = channels.get(channel_id)
                if channel is not None and channel.topic in wanted_topics:
                    yield LogMessage(channel.topic, log_time, publish_time, bytes(mv[body + _MESSAGE.size : body + length]))
            elif opcode == Opcode.CHANNEL:
                self._read_channel(data, body)
            elif opcode == Opcode.SCHEMA:
                self._read_schema(data, body)
            off = body + length

    def _chunk_records(self, chunk: _Chunk) -> bytes:
        f = self._file
        f.seek(chunk.offset)
        head = f.read(_CHUNK_HEAD.size)
        _start, _end, size, _crc = _CHUNK_HEAD.unpack(head)
        (n,) = _U32.unpack(f.read(4))
        compression = f.read(n).decode()
        (records_len,) = _U64.unpack(f.read(8))
        return _decompress(compression, f.read(records_len), size)

    def messages(self, topics: Iterable[str]) -> Iterator[LogMessage]:
        """Messages of ``topics``, chunk by chunk in file order (log time order within a
        chunk; a reader that needs one order sorts per topic)."""
        wanted = set(topics)
        for _opcode, offset, length in self._scan.loose:
            self._file.seek(offset - _HEAD.size)
            yield from self._walk(self._file.read(_HEAD.size + length), wanted)
        for chunk in self._scan.chunks:
            ids = chunk.channel_ids
            if ids is not None and all(i in self.channels and self.channels[i].topic not in wanted for i in ids):
                continue  # neither a wanted topic nor a channel not seen yet
            try:
                data = self._chunk_records(chunk)
            except Exception as exc:  # zstd / lz4 / struct errors on damaged data
                self.warnings.append(f"{self.source}: the chunk at byte {chunk.offset} is damaged ({exc}); skipped")
                continue
            try:
                yield from self._walk(data, wanted)
            except struct.error:
                self.warnings.append(f"{self.source}: the chunk at byte {chunk.offset} ends mid-record; its last records are skipped")

    def topics(self) -> set[str]:
        """Topics of the channels seen so far (all of them after a full :meth:`messages` pass)."""
        return {c.topic for c in self.channels.values()}
