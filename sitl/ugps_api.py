"""The simulated Underwater GPS's API: one request in, its status and JSON body out.

``UgpsApi`` is the device's request handling, apart from any transport: ``handle(method, path,
body)`` answers one request from the emulation (``sitl.ugps_model.UgpsEmulation``) as the topside
would, with the HTTP status and the JSON bytes. Both ways of reaching the simulated topside use
it, so that the API has one implementation: ``sitl.ugps_server.UgpsServer`` (HTTP on a real
socket, the wall clock) and, in a virtual-time flight, an in-memory transport the ground station
hands each request to (``hardware.ugps_memory``, wired by ``sitl.in_process``).

Paths (as the device's OpenAPI description names them, ``docs/ugps.md``): ``GET /api/``,
``/api/v1/about``, ``/api/v1/position/global``, ``/api/v1/position/master``,
``/api/v1/position/acoustic/filtered`` and ``/raw`` (the same fix: the emulation runs no filter of
its own), ``GET``/``PUT /api/v1/external/orientation``, ``PUT /api/v1/external/depth`` (required:
no recent depth, no valid fix, as with the Locator A1). Anything else is 404; a malformed PUT
(not JSON, too long, a field missing or out of range) is 400 with the API's
``{"success": false, "error": ...}``; a method other than GET and PUT is 405.

Thread-safe: the simulator's loop steps the emulation (``update``) while requests are answered.
"""

from __future__ import annotations

import json
import math
import threading
from typing import Any, Sequence

from coralguide.geodesy import GeoPoint
from sitl.ugps_model import UgpsEmulation, UgpsErrorModel

ABOUT = {"chipid": "0xC0A1601DE", "hardware_revision": 2, "product_id": 1, "product_name": "Underwater GPS G2 (CoralGuide simulator)",
         "variant": "simulated", "version": "2.4.0 (coralguide-sim)", "version_short": "2.4.0"}
MAX_BODY_BYTES = 4096  # a request body longer than this is refused (400)
MEMORY_URL = "memory://ugps"  # what an in-process topside is called (no socket: hardware.ugps_memory reaches it)
_ACOUSTIC = ("/api/v1/position/acoustic/filtered", "/api/v1/position/acoustic/raw")


class UgpsApi:
    """The Underwater GPS of one run, answering requests (see the module docstring).

    ``origin``/``seed``: the scenario's origin and the run's seed (same seed, same errors);
    ``model``: the error figures; ``antenna_plan_ne_m``/``antenna_heading_deg``: a fixed antenna
    (None: on the boat). ``requests``: {path: count} answered. ``url``: where it is reached
    (``MEMORY_URL`` in process; ``UgpsServer`` has its own)."""

    url = MEMORY_URL

    def __init__(self, *, origin: GeoPoint, seed: int = 0, model: UgpsErrorModel | None = None,
                 antenna_plan_ne_m: Sequence[float] | None = None, antenna_heading_deg: float = 0.0) -> None:
        self.emulation = UgpsEmulation(origin, seed, model=model, antenna_plan_ne_m=antenna_plan_ne_m,
                                       antenna_heading_deg=antenna_heading_deg)
        self._lock = threading.Lock()
        self.requests: dict[str, int] = {}

    def update(self, now_s: float, rov_ned: Sequence[float], boat_ned: Sequence[float], boat_yaw_rad: float,
               boat_velocity_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """The simulator's truth at ``now_s`` (see ``UgpsEmulation.step``)."""
        with self._lock:
            self.emulation.step(now_s, rov_ned, boat_ned, boat_yaw_rad, boat_velocity_ned)

    def handle(self, method: str, path: str, body: bytes | None = None) -> tuple[int, bytes]:
        """One request: ``method`` ("GET", "PUT", ...), ``path`` (a query string is ignored), the
        request's body; the HTTP status and the JSON body of the answer."""
        status, answer = self._dispatch(method.upper(), path.split("?", 1)[0], body)
        return status, json.dumps(answer).encode()

    def close(self) -> None:
        """Nothing to close in process (``UgpsServer.close`` stops its socket)."""

    # ------------------------------------------------------------------ dispatch

    def _dispatch(self, method: str, path: str, body: bytes | None) -> tuple[int, dict[str, Any]]:
        with self._lock:
            self.requests[path] = self.requests.get(path, 0) + 1
        if method == "GET":
            answer = self._get(path)
            return (404, _no_such(path)) if answer is None else (200, answer)
        if method != "PUT":
            return 405, {"success": False, "error": f"method {method} not allowed (GET or PUT)"}
        if body is not None and len(body) > MAX_BODY_BYTES:
            return 400, {"success": False, "error": "body too long"}
        try:
            parsed = json.loads(body or b"null")
        except (json.JSONDecodeError, UnicodeDecodeError):
            return 400, {"success": False, "error": "body is not JSON"}
        return self._put(path, parsed)

    def _get(self, path: str) -> dict[str, Any] | None:
        if path == "/api/":
            return {"versions": ["v1"]}
        if path == "/api/v1/about":
            return dict(ABOUT)
        with self._lock:
            if path == "/api/v1/external/orientation":
                o = self.emulation.orientation_deg
                return {"orientation": -1 if o is None else o}
            if path not in ("/api/v1/position/global", "/api/v1/position/master", *_ACOUSTIC):
                return None
            answers = self.emulation.answers()
        if path == "/api/v1/position/global":
            return answers["global"]
        if path == "/api/v1/position/master":
            return answers["master"]
        return answers["acoustic"]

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
        return 404, _no_such(path)


def _no_such(path: str) -> dict[str, Any]:
    return {"success": False, "error": f"no such path {path}"}


def _number(body: Any, name: str) -> float | None:
    value = body.get(name) if isinstance(body, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)
