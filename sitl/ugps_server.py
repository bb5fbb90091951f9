"""A simulated Water Linked Underwater GPS (G2) topside: its HTTP JSON API on a real socket.

The simulator loop calls ``update(now_s, rov_ned, boat_ned, boat_yaw_rad, boat_velocity_ned)``
with its truth every step; the measurements are ``sitl.ugps_model``'s (the documented, seeded
error model). HTTP requests are answered on a thread of their own (``ThreadingHTTPServer``)
from the latest answers, so a client polling at any rate sees what the device would show
then, and changes only at the device's update instants.

Paths served (as the device's OpenAPI description names them, ``docs/ugps.md``):
``GET /api/``, ``/api/v1/about``, ``/api/v1/position/global``, ``/api/v1/position/master``,
``/api/v1/position/acoustic/filtered`` and ``/raw`` (the same fix: the emulation runs no
filter of its own), ``GET``/``PUT /api/v1/external/orientation``, ``PUT /api/v1/external/depth``
(required: no recent depth, no valid fix, as with the Locator A1). Anything else is 404; a
malformed PUT is 400 with the API's ``{"success": false, "error": ...}``.
"""

from __future__ import annotations

import json
import math
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Sequence

from coralguide.geodesy import GeoPoint
from sitl.ugps_model import UgpsEmulation, UgpsErrorModel

DEVICE_PORT = 80  # the topside's web server (default address 192.168.2.94)
ABOUT = {"chipid": "0xC0A1601DE", "hardware_revision": 2, "product_id": 1, "product_name": "Underwater GPS G2 (CoralGuide simulator)",
         "variant": "simulated", "version": "2.4.0 (coralguide-sim)", "version_short": "2.4.0"}
_MAX_BODY_BYTES = 4096


class UgpsServer:
    """The Underwater GPS API on ``host:port`` (port 0: a free one), from ``UgpsEmulation``.

    ``origin``/``seed``: the scenario's origin and the run's seed (same seed, same errors);
    ``model``: the error figures; ``antenna_plan_ne_m``/``antenna_heading_deg``: a fixed
    antenna (None: on the boat). ``requests``: {path: count} served.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, origin: GeoPoint, seed: int = 0,
                 model: UgpsErrorModel | None = None, antenna_plan_ne_m: Sequence[float] | None = None,
                 antenna_heading_deg: float = 0.0) -> None:
        self.emulation = UgpsEmulation(origin, seed, model=model, antenna_plan_ne_m=antenna_plan_ne_m,
                                       antenna_heading_deg=antenna_heading_deg)
        self._lock = threading.Lock()
        self.requests: dict[str, int] = {}
        self._httpd = ThreadingHTTPServer((host, port), _handler(self))
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.1},
                                        name="ugps-server", daemon=True)
        self._thread.start()
        self._closed = False

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._httpd.server_address[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        host, port = self.address
        return f"http://{host}:{port}"

    def update(self, now_s: float, rov_ned: Sequence[float], boat_ned: Sequence[float], boat_yaw_rad: float,
               boat_velocity_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """The simulator's truth at ``now_s`` (see ``UgpsEmulation.step``)."""
        with self._lock:
            self.emulation.step(now_s, rov_ned, boat_ned, boat_yaw_rad, boat_velocity_ned)

    def close(self) -> None:
        """Stop serving (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(5.0)

    def __enter__(self) -> "UgpsServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ requests (server threads)

    def _get(self, path: str) -> dict[str, Any] | None:
        with self._lock:
            if path == "/api/":
                return {"versions": ["v1"]}
            if path == "/api/v1/about":
                return dict(ABOUT)
            answers = self.emulation.answers()
            if path == "/api/v1/position/global":
                return answers["global"]
            if path == "/api/v1/position/master":
                return answers["master"]
            if path in ("/api/v1/position/acoustic/filtered", "/api/v1/position/acoustic/raw"):
                return answers["acoustic"]
            if path == "/api/v1/external/orientation":
                o = self.emulation.orientation_deg
                return {"orientation": -1 if o is None else o}
        return None

    def _put(self, path: str, body: Any) -> tuple[int, dict[str, Any]]:
        if path == "/api/v1/external/depth":
            depth, temp = _number(body, "depth"), _number(body, "temp")
            if depth is None or temp is None or not (0.0 <= depth <= 500.0 and -10.0 <= temp <= 60.0):
                return 400, {"success": False, "error": "expected {\"depth\": 0-500 m, \"temp\": -10-60 C}"}
            with self._lock:
                self.emulation.set_external_depth(depth, temp)
            return 200, {"success": True}
        if path == "/api/v1/external/orientation":
            orientation = _number(body, "orientation")
            if orientation is None or not -1.0 <= orientation < 360.0:
                return 400, {"success": False, "error": "expected {\"orientation\": 0-359.999 degrees, or -1}"}
            with self._lock:
                self.emulation.orientation_deg = None if orientation == -1.0 else orientation
            return 200, {"success": True}
        return 404, {"success": False, "error": f"no such path {path}"}

    def _count(self, path: str) -> None:
        with self._lock:
            self.requests[path] = self.requests.get(path, 0) + 1


def _number(body: Any, name: str) -> float | None:
    value = body.get(name) if isinstance(body, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


def _handler(server: UgpsServer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "CoralGuideUGPS/1"

        def log_message(self, *args: object) -> None:
            pass

        def _send(self, status: int, body: dict[str, Any]) -> None:
            data = json.dumps(body).encode()
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def do_GET(self) -> None:  # noqa: N802
            path = self.path.split("?", 1)[0]
            server._count(path)
            body = server._get(path)
            if body is None:
                self._send(404, {"success": False, "error": f"no such path {path}"})
            else:
                self._send(200, body)

        def do_PUT(self) -> None:  # noqa: N802
            path = self.path.split("?", 1)[0]
            server._count(path)
            length = int(self.headers.get("Content-Length") or 0)
            if length > _MAX_BODY_BYTES:
                self._send(400, {"success": False, "error": "body too long"})
                return
            try:
                body = json.loads(self.rfile.read(length) or b"null")
            except json.JSONDecodeError:
                self._send(400, {"success": False, "error": "body is not JSON"})
                return
            self._send(*server._put(path, body))

    return Handler
