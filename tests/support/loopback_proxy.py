"""A TCP proxy on loopback that a test can cut: a link to a vehicle that drops when told.

``LoopbackProxy(upstream_port)`` listens on a free port of 127.0.0.1 and forwards every
client to the upstream TCP server (a simulated vehicle). ``drop(seconds)`` stops forwarding
both ways for a while with the sockets left open (a radio out of range); ``close(seconds)``
closes every connection and the listening socket, and listens again on the same port after
``seconds`` (the vehicle's endpoint closed and reopened); ``inject(data)`` hands every client bytes the
vehicle never sent. Its thread stops with ``stop()``.
"""

from __future__ import annotations

import select
import socket
import threading
import time


class LoopbackProxy:
    def __init__(self, upstream_port: int, upstream_host: str = "127.0.0.1") -> None:
        self._upstream = (upstream_host, upstream_port)
        self._listener: socket.socket | None = None
        self.port = 0
        self._listen()
        self._pairs: list[tuple[socket.socket, socket.socket]] = []
        self._drop_until = 0.0
        self._closed_until = 0.0
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()  # a frame injected never lands inside one forwarded
        self._stop = threading.Event()
        self.forwarded_bytes = 0
        self._thread = threading.Thread(target=self._run, daemon=True, name="loopback-proxy")
        self._thread.start()

    @property
    def url(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"

    def _listen(self) -> None:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", self.port))
        sock.listen(4)
        sock.setblocking(False)
        self.port = sock.getsockname()[1]
        self._listener = sock

    def drop(self, seconds: float) -> None:
        self._drop_until = time.monotonic() + seconds

    def close(self, seconds: float) -> None:
        with self._lock:
            for a, b in self._pairs:
                a.close()
                b.close()
            self._pairs = []
            if self._listener is not None:
                self._listener.close()
                self._listener = None
            self._closed_until = time.monotonic() + seconds

    def inject(self, data: bytes) -> None:
        """Send ``data`` to every client as if the vehicle had sent it (a stranger on the vehicle's network)."""
        with self._lock:
            clients = [client for client, _ in self._pairs]
        for client in clients:
            try:
                with self._send_lock:
                    client.sendall(data)
            except OSError:
                pass

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.close(0)
        if self._listener is not None:
            self._listener.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                if self._listener is None and time.monotonic() >= self._closed_until:
                    self._listen()
                listener = self._listener
                sockets = [s for pair in self._pairs for s in pair]
            readable = sockets + ([listener] if listener is not None else [])
            if not readable:
                time.sleep(0.01)
                continue
            try:
                ready, _, _ = select.select(readable, [], [], 0.01)
            except (OSError, ValueError):
                continue
            for sock in ready:
                if sock is listener:
                    self._accept(listener)
                    continue
                self._pump(sock)

    def _accept(self, listener: socket.socket) -> None:
        try:
            client, _ = listener.accept()
        except OSError:
            return
        try:
            upstream = socket.create_connection(self._upstream, timeout=2)
        except OSError:
            client.close()
            return
        with self._lock:
            self._pairs.append((client, upstream))

    def _pump(self, sock: socket.socket) -> None:
        with self._lock:
            pair = next((p for p in self._pairs if sock in p), None)
        if pair is None:
            return
        other = pair[1] if sock is pair[0] else pair[0]
        try:
            data = sock.recv(65536)
        except OSError:
            data = b""
        if not data:
            with self._lock:
                if pair in self._pairs:
                    self._pairs.remove(pair)
            pair[0].close()
            pair[1].close()
            return
        if time.monotonic() < self._drop_until:
            return  # out of range: the bytes are lost
        try:
            with self._send_lock:
                other.sendall(data)
            self.forwarded_bytes += len(data)
        except OSError:
            pass
