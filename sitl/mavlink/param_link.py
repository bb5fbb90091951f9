"""The parameter protocol on each channel and the stream rates it sets (``SR<n>_*``).

``ParamLinkMixin`` answers PARAM_REQUEST_LIST (the firmware banner first, then the list
paced at ``param_rate_hz`` per channel), PARAM_REQUEST_READ and PARAM_SET (the echo goes
to every channel), and REQUEST_DATA_STREAM, which sets the channel's ``SR<n>_*`` rates
as ArduPilot does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterable

from sitl.mavlink.channel import Channel
from sitl.mavlink.failsafes import SEVERITY_INFO
from sitl.mavlink.streams import ALL_STREAM_GROUPS, DATA_STREAM_GROUPS, StreamGroup, stream_param_name


@dataclass
class LinkPacing:
    """Per-channel bookkeeping beyond the Channel: param list pacing."""

    param_credit: float = 0.0


class ParamLinkMixin:
    """Parameter and stream-rate messages of ``SimAutopilot`` (see the module docstring)."""

    def _rate_getter(self, index: int) -> Callable[[StreamGroup], float]:
        names = {g: stream_param_name(index, g) for g in StreamGroup}

        def rate(group: StreamGroup) -> float:
            name = names[group]
            return self.params.get(name) if name in self.params else 0.0

        return rate

    def _on_param_changed(self, name: str) -> None:
        """React to a PARAM_SET (most parameters are read live where used; stream rates at once)."""
        if name.startswith("SR"):
            for channel in self._channels:
                channel.scheduler.reset_timing()

    def _on_param_request_list(self, channel: Channel, _msg: Any) -> None:
        for severity, text in self._banner():
            self.send_text(severity, text)
        channel.param_queue.clear()
        channel.param_queue.extend(self._param_service.list_indices())

    def _banner(self) -> list[tuple[int, str]]:
        major, minor, patch = self.VERSION
        return [(SEVERITY_INFO, f"{self.FIRMWARE_NAME} V{major}.{minor}.{patch} ({self.GIT_HASH.decode()})")]

    def _on_param_request_read(self, channel: Channel, msg: Any) -> None:
        reply = self._param_service.handle_request_read(msg)
        if reply is not None:
            channel.send(reply)

    def _on_param_set(self, _channel: Channel, msg: Any) -> None:
        reply = self._param_service.handle_set(msg)
        if reply is not None:
            self._broadcast(reply)

    def _send_param_lists(self, dt_s: float) -> None:
        rate = self.options.param_rate_hz
        for channel, link in zip(self._channels, self._links):
            if not channel.param_queue:
                link.param_credit = 0.0
                continue
            link.param_credit = min(link.param_credit + rate * dt_s, 50.0)
            count = max(1, int(link.param_credit))
            link.param_credit -= count
            for _ in range(min(count, len(channel.param_queue))):
                msg = self._param_service.message_at(channel.param_queue.popleft())
                if msg is not None:
                    channel.send(msg)

    def _on_request_data_stream(self, channel: Channel, msg: Any) -> None:
        """REQUEST_DATA_STREAM sets this channel's SR<n>_* rates (ALL leaves PARAMS alone)."""
        if msg.start_stop == 0:
            rate = 0
        elif msg.start_stop == 1:
            rate = int(msg.req_message_rate)
        else:
            return
        if msg.req_stream_id == 0:
            groups: Iterable[StreamGroup] = ALL_STREAM_GROUPS
        elif msg.req_stream_id in DATA_STREAM_GROUPS:
            groups = (DATA_STREAM_GROUPS[msg.req_stream_id],)
        else:
            return
        for group in groups:
            name = stream_param_name(channel.index, group)
            if name in self.params:
                self.params.set(name, rate)
        channel.scheduler.reset_timing()

