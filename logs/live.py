"""The live view: the recorder's channels served to the Foxglove app as they are written.

A :class:`LiveServer` is a Foxglove WebSocket server (the ``foxglove-sdk`` package's,
protocol ``foxglove.sdk.v1``) with a context of its own, so it serves only what the
recorder tees into it::

    with LiveServer(port=8765) as live, RunRecorder.open(path, meta, live=live) as rec:
        ...   # Foxglove: "Open connection" -> ws://127.0.0.1:8765

It binds to 127.0.0.1 unless told otherwise. Every channel is served except the raw
MAVLink bytes (schemaless, which no Foxglove panel can show; their decoded form is
served). Sending never blocks the recorder: each client has a bounded backlog and the
oldest messages are dropped for a slow client.
"""

from __future__ import annotations

from typing import Any

from logs.channels import ChannelSpec

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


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

        self._foxglove = foxglove
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context,
                                                 message_backlog_size=backlog_messages)  # fmt: skip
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
        if not self._closed:
            handle.log(data, log_time=log_time_ns)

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
