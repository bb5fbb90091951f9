"""A tiny HTTP server on 127.0.0.1 (port 0) answering recorded Underwater GPS responses."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

DATA = Path(__file__).parent / "data" / "ugps"

# path -> fixture file, as a topside with a Locator A1 and a GPS fix answers
DEFAULT_ROUTES = {
    ("GET", "/api/"): "api.json",
    ("GET", "/api/v1/about"): "about.json",
    ("GET", "/api/v1/position/global"): "position_global.json",
    ("GET", "/api/v1/position/master"): "position_master.json",
    ("GET", "/api/v1/position/acoustic/filtered"): "position_acoustic_filtered.json",
    ("GET", "/api/v1/position/acoustic/raw"): "position_acoustic_raw.json",
    ("PUT", "/api/v1/external/depth"): "operation_response.json",
    ("PUT", "/api/v1/external/orientation"): "operation_response.json",
}


def fixture(name: str) -> dict:
    return json.loads((DATA / name).read_text())


class FixtureServer:
    """``routes[(method, path)]``: a fixture file name, a dict (sent as JSON), raw bytes, or an
    int (that HTTP status). ``delay_s[path]``: wait before answering. ``received``: the
    (method, path, JSON body) of every request."""

    def __init__(self) -> None:
        self.routes: dict[tuple[str, str], object] = dict(DEFAULT_ROUTES)
        self.delay_s: dict[str, float] = {}
        self.received: list[tuple[str, str, object]] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:
                pass

            def _answer(self, method: str) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                body = json.loads(self.rfile.read(length)) if length else None
                server.received.append((method, self.path, body))
                time.sleep(server.delay_s.get(self.path, 0.0))
                route = server.routes.get((method, self.path), 404)
                if isinstance(route, int):
                    self.send_error(route)
                    return
                if isinstance(route, str):
                    data = (DATA / route).read_bytes()
                elif isinstance(route, bytes):
                    data = route
                else:
                    data = json.dumps(route).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:  # noqa: N802
                self._answer("GET")

            def do_PUT(self) -> None:  # noqa: N802
                self._answer("PUT")

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self._thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)

    def __enter__(self) -> "FixtureServer":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(5.0)
