"""The MAVLink parameter protocol over a ``ParamStore``, as ``GCS_Param.cpp`` serves it.

- PARAM_REQUEST_LIST queues every parameter on the requesting channel; the queue is
  drained a few per step (ArduPilot rate-limits the list to a share of the link).
- PARAM_REQUEST_READ by index (>= 0) or by name (index -1; the reply then carries
  index -1); unknown name or index: no reply at all.
- PARAM_SET of a known name stores the value cast to the parameter's type and the
  confirmation (index -1) goes to every channel; unknown names and NaN/inf: no reply.
"""

from __future__ import annotations

from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.params import ParamStore, ParamType, decode_param_id

UNKNOWN_INDEX = -1


def _encode_name(name: str) -> bytes:
    return name.encode("ascii", errors="replace")[:16]


class ParamService:
    """Answers PARAM_* messages for one vehicle; ``on_change(name)`` runs after each accepted set."""

    def __init__(self, store: ParamStore, on_change: Callable[[str], None] | None = None) -> None:
        self.store = store
        self._on_change = on_change or (lambda _name: None)

    def value_message(self, name: str, index_field: int) -> mavlink2.MAVLink_param_value_message:
        """PARAM_VALUE for ``name`` with ``index_field`` as param_index (-1 -> 65535 on the wire)."""
        value = self.store.get(name)
        index = self.store.index_of(name)
        param_type = ParamType.REAL32 if index is None else self.store.entry(index)[2]  # type: ignore[index]
        return mavlink2.MAVLink_param_value_message(
            _encode_name(name), float(value), int(param_type), len(self.store), index_field & 0xFFFF
        )

    def list_indices(self) -> range:
        """Indices a PARAM_REQUEST_LIST streams, in order."""
        return range(len(self.store))

    def message_at(self, index: int) -> mavlink2.MAVLink_param_value_message | None:
        """PARAM_VALUE of the parameter at ``index`` as a list entry; None if out of range."""
        entry = self.store.entry(index)
        if entry is None:
            return None
        return self.value_message(entry[0], index)

    def handle_request_read(self, msg: mavlink2.MAVLink_param_request_read_message) -> mavlink2.MAVLink_message | None:
        """Reply to PARAM_REQUEST_READ, or None when ArduPilot stays silent."""
        if msg.param_index >= 0:
            return self.message_at(int(msg.param_index))
        name = decode_param_id(msg.param_id)
        if name not in self.store:
            return None
        return self.value_message(name, UNKNOWN_INDEX)

    def handle_set(self, msg: mavlink2.MAVLink_param_set_message) -> mavlink2.MAVLink_message | None:
        """Apply PARAM_SET; the PARAM_VALUE to send to every channel, or None if ignored."""
        name = decode_param_id(msg.param_id)
        if not self.store.set(name, float(msg.param_value)):
            return None
        self._on_change(name)
        return self.value_message(name, UNKNOWN_INDEX)
