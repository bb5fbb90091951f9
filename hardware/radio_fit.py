"""One budget for one radio: both vehicles' telemetry fitted into the radio they share.

``hardware.telemetry_fit.TelemetryFitter`` keeps one vehicle's telemetry within its link. Over one
radio (``hardware.radio``) the two vehicles' telemetry and both setpoint streams share its capacity,
so the fitter here judges the radio as a whole: what arrived from both vehicles, what we sent to
both (setpoints first: the budget is what is left after them), the loss over every sender, and
scales both vehicles' message rates by the same factor, so each keeps its share of what it asked.
It is the same fitter (probing when the capacity is not given), run on the radio's reader thread
through ``_RadioAsLink``, a view of the radio with the few members the fitter reads.
"""

from __future__ import annotations

from typing import Callable, Sequence

from hardware.clock import VehicleClock
from hardware.link_stats import LinkStats
from hardware.radio import SharedRadio
from hardware.streams import StreamRequester
from hardware.telemetry_fit import FitOptions, TelemetryFitter


class _BothStreams:
    """Both vehicles' stream requesters, scaled together."""

    def __init__(self, streams: Sequence[StreamRequester]) -> None:
        self._streams = list(streams)

    def scale_rates(self, factor: float) -> None:
        for streams in self._streams:
            streams.scale_rates(factor)


class _RadioAsLink:
    """The radio seen as one link by ``TelemetryFitter``: its bytes, its loss, its silence."""

    name = "radio"
    system_id = None  # loss over every sender on the radio

    def __init__(self, radio: SharedRadio, report: Callable[[str], None]) -> None:
        self._radio = radio
        self._report = report

    @property
    def stats(self) -> LinkStats:
        return self._radio.stats

    @property
    def clock(self) -> VehicleClock:
        links = self._radio.links
        known = [link.clock for link in links.values() if link.clock.known]
        return known[0] if known else next(iter(links.values())).clock

    @property
    def connected(self) -> bool:
        return self._radio.connected and any(link.connected for link in self._radio.links.values())

    def silence_vehicle_s(self) -> float | None:
        silences = [s for s in (link.silence_vehicle_s() for link in self._radio.links.values()) if s is not None]
        return min(silences) if silences else None

    def add_ticker(self, ticker: Callable[[float], None]) -> None:
        self._radio.add_ticker(ticker)

    def report(self, kind: str, text: str) -> None:
        self._report(text)


def radio_fitter(radio: SharedRadio, streams: Sequence[StreamRequester], options: FitOptions = FitOptions(), *,
                 report: Callable[[str], None] | None = None) -> TelemetryFitter:
    """A ``TelemetryFitter`` over the whole radio, scaling every vehicle's ``streams`` together; its
    decisions go to ``report`` (default: the boat's link, where the radio is)."""
    if report is None:
        boat = radio.links.get("asv")
        report = (lambda text: boat.report("telemetry", text)) if boat is not None else (lambda text: None)
    view = _RadioAsLink(radio, report)
    return TelemetryFitter(view, _BothStreams(streams), options, report=report)  # type: ignore[arg-type]
