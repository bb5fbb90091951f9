"""A MAVLink FTP (FILE_TRANSFER_PROTOCOL) responder with no files.

ArduPilot serves parameters and missions over MAVLink FTP; this simulator does not,
but answering every request with the protocol's NAK lets ground stations (MAVProxy,
MAVSDK, QGroundControl) fall back to the classic parameter and mission protocols at
once instead of waiting for their FTP timeouts.
"""

from __future__ import annotations

import struct
from typing import Sequence

PAYLOAD_LEN = 251
_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset

OP_TERMINATE_SESSION = 1
OP_RESET_SESSIONS = 2
OP_ACK = 128
OP_NAK = 129
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10
_FILE_OPS = {3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15}  # list, open, read, create, write, remove, ...


def reply_payload(request: Sequence[int]) -> list[int] | None:
    """The reply to one FTP request payload, or None if it is a reply itself or too short."""
    raw = bytes(int(b) & 0xFF for b in request[:PAYLOAD_LEN])
    if len(raw) < _HEADER.size:
        return None
    seq, session, opcode, _size, _req, _burst, _pad, offset = _HEADER.unpack_from(raw)
    if opcode in (OP_ACK, OP_NAK):
        return None
    if opcode in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
        header = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_ACK, 0, opcode, 0, 0, offset)
        data = b""
    else:
        error = ERR_FILE_NOT_FOUND if opcode in _FILE_OPS else ERR_UNKNOWN_COMMAND
        header = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_NAK, 1, opcode, 0, 0, offset)
        data = bytes([error])
    out = header + data
    return list(out.ljust(PAYLOAD_LEN, b"\x00"))
