"""MAVLink2 packets from pymavlink message objects, byte for byte what ``msg.pack`` gives, faster.

pymavlink's ``MAVLink_message.pack`` builds a header object, two CRC objects and a bytearray
per packet; a simulated vehicle sends a few hundred packets per simulated second, so that
bookkeeping was a fifth of the simulator's MAVLink cost. ``pack_unsigned`` does the same
steps (the payload in the message's own ``struct`` layout, MAVLink2's trailing zeros cut,
header, CRC with the message's CRC_EXTRA) with one precomputed layout per message class.
Signed packets stay with pymavlink (``Channel.send``). Out-of-range fields raise
``struct.error`` as pymavlink's packing does.
"""

from __future__ import annotations

import operator
import struct
from dataclasses import dataclass
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_HEADER = struct.Struct("<BBBBBBBHB")  # magic, length, incompat, compat, seq, sysid, compid, msgid (24 bit)
_CRC = struct.Struct("<H")
_MAGIC_V2 = 253
_CRC_SEED = 0xFFFF


def _crc_python(data: bytes, crc: int) -> int:
    return mavlink2.x25crc(data).crc  # (the seed is x25crc's own)


# pymavlink's X.25 CRC: compiled (fastcrc) when installed, as pymavlink itself chooses.
_crc16: Callable[[bytes, int], int] = mavlink2.mcrf4xx or _crc_python


@dataclass(frozen=True)
class _Layout:
    """How one message class packs: its payload struct, its fields in wire order, which of
    them are arrays to spread into the struct, and its id and CRC_EXTRA."""

    payload: struct.Struct
    fields: Callable[[Any], tuple[Any, ...]]
    arrays: tuple[int, ...]
    msg_id: int
    crc_extra: bytes


_LAYOUTS: dict[type, _Layout] = {}


def _layout(cls: type) -> _Layout:
    names, arrays = [], []
    kinds = dict(zip(cls.fieldnames, cls.fieldtypes))
    for index, (name, length) in enumerate(zip(cls.ordered_fieldnames, cls.array_lengths)):
        if kinds[name] == "char":
            names.append(f"_{name}_raw")  # pymavlink keeps a char[] field's bytes apart from its text
        else:
            names.append(name)
            if length:
                arrays.append(index)
    getter = operator.attrgetter(*names)
    fields = getter if len(names) > 1 else (lambda msg: (getter(msg),))
    layout = _Layout(cls.unpacker, fields, tuple(arrays), cls.id, bytes((cls.crc_extra,)))
    _LAYOUTS[cls] = layout
    return layout


def pack_unsigned(msg: mavlink2.MAVLink_message, seq: int, system_id: int, component_id: int) -> bytes:
    """``msg`` as an unsigned MAVLink2 packet with sequence number ``seq`` from (``system_id``, ``component_id``)."""
    layout = _LAYOUTS.get(type(msg)) or _layout(type(msg))
    values = layout.fields(msg)
    if layout.arrays:
        spread: list[Any] = list(values)
        for index in reversed(layout.arrays):
            spread[index : index + 1] = spread[index]
        values = spread
    payload = layout.payload.pack(*values)
    payload = payload.rstrip(b"\0") or payload[:1]  # MAVLink2 drops trailing zero bytes, keeping one
    msg_id = layout.msg_id
    header = _HEADER.pack(_MAGIC_V2, len(payload), 0, 0, seq, system_id, component_id, msg_id & 0xFFFF, msg_id >> 16)
    crc = _crc16(header[1:] + payload + layout.crc_extra, _CRC_SEED)
    return header + payload + _CRC.pack(crc)
