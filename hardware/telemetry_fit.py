"""Telemetry that fits the link: the message intervals asked of a vehicle, lowered until its
telemetry takes only a share of what the link carries, so the setpoints going the other way
keep their rate and no radio buffer fills (its packets would wait there, then be dropped).

Every ``window_s`` of vehicle time ``TelemetryFitter`` measures what arrived (bytes per vehicle
second) and what was lost (sequence gaps, ``hardware.link_stats``), so what the vehicle sent is
``arrived / (1 - loss)``. With the link's capacity known (``capacity_bytes_s``: a 57 600 baud
radio carries 5760 bytes/s, ``--link-rate 57600``) the telemetry is fitted into
``utilization * capacity`` less what we send ourselves, by ``StreamRequester.scale_rates``; it is
raised again (in steps, never above the rates first asked) when the link has room.

Without a known capacity the link is probed: a window that loses more than ``probe_loss`` halves
the telemetry. If the loss then falls by half or more the link was saturated, and what it carried
becomes its capacity estimate; if not, the loss is not the telemetry's doing (a lossy radio
loses as much of less): the rates are restored and the link is not probed again for
``probe_holdoff_s`` unless the loss grows. A window in which nothing was heard for ``silence_s`` (a
cut link: its gap is counted as loss when packets come back) is not judged at all. Each decision is
reported on the link (``report``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from hardware.link import MavlinkLink
from hardware.streams import StreamRequester

BITS_PER_BYTE = 10  # a serial radio's 8N1 framing


def capacity_of_baud(baud: float) -> float:
    """Bytes per second a serial radio of ``baud`` carries."""
    return baud / BITS_PER_BYTE


@dataclass(frozen=True)
class FitOptions:
    """``capacity_bytes_s``: what the link carries per vehicle second each way (None: probe for it)."""

    capacity_bytes_s: float | None = None
    utilization: float = 0.6
    silence_s: float = 1.0  # vehicle seconds with nothing heard: a cut, whose windows are not judged
    window_s: float = 4.0  # vehicle seconds per judgement
    min_factor: float = 0.05  # never below this share of the rates first asked
    raise_below: float = 0.5  # raise the rates again when the telemetry takes less than this share of its budget
    probe_loss: float = 0.10
    probe_factor: float = 0.5
    probe_holdoff_s: float = 60.0  # vehicle seconds

    def __post_init__(self) -> None:
        if self.capacity_bytes_s is not None and self.capacity_bytes_s <= 0:
            raise ValueError("--link-rate must be positive (the radio's baud rate, e.g. 57600)")
        if not 0.05 <= self.utilization <= 1.0:
            raise ValueError("utilization must be 0.05-1")


@dataclass
class FitState:
    """What the fitter has found: the factor on the first rates, the capacity it fits into, the
    last window's figures (bytes per vehicle second, loss fraction)."""

    factor: float = 1.0
    capacity_bytes_s: float | None = None
    rx_bytes_s: float = 0.0
    tx_bytes_s: float = 0.0
    loss: float = 0.0
    adjustments: int = 0
    mode: str = "watching"  # watching | probing


class TelemetryFitter:
    """Keeps one vehicle's telemetry within its link (see the module docstring); runs as a ticker of
    the link's own thread."""

    def __init__(self, link: MavlinkLink, streams: StreamRequester, options: FitOptions = FitOptions(), *,
                 report: Callable[[str], None] | None = None) -> None:
        self._link = link
        self._streams = streams
        self.options = options
        self.state = FitState(capacity_bytes_s=options.capacity_bytes_s)
        self._report = report or (lambda text: link.report("telemetry", text))
        self._window_start: tuple[float, int, int, int, int] | None = None
        self._probe: tuple[float, float] | None = None  # (loss before, throughput before)
        self._probe_windows = 0
        self._holdoff_until_s = -1.0
        self._holdoff_loss = 1.0
        self._interrupted = False
        link.add_ticker(self._tick)

    # ------------------------------------------------------------------ the link's thread

    def _now_s(self, wall_s: float) -> float:
        now = self._link.clock.now_s(wall_s) if self._link.clock.known else None
        return wall_s if now is None else now

    def _tick(self, wall_s: float) -> None:
        if not self._link.connected:
            self._window_start = None
            return
        silence = self._link.silence_vehicle_s()
        if silence is not None and silence > self.options.silence_s:
            self._interrupted = True  # a cut, not congestion: its windows say nothing of the link's capacity
        now = self._now_s(wall_s)
        stats = self._link.stats
        received, lost = stats.loss_of(self._link.system_id)
        sample = (now, stats.bytes_received, stats.bytes_sent, received, lost)
        start = self._window_start
        if start is None or now < start[0]:
            self._window_start = sample
            return
        span = now - start[0]
        if span < self.options.window_s:
            return
        self._window_start = sample
        if self._interrupted:  # the window held a silence (or the gap's loss counted when it ended)
            self._interrupted = False
            return
        got, gone = received - start[3], lost - start[4]
        st = self.state
        st.rx_bytes_s = (sample[1] - start[1]) / span
        st.tx_bytes_s = (sample[2] - start[2]) / span
        st.loss = gone / (got + gone) if got + gone else 0.0
        self._judge(now)

    def _judge(self, now: float) -> None:
        o, st = self.options, self.state
        if st.capacity_bytes_s is not None:
            self._fit(st.capacity_bytes_s)
            return
        if st.mode == "probing":
            self._probe_windows += 1
            if self._probe_windows < 2:
                return  # the first window after a change still holds the old rates
            assert self._probe is not None
            loss_before, throughput_before = self._probe
            self._probe = None
            st.mode = "watching"
            if st.loss <= 0.5 * loss_before:
                st.capacity_bytes_s = throughput_before
                self._report(f"{self._link.name}: the link saturates near {throughput_before:.0f} B/s (loss {loss_before:.0%} fell "
                             f"to {st.loss:.0%} with half the telemetry): fitting the telemetry into it")
                self._fit(throughput_before)
            else:
                self._scale(1.0 / o.probe_factor)
                self._holdoff_until_s, self._holdoff_loss = now + o.probe_holdoff_s, loss_before
                self._report(f"{self._link.name}: loss {loss_before:.0%} is not congestion (it stayed {st.loss:.0%} with half "
                             "the telemetry): rates restored")
            return
        if st.loss > o.probe_loss and (now >= self._holdoff_until_s or st.loss > self._holdoff_loss + 0.1):
            self._probe, self._probe_windows, st.mode = (st.loss, st.rx_bytes_s), 0, "probing"
            self._scale(o.probe_factor)

    def _fit(self, capacity: float) -> None:
        o, st = self.options, self.state
        budget = max(0.1 * capacity, o.utilization * capacity - st.tx_bytes_s)
        sent = st.rx_bytes_s / max(1e-3, 1.0 - st.loss)  # what the vehicle sent us
        if sent > 1.1 * budget:
            step = budget / sent
        elif sent < o.raise_below * budget and st.factor < 1.0:
            step = min(1.5, 0.8 * budget / max(sent, 1e-3))
        else:
            return
        before = st.factor
        self._scale(step)
        if st.factor != before:
            self._report(f"{self._link.name}: telemetry at {st.factor:.2f}x the rates asked to fit {capacity:.0f} B/s "
                         f"(it sent {sent:.0f} B/s, {st.loss:.0%} lost; we send {st.tx_bytes_s:.0f} B/s)")

    def _scale(self, step: float) -> None:
        st, o = self.state, self.options
        factor = min(1.0, max(o.min_factor, st.factor * step))
        if abs(factor - st.factor) < 1e-6:
            return
        self._streams.scale_rates(factor / st.factor)
        st.factor = factor
        st.adjustments += 1
