"""The Water Linked DVL A50 TCP JSON API (json_v3.x): typed messages, parsing and commands.

No sockets here: ``parse_message`` turns one received line into a typed message or raises
``ProtocolError`` saying which field is wrong; ``encode_command`` makes the line to send.
The client that owns a socket is ``hardware.dvl_a50``.

Protocol facts (waterlinked/docs ``docs/dvl/dvl-json-protocol.md``, ``axes.md``,
``dead-reckoning.md``; project reference section 5.2):

- newline-delimited JSON on TCP port 16171; formats json_v3, json_v3.1, json_v3.2 (water
  tracking, ``tracking_mode``), json_v3.3 (``get_version_info``, time API);
- velocity-and-transducer report, ``type`` "velocity" ("velocity_water" in water tracking),
  2-15 Hz: velocities in the *vehicle frame* (the DVL body frame x forward = LED side,
  y right, z down, turned by ``mounting_rotation_offset``), ``fom`` m/s, ``covariance``
  (m/s)^2, ``altitude`` m along z, four transducers (ids 0-3), ``velocity_valid`` (bottom
  lock), ``status`` bit 0 = high temperature, ``time_of_validity`` / ``time_of_transmission``
  Unix microseconds, ``time`` ms since the previous report;
- dead-reckoning report, ``type`` "position_local", ~5 Hz: ``ts`` Unix seconds, ``x, y, z`` m
  in the vehicle frame at the last reset (z down), ``std`` m, ``roll, pitch, yaw`` degrees,
  ``status`` 0 ok / 1 issue;
- commands ``{"command": NAME, "parameters": {...}}``, answered by
  ``{"response_to", "success", "error_message", "result", "format", "type": "response"}``.

Reports older than json_v3 lack ``covariance`` and the timestamps; those fields are optional
here. Unknown fields are kept in ``extra``; an unknown ``type`` parses as ``UnknownMessage``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Union

import numpy as np

VELOCITY_TYPES = ("velocity", "velocity_water")
DEAD_RECKONING_TYPE = "position_local"
RESPONSE_TYPE = "response"
INVALID_ALTITUDE_M = -1.0  # what the device reports without bottom lock
HIGH_TEMPERATURE_BIT = 0x01

# Commands of the A50/A125 TCP JSON API (json_v3.3 adds the version and time commands).
COMMANDS = frozenset({
    "reset_dead_reckoning", "calibrate_gyro", "trigger_ping", "get_config", "set_config",
    "get_version_info", "set_time_ntp", "get_time_ntp", "set_time_manual", "get_time_status",
    "force_sync_ntp",
})

_VELOCITY_FIELDS = frozenset({
    "time", "vx", "vy", "vz", "fom", "covariance", "altitude", "transducers", "velocity_valid",
    "status", "time_of_validity", "time_of_transmission", "tracking_mode", "format", "type",
})
_DR_FIELDS = frozenset({"ts", "x", "y", "z", "std", "roll", "pitch", "yaw", "type", "status", "format"})
_RESPONSE_FIELDS = frozenset({"response_to", "success", "error_message", "result", "format", "type"})


class ProtocolError(ValueError):
    """A line that is not a valid DVL message; the text names the message kind and field."""


@dataclass(frozen=True, slots=True)
class Transducer:
    """One acoustic beam. ``id`` 0-3 (mechanical drawings number them 1-4).

    ``velocity_m_s`` along the beam; ``distance_m`` to the reflecting surface along the beam
    (-1 when invalid); ``rssi_dbm`` received signal strength; ``nsd_dbm`` noise spectral density.
    """

    id: int
    velocity_m_s: float
    distance_m: float
    rssi_dbm: float
    nsd_dbm: float
    beam_valid: bool


@dataclass(frozen=True, slots=True)
class VelocityReport:
    """A velocity-and-transducer report.

    ``velocity_frd_m_s``: (x forward, y right, z down) m/s in the DVL's vehicle frame (its body
    frame turned by ``mounting_rotation_offset``); meaningful only when ``velocity_valid``.
    ``fom_m_s``: figure of merit (an accuracy estimate of the velocities, m/s).
    ``covariance_m2_s2``: 3x3 velocity covariance, or None when the report has none (json_v2).
    ``altitude_m``: distance to the bottom along z; -1 without lock.
    ``time_since_last_ms``: ms since the previous velocity report, as the device counts it.
    ``time_of_validity_us`` / ``time_of_transmission_us``: Unix microseconds (centre of ping /
    just before sending), None when absent.
    ``tracking_mode``: "bottom" or "water" (from the field, else from ``type``).
    ``received_s``: the receiving client's clock when the line arrived (None when parsed alone).
    ``extra``: fields this parser does not know, as received.
    """

    velocity_frd_m_s: tuple[float, float, float]
    fom_m_s: float
    covariance_m2_s2: tuple[tuple[float, float, float], ...] | None
    altitude_m: float
    velocity_valid: bool
    transducers: tuple[Transducer, ...]
    time_since_last_ms: float | None
    status: int
    time_of_validity_us: int | None
    time_of_transmission_us: int | None
    tracking_mode: str
    format: str
    type: str
    received_s: float | None = None
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def high_temperature(self) -> bool:
        """Status bit 0: the DVL will soon enter thermal shutdown."""
        return bool(self.status & HIGH_TEMPERATURE_BIT)

    @property
    def altitude_valid(self) -> bool:
        return self.velocity_valid and self.altitude_m >= 0.0 and self.tracking_mode == "bottom"

    def covariance_matrix(self) -> np.ndarray:
        """(3, 3) velocity covariance in (m/s)^2: the reported one, else fom^2 * I."""
        if self.covariance_m2_s2 is not None:
            return np.array(self.covariance_m2_s2, dtype=float)
        return np.eye(3) * self.fom_m_s**2


@dataclass(frozen=True, slots=True)
class DeadReckoningReport:
    """A dead-reckoning ("position_local") report from the DVL's own filter.

    ``position_frd_m``: (x, y, z down) m in the vehicle frame as it was at the last reset.
    ``std_m``: position standard deviation (figure of merit). Angles in degrees, as sent,
    relative to the attitude at the last reset; ``*_rad`` properties convert.
    ``ts_s``: the device's time stamp, Unix seconds. ``status``: 0 ok, 1 an issue.
    """

    ts_s: float
    position_frd_m: tuple[float, float, float]
    std_m: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    status: int
    format: str
    type: str = DEAD_RECKONING_TYPE
    received_s: float | None = None
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def valid(self) -> bool:
        return self.status == 0

    @property
    def attitude_rad(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) in radians."""
        return (math.radians(self.roll_deg), math.radians(self.pitch_deg), math.radians(self.yaw_deg))


@dataclass(frozen=True, slots=True)
class CommandResponse:
    """The device's answer to a command: ``result`` is the command's payload (None for most)."""

    response_to: str
    success: bool
    error_message: str
    result: Any
    format: str
    received_s: float | None = None


@dataclass(frozen=True, slots=True)
class UnknownMessage:
    """A well-formed JSON object of a type this parser does not know (kept, not an error)."""

    type: str | None
    fields: Mapping[str, Any]
    received_s: float | None = None


Message = Union[VelocityReport, DeadReckoningReport, CommandResponse, UnknownMessage]


@dataclass(frozen=True, slots=True)
class DvlA50Config:
    """The device configuration as ``get_config`` returns it (units in the names).

    ``mounting_rotation_offset_deg``: clockwise angle from vehicle forward to DVL forward.
    ``range_mode``: "auto", "=a", "a<=b" (a, b in 0..4) or "wt" (water tracking, json_v3.2+).
    """

    speed_of_sound_m_s: float
    mounting_rotation_offset_deg: float
    acoustic_enabled: bool
    dark_mode_enabled: bool
    range_mode: str
    periodic_cycling_enabled: bool
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


# set_config parameter -> (python type check, description of the allowed values)
CONFIG_PARAMETERS: Mapping[str, str] = MappingProxyType({
    "speed_of_sound": "a number from 1000 to 2000 (m/s)",
    "mounting_rotation_offset": "a number from 0 to 360 (degrees)",
    "acoustic_enabled": "true or false",
    "dark_mode_enabled": "true or false",
    "range_mode": "a string: 'auto', '=a', 'a<=b' (a, b in 0..4) or 'wt'",
    "periodic_cycling_enabled": "true or false",
})


# ---------------------------------------------------------------------------- parsing


def parse_message(line: bytes | str, *, received_s: float | None = None) -> Message:
    """Parse one line (without or with its newline) into a typed message.

    Raises ProtocolError for anything that is not a JSON object or has a known ``type`` with
    a missing or ill-typed field.
    """
    if isinstance(line, (bytes, bytearray)):
        try:
            text = bytes(line).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ProtocolError(f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    else:
        text = line
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except (json.JSONDecodeError, ValueError, RecursionError) as exc:
        raise ProtocolError(f"not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ProtocolError(f"expected a JSON object, got {type(data).__name__}")
    kind = data.get("type")
    if kind in VELOCITY_TYPES:
        return _velocity(data, received_s)
    if kind == DEAD_RECKONING_TYPE:
        return _dead_reckoning(data, received_s)
    if kind == RESPONSE_TYPE or ("response_to" in data and kind is None):
        return _response(data, received_s)
    if kind is not None and not isinstance(kind, str):
        raise ProtocolError(f"field 'type' must be a string, got {kind!r}")
    return UnknownMessage(kind, MappingProxyType(dict(data)), received_s)


def parse_config(result: Any) -> DvlA50Config:
    """The ``result`` of a ``get_config`` response as a DvlA50Config."""
    if not isinstance(result, dict):
        raise ProtocolError(f"get_config result must be an object, got {result!r}")
    where = "get_config result"
    return DvlA50Config(
        speed_of_sound_m_s=_number(result, "speed_of_sound", where),
        mounting_rotation_offset_deg=_number(result, "mounting_rotation_offset", where),
        acoustic_enabled=_bool(result, "acoustic_enabled", where),
        dark_mode_enabled=_bool(result, "dark_mode_enabled", where),
        range_mode=_string(result, "range_mode", where),
        periodic_cycling_enabled=_bool(result, "periodic_cycling_enabled", where),
        extra=_extra(result, set(CONFIG_PARAMETERS)),
    )


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not valid JSON")


def _velocity(d: dict[str, Any], received_s: float | None) -> VelocityReport:
    where = f"{d['type']} report"
    kind = d["type"]
    tracking = d.get("tracking_mode")
    if tracking is None:
        tracking = "water" if kind == "velocity_water" else "bottom"
    elif tracking not in ("bottom", "water"):
        raise ProtocolError(f"{where}: field 'tracking_mode' must be 'bottom' or 'water', got {tracking!r}")
    covariance = d.get("covariance")
    return VelocityReport(
        velocity_frd_m_s=(_number(d, "vx", where), _number(d, "vy", where), _number(d, "vz", where)),
        fom_m_s=_number(d, "fom", where),
        covariance_m2_s2=None if covariance is None else _matrix3(covariance, where),
        altitude_m=_number(d, "altitude", where),
        velocity_valid=_bool(d, "velocity_valid", where),
        transducers=_transducers(d.get("transducers", []), where),
        time_since_last_ms=_number(d, "time", where) if d.get("time") is not None else None,
        status=_integer(d, "status", where) if d.get("status") is not None else 0,
        time_of_validity_us=_integer(d, "time_of_validity", where) if d.get("time_of_validity") is not None else None,
        time_of_transmission_us=(
            _integer(d, "time_of_transmission", where) if d.get("time_of_transmission") is not None else None
        ),
        tracking_mode=tracking,
        format=_string(d, "format", where) if "format" in d else "",
        type=kind,
        received_s=received_s,
        extra=_extra(d, _VELOCITY_FIELDS),
    )


def _dead_reckoning(d: dict[str, Any], received_s: float | None) -> DeadReckoningReport:
    where = "position_local report"
    return DeadReckoningReport(
        ts_s=_number(d, "ts", where),
        position_frd_m=(_number(d, "x", where), _number(d, "y", where), _number(d, "z", where)),
        std_m=_number(d, "std", where),
        roll_deg=_number(d, "roll", where),
        pitch_deg=_number(d, "pitch", where),
        yaw_deg=_number(d, "yaw", where),
        status=_integer(d, "status", where) if d.get("status") is not None else 0,
        format=_string(d, "format", where) if "format" in d else "",
        received_s=received_s,
        extra=_extra(d, _DR_FIELDS),
    )


def _response(d: dict[str, Any], received_s: float | None) -> CommandResponse:
    where = "response"
    message = d.get("error_message", "")
    if message is None:
        message = ""
    if not isinstance(message, str):
        raise ProtocolError(f"{where}: field 'error_message' must be a string, got {message!r}")
    return CommandResponse(
        response_to=_string(d, "response_to", where),
        success=_bool(d, "success", where),
        error_message=message,
        result=d.get("result"),
        format=_string(d, "format", where) if "format" in d else "",
        received_s=received_s,
    )


def _extra(d: dict[str, Any], known: set[str] | frozenset[str]) -> Mapping[str, Any]:
    return MappingProxyType({k: v for k, v in d.items() if k not in known})


def _missing(where: str, key: str) -> ProtocolError:
    return ProtocolError(f"{where}: field {key!r} is missing")


def _number(d: dict[str, Any], key: str, where: str) -> float:
    if key not in d:
        raise _missing(where, key)
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ProtocolError(f"{where}: field {key!r} must be a finite number, got {value!r:.60}")
    return float(value)


def _integer(d: dict[str, Any], key: str, where: str) -> int:
    value = _number(d, key, where)
    if not value.is_integer():
        raise ProtocolError(f"{where}: field {key!r} must be an integer, got {d[key]!r}")
    return int(d[key]) if isinstance(d[key], int) else int(value)


def _bool(d: dict[str, Any], key: str, where: str) -> bool:
    if key not in d:
        raise _missing(where, key)
    value = d[key]
    if not isinstance(value, bool):
        raise ProtocolError(f"{where}: field {key!r} must be true or false, got {value!r:.60}")
    return value


def _string(d: dict[str, Any], key: str, where: str) -> str:
    if key not in d:
        raise _missing(where, key)
    value = d[key]
    if not isinstance(value, str):
        raise ProtocolError(f"{where}: field {key!r} must be a string, got {value!r:.60}")
    return value


def _matrix3(value: Any, where: str) -> tuple[tuple[float, float, float], ...]:
    ok = isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) and len(r) == 3 for r in value)
    if ok:
        rows = tuple(tuple(_number({"v": x}, "v", where) for x in row) for row in value)
        return rows  # type: ignore[return-value]
    raise ProtocolError(f"{where}: field 'covariance' must be a 3x3 array of numbers, got {value!r:.80}")


_TRANSDUCER_KEYS = ("id", "velocity", "distance", "rssi", "nsd", "beam_valid")


def _transducers(value: Any, where: str) -> tuple[Transducer, ...]:
    if not isinstance(value, list):
        raise ProtocolError(f"{where}: field 'transducers' must be a list, got {value!r:.60}")
    out = []
    for i, item in enumerate(value):
        at = f"{where} transducers[{i}]"
        if isinstance(item, list) and len(item) == len(_TRANSDUCER_KEYS):  # the table's list form
            item = dict(zip(_TRANSDUCER_KEYS, item))
        if not isinstance(item, dict):
            raise ProtocolError(f"{at}: must be an object with {', '.join(_TRANSDUCER_KEYS)}")
        out.append(Transducer(
            id=_integer(item, "id", at),
            velocity_m_s=_number(item, "velocity", at),
            distance_m=_number(item, "distance", at),
            rssi_dbm=_number(item, "rssi", at),
            nsd_dbm=_number(item, "nsd", at),
            beam_valid=_bool(item, "beam_valid", at),
        ))
    return tuple(out)


# ---------------------------------------------------------------------------- commands


def validate_config_parameters(parameters: Mapping[str, Any]) -> None:
    """Raise ValueError naming the parameter and its allowed values when ``parameters``
    (set_config's protocol names) has an unknown name or a value out of range."""
    if not parameters:
        raise ValueError(f"set_config needs at least one parameter; known: {', '.join(CONFIG_PARAMETERS)}")
    for name, value in parameters.items():
        if name not in CONFIG_PARAMETERS:
            raise ValueError(f"unknown DVL parameter {name!r}; known: {', '.join(CONFIG_PARAMETERS)}")
        allowed = CONFIG_PARAMETERS[name]
        if name in ("speed_of_sound", "mounting_rotation_offset"):
            low, high = (1000.0, 2000.0) if name == "speed_of_sound" else (0.0, 360.0)
            ok = (not isinstance(value, bool) and isinstance(value, (int, float))
                  and math.isfinite(value) and low <= value <= high)
        elif name == "range_mode":
            ok = isinstance(value, str) and bool(value)
        else:
            ok = isinstance(value, bool)
        if not ok:
            raise ValueError(f"DVL parameter {name} must be {allowed}, got {value!r}")


def encode_command(command: str, parameters: Mapping[str, Any] | None = None) -> bytes:
    """The line (with its newline) that sends ``command`` with optional ``parameters``."""
    if command not in COMMANDS:
        raise ValueError(f"unknown DVL command {command!r}; known: {', '.join(sorted(COMMANDS))}")
    message: dict[str, Any] = {"command": command}
    if parameters is not None:
        message["parameters"] = dict(parameters)
    return (json.dumps(message, allow_nan=False, separators=(",", ":")) + "\n").encode("utf-8")
