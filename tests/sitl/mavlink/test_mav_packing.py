"""``sitl.mavlink.packing`` packs every message of the dialect byte for byte as pymavlink does,
from a message object or from an ``Outgoing`` (class and constructor arguments)."""

from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.packing import Outgoing, as_message, pack_unsigned


def _value(kind: str, seed: int) -> object:
    if kind == "char":
        return b"SR0_EXTRA1"[: 1 + seed % 10]
    if kind in ("float", "double"):
        return 0.25 * seed - 3.0
    if kind.startswith("int"):
        return seed % 100 - 50
    return seed % 200


def _args(cls: type, seed: int) -> tuple[object, ...]:
    kinds = dict(zip(cls.fieldnames, cls.fieldtypes))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    args = []
    for i, name in enumerate(cls.fieldnames):
        kind, length = kinds[name], lengths[name]
        args.append([_value(kind, seed + i + k) for k in range(length)] if length and kind != "char" else _value(kind, seed + i))
    return tuple(args)


@pytest.mark.parametrize("seed", [0, 7])
def test_every_message_packs_as_pymavlink_packs_it(seed: int) -> None:
    encoder = mavlink2.MAVLink(None, 42, 1)
    checked = 0
    for msg_id, cls in sorted(mavlink2.mavlink_map.items()):
        args = _args(cls, seed + msg_id)
        msg, outgoing = cls(*args), Outgoing(cls, args)
        encoder.seq = (seed * 31 + msg_id) % 256
        try:
            want = msg.pack(encoder)
        except struct.error:  # a value this generator cannot give that field: both must refuse it
            for either in (msg, outgoing):
                with pytest.raises(struct.error):
                    pack_unsigned(either, encoder.seq, 42, 1)
            continue
        assert pack_unsigned(msg, encoder.seq, 42, 1) == want, cls.msgname
        assert pack_unsigned(outgoing, encoder.seq, 42, 1) == want, cls.msgname
        checked += 1
    assert checked > 200


def test_all_zero_payload_keeps_one_byte_and_out_of_range_raises() -> None:
    encoder = mavlink2.MAVLink(None, 1, 1)
    zero = mavlink2.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0)
    assert pack_unsigned(zero, 0, 1, 1) == zero.pack(encoder)
    with pytest.raises(struct.error):
        pack_unsigned(mavlink2.MAVLink_heartbeat_message(0, 0, 0, 2**40, 0, 0), 0, 1, 1)


def test_outgoing_leaves_out_the_extensions_as_the_constructor_does() -> None:
    args = (0, 0, 1, 32767, [12000] + [65535] * 9, 150, 20, -1, 80)  # BATTERY_STATUS without its extensions
    encoder = mavlink2.MAVLink(None, 3, 1)
    want = mavlink2.MAVLink_battery_status_message(*args).pack(encoder)
    outgoing = Outgoing(mavlink2.MAVLink_battery_status_message, args)
    assert pack_unsigned(outgoing, 0, 3, 1) == want
    assert as_message(outgoing).voltages_ext == (0, 0, 0, 0) and outgoing.get_type() == "BATTERY_STATUS"
