"""The run recorder: one MCAP file per run (docs/formats.md, "Run logs").

    rec = RunRecorder.open(path, metadata={...}, live=None)
    rec.write_plan(plan_dict, log_time_ns, plan_id=0)
    rec.write_mavlink("auv", "rx", raw, log_time_ns, msg=None)
    rec.write_state(snapshot, log_time_ns)
    rec.write_event(event, log_time_ns)
    rec.write_parameters("auv", {"FS_PILOT_TIMEOUT": 3.0})
    rec.close()

One thread writes (the executor's recorder subscriber); a small timer thread flushes
when no call comes. Chunks are compressed (zstd) and closed at least every
``flush_interval_s`` (0.5 s by default): a process killed with SIGKILL loses at most
about that much, and leaves a file the ``mcap`` reader reads up to that point (the
summary is written by ``close()`` only). Log times are wall-clock UNIX ns; publish
times are the vehicle's own clock (``time_boot_ms`` / ``time_usec``) when the message
carries one, else the log time.

The file opens in Foxglove with a 3-D scene (vehicles, plan, tether, obstacles,
seabed); with ``live=`` the same channels are also served to the Foxglove app as they
are written (see :mod:`logs.live`). The recorder does not stop a live server it was
given: its owner does.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path
from typing import IO, Any, Callable

import orjson

from coralguide.geodesy import GeoPoint
from logs import mavlink_codec, scene
from logs.channels import ChannelSpec, SchemaSpec, Sink
from logs.mcap_writer import GroupedMcapWriter
from logs.schemas import EVENT_SCHEMA, PLAN_SCHEMA, STATE_SCHEMA, foxglove_schema, mavlink_schema
from logs.topics import (
    EVENTS_TOPIC,
    LOCATION_TOPIC,
    LOG_TOPIC,
    PLAN_TOPIC,
    RAW_ENCODING,
    SCENE_PLAN_TOPIC,
    SCENE_TETHER_TOPIC,
    SCENE_WORLD_TOPIC,
    STATE_TOPIC,
    TF_TOPIC,
    VEHICLES,
    ChunkGroup,
    body_frame,
    check_direction,
    check_vehicle,
    decoded_topic,
    group_of_decoded,
    plan_pose_topic,
    pose_topic,
    raw_topic,
    truth_pose_topic,
)

DEFAULT_FLUSH_INTERVAL_S = 0.5
_SIM_STATE = "SIM_STATE"
_DERIVED = frozenset({_SIM_STATE, "GLOBAL_POSITION_INT"})


class RecorderError(RuntimeError):
    """The recorder cannot go on (closed, or its file failed); the message says why."""


def _json_default(value: Any) -> Any:
    tolist = getattr(value, "tolist", None)  # numpy arrays (non-contiguous ones too) and scalars
    if tolist is not None:
        return tolist()
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    raise TypeError(f"{type(value).__name__} is not JSON-able")


def to_json_bytes(data: Any) -> bytes:
    """Strict JSON with orjson (NaN and infinities become null; numpy arrays become lists)."""
    return orjson.dumps(data, default=_json_default, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS)


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _vec3(value: Any) -> list[float] | None:
    if isinstance(value, (list, tuple)) and len(value) == 3 and all(_finite(v) for v in value):
        return [float(v) for v in value]
    return None


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    for package in ("coralguide", "pymavlink", "mcap", "foxglove-sdk", "orjson"):
        try:
            out[package.replace("-", "_")] = version(package)
        except PackageNotFoundError:
            out[package.replace("-", "_")] = "not installed"
    return out


class RunRecorder:
    """Writes one run to an MCAP file; see the module docstring. Use :meth:`open`."""

    def __init__(self, stream: IO[bytes], path: Path, *, live: Sink | None, flush_interval_s: float,
                 chunk_size: int, clock: Callable[[], float]) -> None:  # fmt: skip
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be positive, got {flush_interval_s}")
        self.path = path
        self._stream = stream
        self._writer = GroupedMcapWriter(stream, chunk_size=chunk_size)
        self._sinks: list[Sink] = [live] if live is not None else []
        self._channels: dict[str, tuple[int, list[Any]]] = {}
        self._raw_channels: dict[tuple[str, str], tuple[int, list[Any]]] = {}
        self._decoded_channels: dict[tuple[tuple[str, str], str], tuple[int, list[Any]]] = {}
        self._decoders = {(v, d): mavlink_codec.FrameDecoder() for v in VEHICLES for d in ("rx", "tx")}
        self._origin: GeoPoint | None = None
        self._lock = threading.Lock()
        self._clock = clock
        self._interval_s = float(flush_interval_s)
        self._last_flush = clock()
        self._pending = False
        self._closed = False
        self._error: BaseException | None = None
        self.messages_written = 0
        self.undecodable_frames = 0
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, name=f"recorder-flush:{path.name}", daemon=True)
        self._flusher.start()

    @classmethod
    def open(cls, path: str | Path, metadata: dict[str, Any] | None = None, *, live: Sink | None = None,
             flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S, chunk_size: int = 1 << 20,
             clock: Callable[[], float] = time.monotonic) -> RunRecorder:  # fmt: skip
        """Create (or overwrite) the MCAP file at ``path`` (folders made as needed).

        ``metadata`` goes into the file's "coralguide" metadata record beside the
        versions and command line (values that are not strings are stored as JSON).
        ``live``: a sink (e.g. :class:`logs.live.LiveServer`) that receives every channel
        and message too. ``clock``: monotonic seconds, for the flush schedule.
        """
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        stream = open(p, "wb")
        try:
            rec = cls(stream, p, live=live, flush_interval_s=flush_interval_s, chunk_size=chunk_size, clock=clock)
        except BaseException:
            stream.close()
            raise
        record = {**_versions(), "command_line": " ".join(sys.argv), "started_unix_s": f"{time.time():.3f}"}
        try:
            for key, value in (metadata or {}).items():
                record[str(key)] = value if isinstance(value, str) else to_json_bytes(value).decode()
            with rec._lock:
                rec._writer.add_metadata("coralguide", record)
                rec._writer.flush()  # the header is on disk from the start
        except OSError as exc:
            rec._error = exc
            rec.close()
            raise RecorderError(f"{p}: cannot write the run log ({exc.strerror or exc}); choose another place with free space") from None
        except BaseException:
            rec._error = RecorderError("metadata")
            rec.close()
            raise
        return rec

    # -- channels -------------------------------------------------------------------
    def _channel(self, topic: str, encoding: str, schema: SchemaSpec | None, group: ChunkGroup,
                 metadata: dict[str, str] | None = None) -> tuple[int, list[Any]]:  # fmt: skip
        found = self._channels.get(topic)
        if found is None:
            spec = ChannelSpec(topic, encoding, schema, metadata or {}, group)
            handle = self._writer.add_channel(spec)
            found = (handle, [(sink, sink.add_channel(spec)) for sink in self._sinks])
            self._channels[topic] = found
        return found

    def _emit(self, channel: tuple[int, list[Any]], log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        handle, sinks = channel
        self._writer.add_message(handle, log_time_ns, publish_time_ns, data)
        for sink, sink_handle in sinks:
            if sink_handle is not None:
                sink.write(sink_handle, log_time_ns, publish_time_ns, data)
        self.messages_written += 1
        self._pending = True

    def _foxglove(self, topic: str, message_class: type, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        channel = self._channel(topic, "protobuf", foxglove_schema(message_class), ChunkGroup.SCENE)
        self._emit(channel, log_time_ns, publish_time_ns or log_time_ns, data)

    # -- the contract ---------------------------------------------------------------
    def write_plan(self, plan: dict[str, Any], log_time_ns: int, plan_id: int = 0) -> None:
        """The plan file's dict; again after each replan with ``plan_id`` + 1."""
        from coralguide.planfile import to_json_safe

        data = to_json_bytes({"plan_id": int(plan_id), "plan": to_json_safe(plan)})
        with self._lock:
            self._check()
            origin = plan.get("origin") or {}
            if all(_finite(origin.get(k)) for k in ("lat_deg", "lon_deg", "alt_m")):
                self._origin = GeoPoint(float(origin["lat_deg"]), float(origin["lon_deg"]), float(origin["alt_m"]))
            self._emit(self._channel(PLAN_TOPIC, "json", PLAN_SCHEMA, ChunkGroup.MISSION), log_time_ns, log_time_ns, data)
            self._foxglove(SCENE_WORLD_TOPIC, scene.SceneUpdate, log_time_ns, scene.world_scene(log_time_ns, plan))
            self._foxglove(SCENE_PLAN_TOPIC, scene.SceneUpdate, log_time_ns, scene.plan_scene(log_time_ns, plan, int(plan_id)))
            self._after_write()

    def write_mavlink(self, vehicle: str, direction: str, raw: bytes, log_time_ns: int, msg: Any = None) -> None:
        """One MAVLink frame exactly as on the wire; ``msg``: its pymavlink decoding, if
        the caller has it (else the recorder decodes the frame)."""
        key = (vehicle, direction)
        decoder = self._decoders.get(key)
        if decoder is None:
            check_vehicle(vehicle)
            check_direction(direction)
        if msg is None:
            msg = decoder.decode(raw)  # type: ignore[union-attr]
        elif not mavlink_codec.is_decoded(msg):
            msg = None
        publish = mavlink_codec.vehicle_time_ns(msg) if msg is not None else None
        with self._lock:
            self._check()
            raw_channel = self._raw_channels.get(key)
            if raw_channel is None:
                raw_channel = self._raw_channels[key] = self._channel(
                    raw_topic(vehicle, direction), RAW_ENCODING, None, ChunkGroup.RAW,
                    {"vehicle": vehicle, "direction": direction, "content": "MAVLink frames as on the wire"})  # fmt: skip
            self._emit(raw_channel, log_time_ns, publish or log_time_ns, raw if type(raw) is bytes else bytes(raw))
            if msg is None:
                self.undecodable_frames += 1
            else:
                msg_type = msg.get_type()
                channel = self._decoded_channels.get((key, msg_type))
                if channel is None:
                    channel = self._decoded_channels[(key, msg_type)] = self._channel(
                        decoded_topic(vehicle, direction, msg_type), "json", mavlink_schema(type(msg)), group_of_decoded(msg_type),
                        {"vehicle": vehicle, "direction": direction, "msgid": str(msg.get_msgId())})  # fmt: skip
                self._emit(channel, log_time_ns, publish or log_time_ns, mavlink_codec.message_json(msg))
                if direction == "rx" and msg_type in _DERIVED:
                    self._derived(vehicle, msg_type, msg, log_time_ns)
            self._after_write()

    def _derived(self, vehicle: str, msg_type: str, msg: Any, log_time_ns: int) -> None:
        """Foxglove views of telemetry: ground truth poses, the boat's location fix."""
        if msg_type == _SIM_STATE and self._origin is not None:
            from coralguide.geodesy import geodetic_to_plan_exact

            lat, lon, alt = mavlink_codec.sim_state_geodetic(msg)
            n, e, d = geodetic_to_plan_exact(lat, lon, alt, self._origin)[0]
            self._foxglove(truth_pose_topic(vehicle), scene.PoseInFrame, log_time_ns,
                           scene.pose_in_frame(log_time_ns, (float(n), float(e), float(d)), float(msg.yaw)))  # fmt: skip
        elif msg_type == "GLOBAL_POSITION_INT" and vehicle == "asv":
            self._foxglove(LOCATION_TOPIC, scene.LocationFix, log_time_ns,
                           scene.location_fix(log_time_ns, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, body_frame(vehicle)))  # fmt: skip

    def write_state(self, snapshot: dict[str, Any], log_time_ns: int) -> None:
        """A ``/mission/state`` snapshot (docs/formats.md, "Mission state")."""
        data = to_json_bytes(snapshot)
        vt = snapshot.get("vehicle_time_s")
        publish = int(vt * 1e9) if _finite(vt) and vt >= 0 else log_time_ns
        with self._lock:
            self._check()
            self._emit(self._channel(STATE_TOPIC, "json", STATE_SCHEMA, ChunkGroup.MISSION), log_time_ns, publish, data)
            transforms = {}
            for v, entry in (snapshot.get("vehicles") or {}).items():
                if v not in VEHICLES or not isinstance(entry, dict):
                    continue
                est = entry.get("estimate") or {}
                p = _vec3(est.get("position_ned"))
                if p is not None:
                    yaw = est.get("yaw_rad") if _finite(est.get("yaw_rad")) else None
                    transforms[body_frame(v)] = (p, yaw)
                    self._foxglove(pose_topic(v), scene.PoseInFrame, log_time_ns, scene.pose_in_frame(log_time_ns, p, yaw), publish)
                planned = _vec3((entry.get("plan") or {}).get("position_ned"))
                if planned is not None:
                    self._foxglove(plan_pose_topic(v), scene.PoseInFrame, log_time_ns, scene.pose_in_frame(log_time_ns, planned, None), publish)
            self._foxglove(TF_TOPIC, scene.FrameTransforms, log_time_ns, scene.frame_transforms(log_time_ns, transforms), publish)
            tether = snapshot.get("tether") or {}
            points = tether.get("points_ned") if isinstance(tether, dict) else None
            if isinstance(points, list) and len(points) >= 2 and all(_vec3(p) for p in points):
                ratio = tether.get("ratio") if _finite(tether.get("ratio")) else None
                self._foxglove(SCENE_TETHER_TOPIC, scene.SceneUpdate, log_time_ns, scene.tether_scene(log_time_ns, points, ratio), publish)
            self._after_write()

    def write_event(self, event: dict[str, Any], log_time_ns: int) -> None:
        """A ``/mission/events`` event (docs/formats.md, "Mission events"); also a foxglove.Log entry."""
        data = to_json_bytes(event)
        vt = event.get("vehicle_time_s")
        publish = int(vt * 1e9) if _finite(vt) and vt >= 0 else log_time_ns
        with self._lock:
            self._check()
            self._emit(self._channel(EVENTS_TOPIC, "json", EVENT_SCHEMA, ChunkGroup.MISSION), log_time_ns, publish, data)
            self._foxglove(LOG_TOPIC, scene.Log, log_time_ns, scene.log_entry(log_time_ns, event), publish)
            self._after_write()

    def write_parameters(self, vehicle: str, parameters: dict[str, Any]) -> None:
        """Parameters read at preflight: a metadata record ``parameters/{vehicle}``."""
        check_vehicle(vehicle)
        record = {str(k): (repr(float(v)) if isinstance(v, float) else str(v)) for k, v in parameters.items()}
        with self._lock:
            self._check()
            self._writer.add_metadata(f"parameters/{vehicle}", record)
            self._pending = True

    # -- flushing and closing -------------------------------------------------------
    def _check(self) -> None:
        if self._error is not None:
            raise RecorderError(f"{self.path}: the log cannot be written ({self._error}); the run goes on unrecorded") from self._error
        if self._closed:
            raise RecorderError(f"{self.path}: the recorder is closed")

    def _after_write(self) -> None:
        if self._clock() - self._last_flush >= self._interval_s:
            self._flush_locked()

    def _flush_locked(self) -> None:
        try:
            if self._pending:
                self._writer.flush()
                self._pending = False
        except BaseException as exc:
            self._error = exc
            raise
        finally:
            self._last_flush = self._clock()

    def _flush_loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                wait = self._interval_s - (self._clock() - self._last_flush)
                if wait <= 0 and not self._closed and self._error is None:
                    try:
                        self._flush_locked()
                    except BaseException:  # kept in self._error, raised at the next call
                        pass
                    wait = self._interval_s
            self._stop.wait(max(wait, 0.01))

    def flush(self) -> None:
        """Close the open chunks and hand everything to the operating system now."""
        with self._lock:
            self._check()
            self._flush_locked()

    def close(self) -> None:
        """Write the summary and close the file; idempotent."""
        self._stop.set()
        if self._flusher.is_alive() and self._flusher is not threading.current_thread():
            self._flusher.join(timeout=5.0)
        with self._lock:
            if self._closed:
                return
            self._closed = True
            failed = self._error
            try:
                if failed is None:
                    self._writer.finish()
            except OSError as exc:
                failed = exc
                raise RecorderError(f"{self.path}: the log could not be finished ({exc.strerror or exc}); "
                                    "what was flushed before is readable") from None  # fmt: skip
            finally:
                try:
                    self._stream.close()
                except OSError:
                    if failed is None:
                        raise

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
