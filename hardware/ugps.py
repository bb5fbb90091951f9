"""A client for the Water Linked Underwater GPS (G2) HTTP JSON API, on the standard library.

    client = UgpsClient("http://192.168.2.94", timeout_s=1.0)
    client.about()                             # checks the API version; UgpsError if unreadable
    client.send_external_depth(4.2, 12.0)      # the Locator A1 has no depth sensor: required
    fix = client.locator_global()              # LocatorGlobal: lat/lon of the ROV's locator
    rel = client.locator_acoustic()            # LocatorRelative: x/y/z from the antenna, std

API facts (the OpenAPI description served at ``/swagger``, as vendored in
BluEye-Robotics/dotnet-waterlinked-ugps-api-client; waterlinked/examples; Water Linked's
BlueOS UGPS extension; ``docs/ugps.md`` has the details and sources):

- ``GET /api/`` -> ``{"versions": ["v1"]}``: the API versions the topside offers (firmware
  1.5 and later; before that the path does not exist). This client reads ``v1``.
- ``GET /api/v1/about``: product name and firmware version (``version``, ``version_short``).
- ``GET /api/v1/position/global`` and ``/position/master``: lat/lon (degrees), orientation
  (degrees clockwise from north, -1 no data), cog (degrees), sog (km/h), hdop, numsats,
  fix_quality (0 no data). The global position has no std of its own: the acoustic one is it.
- ``GET /api/v1/position/acoustic/filtered`` and ``/raw``: x, y, z (m) of the locator in the
  acoustic frame (x forward of the topside housing, y to its right, z depth below the sea
  surface), std (m), position_valid.
- ``PUT /api/v1/external/depth`` ``{"depth": m, "temp": C}``; ``PUT /api/v1/external/orientation``
  ``{"orientation": deg}`` (the ROV's heading, only drawn in the GUI).

Every failure is a ``UgpsError`` naming the URL, the field if one is at fault, and the fix.
Thread-safe: each call is one request and keeps no state but the URL. The requests travel by a
transport (``hardware.ugps_transport``): HTTP by default; in a virtual-time flight an in-memory one
onto the simulated topside (``hardware.ugps_memory``, URL ``memory://NAME``).
"""

from __future__ import annotations

import json
import math
import socket
import urllib.parse
from dataclasses import dataclass
from typing import Any, Mapping

from hardware.ugps_transport import MAX_BODY_BYTES, HttpTransport, UgpsTransport, UgpsTransportError

DEFAULT_URL = "http://192.168.2.94"  # Water Linked's default topside address (port 80)
SUPPORTED_API = "v1"
_MAX_BODY_BYTES = MAX_BODY_BYTES
_NO_DATA = -1.0
MEMORY_SCHEME = "memory://"  # an in-process topside (hardware.ugps_memory), not a network address


class UgpsError(Exception):
    """A UGPS request failed. ``url``: the request; ``field``: the JSON field at fault (or
    None); ``kind``: "refused", "timeout", "unreachable", "http", "json", "field", "version"."""

    def __init__(self, message: str, *, url: str, kind: str, field: str | None = None) -> None:
        super().__init__(message)
        self.url = url
        self.kind = kind
        self.field = field


@dataclass(frozen=True)
class UgpsAbout:
    """What the topside says it is. ``api_versions``: those ``GET /api/`` offers."""

    product_name: str
    version: str
    version_short: str
    chip_id: str
    api_versions: tuple[str, ...]


@dataclass(frozen=True)
class LocatorRelative:
    """The locator in the acoustic frame (``/position/acoustic/filtered`` or ``/raw``).

    ``x_m`` forward of the topside housing's 'Forward' label (the antenna aligned with it),
    ``y_m`` to its right (starboard), ``z_m`` depth below the sea surface (down positive, not
    from the antenna); ``std_m`` the device's 1-sigma accuracy of the position (m);
    ``valid`` its ``position_valid``.
    """

    x_m: float
    y_m: float
    z_m: float
    std_m: float
    valid: bool


@dataclass(frozen=True)
class LocatorGlobal:
    """The locator's global position (``/position/global``): WGS84 lat/lon in degrees.

    The topside combines the acoustic position with its own GPS and heading. ``hdop``,
    ``numsats`` and ``fix_quality`` are the topside GPS's (None where the API says -1 / 0 =
    no data); ``orientation_deg`` is the heading last sent with ``send_locator_orientation``
    (None if never). ``valid``: the API's own sign of a fix (fix_quality > 0 and hdop given,
    as the BlueOS extension reads it); whether the acoustics has one is ``LocatorRelative.valid``.
    """

    lat_deg: float
    lon_deg: float
    fix_quality: int
    hdop: float | None
    numsats: int | None
    orientation_deg: float | None
    cog_deg: float | None
    sog_m_s: float | None

    @property
    def valid(self) -> bool:
        return self.fix_quality > 0 and self.hdop is not None


@dataclass(frozen=True)
class MasterPosition:
    """The topside's own position (``/position/master``): lat/lon (degrees), heading of its
    'Forward' axis (degrees clockwise from true north; None without IMU/compass data), course
    (degrees) and speed over ground (m/s; the API gives km/h), GPS quality as ``LocatorGlobal``."""

    lat_deg: float
    lon_deg: float
    heading_deg: float | None
    cog_deg: float | None
    sog_m_s: float | None
    fix_quality: int
    hdop: float | None
    numsats: int | None

    @property
    def valid(self) -> bool:
        return self.fix_quality > 0


def normalize_url(text: str) -> str:
    """"192.168.2.94", "host:8080" or "http://host[:port]" -> "http://host[:port]" (no
    trailing slash). ValueError naming the form otherwise."""
    raw = text.strip()
    candidate = raw if "://" in raw else f"http://{raw}"
    parts = urllib.parse.urlsplit(candidate)
    try:
        parts.port  # noqa: B018 - validates the port
    except ValueError:
        parts = None  # type: ignore[assignment]
    if parts is None or parts.scheme not in ("http", "https") or not parts.hostname or parts.path not in ("", "/"):
        raise ValueError(f"--ugps {text!r}: expected http://HOST[:PORT] (the topside is {DEFAULT_URL} by default)")
    return f"{parts.scheme}://{parts.netloc}"


class UgpsClient:
    """Typed requests to one Underwater GPS topside (see the module docstring).

    ``base_url``: "http://HOST[:PORT]" (a bare host is taken as http), or with an in-memory
    ``transport`` its "memory://NAME"; ``timeout_s`` bounds each request (connect and read);
    ``transport``: how requests travel (default ``HttpTransport``, urllib).
    """

    def __init__(self, base_url: str = DEFAULT_URL, *, timeout_s: float = 1.0, transport: UgpsTransport | None = None) -> None:
        if not timeout_s > 0:
            raise ValueError("timeout_s must be positive")
        if base_url.startswith(MEMORY_SCHEME):
            if transport is None:
                raise ValueError(f"{base_url}: an in-process Underwater GPS (a virtual-time flight's); give its transport "
                                 "(hardware.ugps_memory.MemoryUgpsTransport), or the topside's http://HOST[:PORT]")
            self.base_url = base_url.rstrip("/")
        else:
            self.base_url = normalize_url(base_url)
        self.timeout_s = float(timeout_s)
        self.transport: UgpsTransport = transport if transport is not None else HttpTransport()

    # ------------------------------------------------------------------ identity

    def api_versions(self) -> tuple[str, ...]:
        """``GET /api/``: the API versions the topside offers."""
        url = self._url("/api/")
        try:
            body = self._request("GET", "/api/")
        except UgpsError as exc:
            if exc.kind == "http":
                raise UgpsError(f"{url}: {exc} -- firmware before 1.5 has no /api/ (its version is at /api/v1/version); "
                                "update the topside software to read it with this client", url=url, kind="version") from None
            raise
        versions = _field(body, "versions", url, list)
        return tuple(str(v) for v in versions)

    def about(self) -> UgpsAbout:
        """``GET /api/`` and ``/api/v1/about``. Raises UgpsError (kind "version") if the
        topside does not offer API v1, the one this client reads."""
        versions = self.api_versions()
        url = self._url("/api/")
        if SUPPORTED_API not in versions:
            raise UgpsError(f"{url}: the Underwater GPS offers API {', '.join(versions) or 'none'}; this client reads "
                            f"{SUPPORTED_API} only -- use topside software that still serves {SUPPORTED_API}, or update CoralGuide",
                            url=url, kind="version", field="versions")
        body = self._request("GET", "/api/v1/about")
        url = self._url("/api/v1/about")
        return UgpsAbout(
            product_name=str(_field(body, "product_name", url, str)),
            version=str(_field(body, "version", url, str)),
            version_short=str(_field(body, "version_short", url, str)),
            chip_id=str(body.get("chipid", "")),
            api_versions=versions,
        )

    # ------------------------------------------------------------------ positions

    def locator_global(self) -> LocatorGlobal:
        """``GET /api/v1/position/global``."""
        f = self._satellite("/api/v1/position/global")
        return LocatorGlobal(lat_deg=f["lat"], lon_deg=f["lon"], fix_quality=f["fix_quality"], hdop=f["hdop"], numsats=f["numsats"],
                             orientation_deg=f["orientation"], cog_deg=f["cog"], sog_m_s=f["sog"])

    def locator_acoustic(self, *, filtered: bool = True) -> LocatorRelative:
        """``GET /api/v1/position/acoustic/filtered`` (the device's Kalman filter) or ``/raw``."""
        path = "/api/v1/position/acoustic/" + ("filtered" if filtered else "raw")
        body, url = self._request("GET", path), self._url(path)
        valid = _field(body, "position_valid", url, bool)
        std = _number(body, "std", url)
        if std < 0:
            raise UgpsError(f"{url}: field 'std' is {std}, a negative accuracy", url=url, kind="field", field="std")
        return LocatorRelative(_number(body, "x", url), _number(body, "y", url), _number(body, "z", url), std, bool(valid))

    def master(self) -> MasterPosition:
        """``GET /api/v1/position/master``: the topside's GPS position and heading."""
        f = self._satellite("/api/v1/position/master")
        return MasterPosition(lat_deg=f["lat"], lon_deg=f["lon"], heading_deg=f["orientation"], cog_deg=f["cog"], sog_m_s=f["sog"],
                              fix_quality=f["fix_quality"], hdop=f["hdop"], numsats=f["numsats"])

    def _satellite(self, path: str) -> dict:
        """The fields the locator's and the master's answers share (the API's satellite position):
        degrees, m/s (the API's km/h converted), None for its -1 "no data"."""
        body, url = self._request("GET", path), self._url(path)
        lat, lon = _lat_lon(body, url)
        return {"lat": lat, "lon": lon, "fix_quality": int(_number(body, "fix_quality", url)), "hdop": _optional(_number(body, "hdop", url)),
                "numsats": _optional_int(_number(body, "numsats", url)), "orientation": _optional(_number(body, "orientation", url)),
                "cog": _optional(_number(body, "cog", url)), "sog": _kmh_to_m_s(_number(body, "sog", url))}

    # ------------------------------------------------------------------ inputs

    def send_external_depth(self, depth_m: float, temperature_c: float) -> None:
        """``PUT /api/v1/external/depth``: the locator's depth (m, down positive, 0-500) and the
        water temperature (C, -10..60). The Locator A1 gives no position without it."""
        depth, temp = float(depth_m), float(temperature_c)
        if not (math.isfinite(depth) and math.isfinite(temp)):
            raise ValueError(f"external depth {depth_m!r} m / temperature {temperature_c!r} C must be finite")
        # the API's documented range; a ROV at the surface can read a few cm above it
        body = self._request("PUT", "/api/v1/external/depth", {"depth": min(max(depth, 0.0), 500.0), "temp": min(max(temp, -10.0), 60.0)})
        self._check_operation(body, "/api/v1/external/depth")

    def send_locator_orientation(self, heading_deg: float) -> None:
        """``PUT /api/v1/external/orientation``: the ROV's heading (degrees clockwise from north),
        drawn in the topside's GUI only."""
        body = self._request("PUT", "/api/v1/external/orientation", {"orientation": float(heading_deg) % 360.0})
        self._check_operation(body, "/api/v1/external/orientation")

    # ------------------------------------------------------------------ http

    def _url(self, path: str) -> str:
        return self.base_url + path

    def _hint(self) -> str:
        host = urllib.parse.urlsplit(self.base_url).hostname
        return f"is the topside at {host} reachable and powered? give --ugps http://HOST[:PORT] (default {DEFAULT_URL})"

    def _request(self, method: str, path: str, payload: Mapping[str, Any] | None = None) -> Any:
        url = self._url(path)
        data = None if payload is None else json.dumps(payload).encode()
        try:
            reply = self.transport.exchange(method, url, data, self.timeout_s)
        except UgpsTransportError as exc:
            raise self._transport_error(method, url, exc.reason) from None
        if reply.status >= 300:  # what urllib raises HTTPError for (it follows redirects itself)
            reason = f"HTTP {reply.status} {reply.reason}"
            hint = ("this firmware does not serve that path: update the topside software" if reply.status == 404
                    else "see the topside's status page (Diagnostic)")
            raise UgpsError(f"{method} {url}: the Underwater GPS answered {reason}; {hint}", url=url, kind="http")
        raw = reply.body
        if len(raw) > _MAX_BODY_BYTES:
            raise UgpsError(f"{method} {url}: answer longer than {_MAX_BODY_BYTES} bytes; is this an Underwater GPS?", url=url, kind="json")
        text = raw.decode("utf-8", errors="replace")
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            raise UgpsError(f"{method} {url}: the answer is not JSON ({text[:60]!r}); is this an Underwater GPS? "
                            + self._hint(), url=url, kind="json") from None

    def _transport_error(self, method: str, url: str, reason: object) -> UgpsError:
        if isinstance(reason, (TimeoutError, socket.timeout)) or "timed out" in str(reason):
            return UgpsError(f"{method} {url}: no answer within {self.timeout_s:g} s; {self._hint()}", url=url, kind="timeout")
        if isinstance(reason, ConnectionRefusedError):
            return UgpsError(f"{method} {url}: connection refused (nothing listens there); {self._hint()}", url=url, kind="refused")
        return UgpsError(f"{method} {url}: {reason}; {self._hint()}", url=url, kind="unreachable")

    def _check_operation(self, body: Any, path: str) -> None:
        url = self._url(path)
        if isinstance(body, dict) and body.get("success") is False:
            raise UgpsError(f"PUT {url}: the Underwater GPS refused it: {body.get('error') or 'no reason given'}", url=url, kind="http")


# ---------------------------------------------------------------------- field reading


def _field(body: Any, name: str, url: str, kind: type) -> Any:
    if not isinstance(body, dict):
        raise UgpsError(f"{url}: the answer is {type(body).__name__}, not a JSON object; is this an Underwater GPS?",
                        url=url, kind="json")
    if name not in body:
        raise UgpsError(f"{url}: the answer has no field '{name}'; this client reads API {SUPPORTED_API} "
                        "(update the topside software, or report the firmware version)", url=url, kind="field", field=name)
    value = body[name]
    if kind in (int, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        raise UgpsError(f"{url}: field '{name}' is {value!r}, not a {kind.__name__}", url=url, kind="field", field=name)
    return value


def _number(body: Any, name: str, url: str) -> float:
    value = float(_field(body, name, url, float))
    if not math.isfinite(value):
        raise UgpsError(f"{url}: field '{name}' is {value}, not a finite number", url=url, kind="field", field=name)
    return value


def _lat_lon(body: Any, url: str) -> tuple[float, float]:
    lat, lon = _number(body, "lat", url), _number(body, "lon", url)
    if abs(lat) > 90.0:
        raise UgpsError(f"{url}: field 'lat' is {lat}, outside -90..90 degrees", url=url, kind="field", field="lat")
    if abs(lon) > 180.0:
        raise UgpsError(f"{url}: field 'lon' is {lon}, outside -180..180 degrees", url=url, kind="field", field="lon")
    return lat, lon


def _optional(value: float) -> float | None:
    """The API's -1 ("no data") as None."""
    return None if value == _NO_DATA else value


def _optional_int(value: float) -> int | None:
    return None if value == _NO_DATA else int(value)


def _kmh_to_m_s(value: float) -> float | None:
    return None if value == _NO_DATA else value / 3.6
