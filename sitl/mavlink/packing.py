"""MAVLink2 packets byte for byte as pymavlink's ``msg.pack`` makes them, at a fraction of its cost.

A simulated vehicle sends a few hundred packets per simulated second. pymavlink spends
more on its objects than on the bytes: a message object (with a header object inside) per
message, and per packet a header object, two CRC objects and a bytearray. Here:

- ``Outgoing`` is a message to send without the object: its pymavlink class and the
  arguments that class's constructor takes, in the same order (the telemetry builders
  make these: ``Outgoing(MAVLink_attitude_message, (time_boot_ms, roll, ...))``);
- ``pack_unsigned`` packs an ``Outgoing`` or a pymavlink message object the same way
  pymavlink does (the payload in the class's own ``struct`` layout, MAVLink2's trailing
  zero bytes cut, header, CRC with the class's CRC_EXTRA), from one layout per class
  worked out once.

Signed packets stay with pymavlink (``Channel.send`` builds the object for them with
``as_message``). Out-of-range fields raise ``struct.error`` as pymavlink's packing does.
"""

from __future__ import annotations

import inspect
import operator
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_HEADER = struct.Struct("<BBBBBBBHB")  # magic, length, incompat, compat, seq, sysid, compid, msgid (24 bit)
_CRC = struct.Struct("<H")
_MAGIC_V2 = 253
_CRC_SEED = 0xFFFF


def _crc_python(data: bytes, _seed: int) -> int:
    return mavlink2.x25crc(data).crc  # (the seed is x25crc's own)


# pymavlink's X.25 CRC: compiled (fastcrc) when installed, as pymavlink itself chooses.
_crc16: Callable[[bytes, int], int] = mavlink2.mcrf4xx or _crc_python


class Outgoing(NamedTuple):
    """A message to send: its pymavlink class and its constructor's arguments, in order
    (trailing arguments with defaults, MAVLink2 extensions, may be left out)."""

    kind: type[mavlink2.MAVLink_message]
    args: tuple[Any, ...]

    def get_type(self) -> str:
        """The message name, as a pymavlink message's ``get_type()``."""
        return self.kind.msgname


def as_message(msg: mavlink2.MAVLink_message | Outgoing) -> mavlink2.MAVLink_message:
    """The pymavlink message object of ``msg``."""
    return msg.kind(*msg.args) if isinstance(msg, Outgoing) else msg


@dataclass(frozen=True)
class _Layout:
    """How one message class packs: its payload struct; its fields in wire order read from a
    message object (``from_object``) or from constructor arguments (``from_args``, after the
    defaults fill the missing ones); which wire fields are arrays; its id and CRC_EXTRA."""

    payload: struct.Struct
    from_object: Callable[[Any], tuple[Any, ...]]
    from_args: Callable[[tuple[Any, ...]], tuple[Any, ...]]
    defaults: tuple[Any, ...]
    arrays: tuple[int, ...]
    msg_id: int
    crc_extra: bytes


_LAYOUTS: dict[type, _Layout] = {}


def _getter(make: Callable[..., Callable[[Any], Any]], keys: list[Any]) -> Callable[[Any], tuple[Any, ...]]:
    get = make(*keys)
    return get if len(keys) > 1 else (lambda source: (get(source),))


def _layout(cls: type) -> _Layout:
    kinds = dict(zip(cls.fieldnames, cls.fieldtypes))
    position = {name: i for i, name in enumerate(cls.fieldnames)}  # the constructor's order
    attributes, arrays = [], []
    for index, (name, length) in enumerate(zip(cls.ordered_fieldnames, cls.array_lengths)):
        if kinds[name] == "char":
            attributes.append(f"_{name}_raw")  # pymavlink keeps a char[] field's bytes apart from its text
        else:
            attributes.append(name)
            if length:
                arrays.append(index)
    parameters = list(inspect.signature(cls.__init__).parameters.values())[1:]
    defaults = tuple(p.default for p in parameters)
    layout = _Layout(
        payload=cls.unpacker,
        from_object=_getter(operator.attrgetter, attributes),
        from_args=_getter(operator.itemgetter, [position[name] for name in cls.ordered_fieldnames]),
        defaults=defaults,
        arrays=tuple(arrays),
        msg_id=cls.id,
        crc_extra=bytes((cls.crc_extra,)),
    )
    _LAYOUTS[cls] = layout
    return layout


def pack_unsigned(msg: mavlink2.MAVLink_message | Outgoing, seq: int, system_id: int, component_id: int) -> bytes:
    """``msg`` as an unsigned MAVLink2 packet with sequence number ``seq`` from (``system_id``, ``component_id``)."""
    if isinstance(msg, Outgoing):
        layout = _LAYOUTS.get(msg.kind) or _layout(msg.kind)
        args = msg.args
        if len(args) < len(layout.defaults):
            args = args + layout.defaults[len(args):]
        values: Any = layout.from_args(args)
    else:
        layout = _LAYOUTS.get(type(msg)) or _layout(type(msg))
        values = layout.from_object(msg)
    if layout.arrays:
        values = list(values)
        for index in reversed(layout.arrays):
            values[index : index + 1] = values[index]
    payload = layout.payload.pack(*values)
    payload = payload.rstrip(b"\0") or payload[:1]  # MAVLink2 drops trailing zero bytes, keeping one
    msg_id = layout.msg_id
    header = _HEADER.pack(_MAGIC_V2, len(payload), 0, 0, seq, system_id, component_id, msg_id & 0xFFFF, msg_id >> 16)
    crc = _crc16(header[1:] + payload + layout.crc_extra, _CRC_SEED)
    return header + payload + _CRC.pack(crc)
