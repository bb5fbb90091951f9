"""pymavlink's MAVLink2 parser with the signature checked in the order MAVLink's C library uses.

pymavlink (``MAVLink.check_signature``) records a packet's timestamp as the newest of its stream
*before* it checks the signature. One forged packet carrying the vehicle's stream key (link id,
system, component) and a timestamp far in the future then makes every genuine packet of that
stream "old": a stranger who cannot sign can still cut a signed link. ArduPilot and the C library
(``mavlink_signature_check``) check the signature first; ``SigningSafeParser`` does the same.
"""

from __future__ import annotations

import hashlib

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_NEW_STREAM_SLACK = 6000 * 1000  # 60 s in signing units (10 us): how old a new stream may start


class SigningSafeParser(mavlink2.MAVLink):
    """``mavlink2.MAVLink`` whose ``check_signature`` verifies before it remembers."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803 - pymavlink's names
        """True for a correctly signed packet newer than the last of its stream."""
        signing = self.signing
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return False
        low, high = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = low + (high << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            return False  # replayed, or out of order
        if last is None and timestamp + _NEW_STREAM_SLACK < signing.timestamp:
            return False  # a new stream that starts more than a minute in the past
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True


def new_parser(system_id: int, component_id: int) -> mavlink2.MAVLink:
    """A robust MAVLink2 parser/encoder (``SigningSafeParser``) sending as ``system_id``/``component_id``."""
    mav = SigningSafeParser(None, system_id, component_id)
    mav.robust_parsing = True
    return mav
