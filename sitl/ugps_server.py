"""A simulated Water Linked Underwater GPS (G2) topside: its HTTP JSON API on a real socket.

The simulator loop calls ``update(now_s, rov_ned, boat_ned, boat_yaw_rad, boat_velocity_ned)``
with its truth every step; the measurements are ``sitl.ugps_model``'s (the documented, seeded
error model). HTTP requests are answered on a thread of their own (``ThreadingHTTPServer``)
from the latest answers, so a client polling at any rate sees what the device would show
then, and changes only at the device's update instants.

The paths, status codes and bodies are ``sitl.ugps_api.UgpsApi``'s (one implementation of the
API, which a virtual-time flight reaches without a socket): this module only carries them over
HTTP.
"""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Sequence

from coralguide.geodesy import GeoPoint
from sitl.ugps_api import ABOUT, MAX_BODY_BYTES, UgpsApi
from sitl.ugps_model import UgpsErrorModel

__all__ = ["ABOUT", "DEVICE_PORT", "UgpsServer"]
DEVICE_PORT = 80  # the topside's web server (default address 192.168.2.94)


class UgpsServer:
    """The Underwater GPS API on ``host:port`` (port 0: a free one), from ``UgpsEmulation``.

    ``origin``/``seed``: the scenario's origin and the run's seed (same seed, same errors);
    ``model``: the error figures; ``antenna_plan_ne_m``/``antenna_heading_deg``: a fixed
    antenna (None: on the boat). ``api``: serve this ``UgpsApi`` instead of a new one (the
    others are then ignored). ``requests``: {path: count} served.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, origin: GeoPoint | None = None, seed: int = 0,
                 model: UgpsErrorModel | None = None, antenna_plan_ne_m: Sequence[float] | None = None,
                 antenna_heading_deg: float = 0.0, api: UgpsApi | None = None) -> None:
        if api is None:
            if origin is None:
                raise ValueError("UgpsServer: give the scenario's origin (or an api to serve)")
            api = UgpsApi(origin=origin, seed=seed, model=model, antenna_plan_ne_m=antenna_plan_ne_m,
                          antenna_heading_deg=antenna_heading_deg)
        self.api = api
        self.emulation = api.emulation
        self._httpd = ThreadingHTTPServer((host, port), _handler(api))
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.1},
                                        name="ugps-server", daemon=True)
        self._thread.start()
        self._closed = False

    @property
    def requests(self) -> dict[str, int]:
        return self.api.requests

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
        self.api.update(now_s, rov_ned, boat_ned, boat_yaw_rad, boat_velocity_ned)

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


def _handler(api: UgpsApi) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "CoralGuideUGPS/1"

        def log_message(self, *args: object) -> None:
            pass

        def _answer(self) -> None:
            length = int(self.headers.get("Content-Length") or 0)
            # At most one byte past the limit is read: enough for the API to refuse a body too long.
            body = self.rfile.read(min(length, MAX_BODY_BYTES + 1)) if length else None
            status, data = api.handle(self.command, self.path, body)
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        do_GET = do_PUT = do_POST = do_DELETE = _answer  # noqa: N815 - BaseHTTPRequestHandler's names

    return Handler
