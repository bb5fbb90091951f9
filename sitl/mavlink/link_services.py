"""Link-level services every ArduPilot channel offers: MAVLink2 signing, TIMESYNC, FTP.

``LinkServicesMixin`` answers SETUP_SIGNING (the key takes effect on every link at once),
TIMESYNC requests (tc1 = our time in ns) and MAVLink FTP (``ftp``: an empty file system).
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink import ftp
from sitl.mavlink.channel import Channel
from sitl.mavlink.endpoint import SigningConfig


class LinkServicesMixin:
    """Signing, TIMESYNC and FTP of ``SimAutopilot`` (see the module docstring)."""

    def _on_setup_signing(self, _channel: Channel, msg: Any) -> None:
        """GCS_Signing.cpp handle_setup_signing: the key takes effect at once on every link.

        An all-zero key turns signing off. While a key is set, unsigned packets are
        dropped except RADIO_STATUS (accept_unsigned_callback), and everything sent is
        signed (link id = channel index).
        """
        key = bytes(bytearray(msg.secret_key))[:32]
        if len(key) != 32:
            return
        enabled = any(key)
        config = SigningConfig(
            secret_key=key if enabled else None,
            initial_timestamp=int(msg.initial_timestamp),
            accept_unsigned=(lambda _mav, msg_id: msg_id == mavlink2.MAVLINK_MSG_ID_RADIO_STATUS) if enabled else None,
        )
        self._signing_config = config
        for channel in self._channels:
            channel.endpoint.set_signing(config)
            if enabled:
                channel.enable_signing(key, int(msg.initial_timestamp))
            else:
                channel.disable_signing()

    @property
    def signing_counts(self) -> dict[str, int]:
        """What signing let in and kept out since the key was set (all zero without a key):
        ``good`` signatures, ``bad`` ones (forged, or replayed with an old timestamp), ``rejected``
        packets (unsigned or badly signed, dropped) and ``unsigned`` ones let in (RADIO_STATUS)."""
        config = getattr(self, "_signing_config", None)
        state = config.state if config is not None else None
        if state is None:
            return {"good": 0, "bad": 0, "rejected": 0, "unsigned": 0}
        return {"good": state.goodsig_count, "bad": state.badsig_count, "rejected": state.reject_count, "unsigned": state.unsigned_count}

    def _on_timesync(self, channel: Channel, msg: Any) -> None:
        if msg.tc1 != 0:
            return  # a reply to someone's request, not a request
        now_ns = int(round(self._uptime_s * 1e9))
        channel.send(mavlink2.MAVLink_timesync_message(now_ns, int(msg.ts1)))

    def _on_ftp(self, channel: Channel, msg: Any) -> None:
        if msg.target_network != 0:
            return
        payload = ftp.reply_payload(msg.payload)
        if payload is not None:
            sender = (msg.get_srcSystem(), msg.get_srcComponent())
            channel.send(mavlink2.MAVLink_file_transfer_protocol_message(0, sender[0], sender[1], payload))
