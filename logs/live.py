"""The live view: the recorder's channels served to the Foxglove app as they are written.

A :class:`LiveServer` is a Foxglove WebSocket server (the ``foxglove-sdk`` package's,
protocol ``foxglove.sdk.v1``) with a context of its own, so it serves only what the
recorder tees into it::

    with LiveServer(port=8765) as live, RunRecorder.open(path, meta, live=live) as rec:
        ...   # Foxglove: "Open connection" -> ws://127.0.0.1:8765

It binds to 127.0.0.1 unless told otherwise. Every channel is served except the raw
MAVLink bytes (schemaless, which no Foxglove panel can show; their decoded form is
served). Sending never blocks the recorder: each client has a bounded backlog and the
oldest messages are dropped for a slow client. Topics written once per plan (the plan,
the world's and the plan's scenes) are latched: a client that subscribes later gets
the last message at once.
"""

from __future__ import annotations

import threading
from typing import Any

from logs.channels import ChannelSpec
from logs.topics import PLAN_TOPIC, SCENE_PLAN_TOPIC, SCENE_WORLD_TOPIC

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
LATCHED_TOPICS = frozenset({PLAN_TOPIC, SCENE_WORLD_TOPIC, SCENE_PLAN_TOPIC})


class LiveServerError(RuntimeError):
    """The server could not start (e.g. the port is taken); the message says what to change."""


def parse_endpoint(text: str | None) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or None/"" (the default 127.0.0.1:8765)."""
    if not text:
        return DEFAULT_HOST, DEFAULT_PORT
    host, _, port = text.rpartition(":") if ":" in text else ("", "", text)
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f"--foxglove {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8765") from None
    if not 0 <= number <= 65535:
        raise ValueError(f"--foxglove {text!r}: port must be 0-65535")
    return host.strip("[]") or DEFAULT_HOST, number


class LiveServer:
    """A Foxglove WebSocket server fed by a :class:`logs.recorder.RunRecorder` (a ``Sink``).

    ``port=0`` picks a free port (read it back from :attr:`port`).
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, name: str = "CoralGuide",
                 backlog_messages: int = 1024) -> None:  # fmt: skip
        import foxglove
        from foxglove.websocket import ServerListener

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._latched: dict[str, tuple[Any, bytes, int]] = {}  # topic -> (channel, last message, its log time)
        self._lock = threading.Lock()
        server = self

        class _Listener(ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                server._replay(channel.topic)

        try:
            self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context,
                                                 message_backlog_size=backlog_messages, server_listener=_Listener())  # fmt: skip
        except Exception as exc:  # the SDK raises its own RuntimeError types
            raise LiveServerError(f"cannot serve the live view on {host}:{port} ({exc}); pick another --foxglove HOST:PORT") from None
        self.host = host
        self._channels: list[Any] = []
        self._closed = False

    @property
    def port(self) -> int:
        return int(self._server.port)

    @property
    def url(self) -> str:
        """The address to give Foxglove's "Open connection" dialog."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def add_channel(self, spec: ChannelSpec) -> Any:
        """Advertise a channel to clients; None for schemaless channels (not served)."""
        if spec.schema is None or self._closed:
            return None
        fg = self._foxglove
        schema = fg.Schema(name=spec.schema.name, encoding=spec.schema.encoding, data=spec.schema.data)
        channel = fg.Channel(spec.topic, schema=schema, message_encoding=spec.message_encoding, context=self._context,
                             metadata=dict(spec.metadata))  # fmt: skip
        self._channels.append(channel)
        return channel

    def write(self, handle: Any, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        if self._closed:
            return
        topic = handle.topic()
        if topic in LATCHED_TOPICS:
            with self._lock:
                self._latched[topic] = (handle, data, log_time_ns)
        handle.log(data, log_time=log_time_ns)

    def _replay(self, topic: str) -> None:
        """A client subscribed: send it (and the others, harmlessly) the last latched message."""
        with self._lock:
            latched = self._latched.get(topic)
        if latched is not None and not self._closed:
            channel, data, log_time_ns = latched
            channel.log(data, log_time=log_time_ns)

    def close(self) -> None:
        """Stop serving; idempotent."""
        if self._closed:
            return
        self._closed = True
        for channel in self._channels:
            channel.close()
        self._server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
