"""MAVLink frames for the log: decoding, JSON and the vehicle's own timestamp.

Decoding uses pymavlink's ArduPilot dialect (a superset of common, MAVLink 1 and 2).
"""

from __future__ import annotations

from functools import lru_cache
from operator import attrgetter
from typing import Any

import orjson

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_UNDECODABLE = ("BAD_DATA", "UNKNOWN")


class FrameDecoder:
    """Decodes single frames (one decoder per vehicle and direction: pymavlink keeps
    per-stream sequence and signing state)."""

    def __init__(self) -> None:
        self._mav = mavlink2.MAVLink(None)
        self._mav.robust_parsing = True

    def decode(self, raw: bytes) -> Any | None:
        """The decoded message of one frame, or None when it cannot be decoded."""
        try:
            msg = self._mav.decode(bytearray(raw))
        except Exception:  # pymavlink raises several types for malformed frames
            return None
        if msg is None or msg.get_type().startswith(_UNDECODABLE):
            return None
        return msg


def is_decoded(msg: Any) -> bool:
    return msg is not None and not msg.get_type().startswith(_UNDECODABLE)


def _bytes_to_list(value: Any) -> Any:
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    tolist = getattr(value, "tolist", None)  # numpy values a caller put into a message
    if tolist is not None:
        return tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-able")


@lru_cache(maxsize=None)
def _fields_of(msg_class: type) -> tuple[tuple[str, ...], Any]:
    names = tuple(msg_class.fieldnames)
    return ("mavpackettype", "_sysid", "_compid", *names), attrgetter(*names) if len(names) > 1 else (lambda m, n=names[0]: (getattr(m, n),))


def message_dict(msg: Any) -> dict[str, Any]:
    """The message's fields, with ``mavpackettype`` and the sender's ``_sysid`` / ``_compid``."""
    keys, getter = _fields_of(type(msg))
    header = msg.get_header()
    return dict(zip(keys, (msg.get_type(), header.srcSystem, header.srcComponent, *getter(msg))))


def message_json(msg: Any) -> bytes:
    """Strict JSON of a decoded message (NaN and infinities as null, byte arrays as lists)."""
    return orjson.dumps(message_dict(msg), default=_bytes_to_list, option=orjson.OPT_SERIALIZE_NUMPY)


def vehicle_time_ns(msg: Any) -> int | None:
    """The sender's timestamp in ns (``time_boot_ms`` or ``time_usec``), if the message has one."""
    t = getattr(msg, "time_boot_ms", None)
    if isinstance(t, int) and t > 0:
        return t * 1_000_000
    t = getattr(msg, "time_usec", None)
    if isinstance(t, int) and t > 0:
        return t * 1000
    return None


def sim_state_geodetic(msg: Any) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of a SIM_STATE, from the 1e-7 degree integers when
    the sender filled them (float32 degrees alone are only good to ~0.5 m)."""
    lat_int, lon_int = getattr(msg, "lat_int", 0), getattr(msg, "lon_int", 0)
    if lat_int or lon_int:
        return lat_int * 1e-7, lon_int * 1e-7, float(msg.alt)
    return float(msg.lat), float(msg.lon), float(msg.alt)
