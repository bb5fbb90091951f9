"""Telemetry fitted to the link: a modelled vehicle sends at the rates it was asked, a modelled
radio carries what it can and loses the rest, and the fitter's decisions are judged by what
then crosses the link."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from hardware.telemetry_fit import FitOptions, TelemetryFitter, capacity_of_baud

PACKET = 40  # bytes


@dataclass
class _Stats:
    bytes_received: int = 0
    bytes_sent: int = 0
    received: int = 0
    lost: int = 0

    def loss_of(self, _system_id):
        return self.received, self.lost


class _Clock:
    known = True

    def __init__(self) -> None:
        self.t = 0.0

    def now_s(self, _wall=None):
        return self.t


@dataclass
class _Link:
    name: str = "asv"
    connected: bool = True
    system_id: int = 2
    stats: _Stats = field(default_factory=_Stats)
    clock: _Clock = field(default_factory=_Clock)
    tickers: list = field(default_factory=list)
    reports: list = field(default_factory=list)

    silent_s: float = 0.0

    def add_ticker(self, ticker):
        self.tickers.append(ticker)

    def silence_vehicle_s(self):
        return self.silent_s

    def report(self, kind, text):
        self.reports.append((kind, text))


class _Streams:
    def __init__(self) -> None:
        self.factor = 1.0

    def scale_rates(self, factor: float) -> None:
        self.factor *= factor


def _fly(options: FitOptions, *, asked_bytes_s, capacity_bytes_s: float | None, random_loss: float = 0.0,
         our_bytes_s: float = 800.0, seconds: float = 120.0, seed: int = 0, cut: tuple[float, float] | None = None):
    """The link for ``seconds`` of vehicle time, in 0.25 s steps; per step what the vehicle sent and what arrived
    (B/s). ``asked_bytes_s``: what the vehicle sends at the rates first asked (a number, or of the time)."""
    import random

    rng = random.Random(seed)
    link, streams = _Link(), _Streams()
    fitter = TelemetryFitter(link, streams, options)
    history = []
    owed = room = 0.0  # fractions of packets carried over between steps
    missed = 0
    for _ in range(int(seconds / 0.25)):
        link.clock.t += 0.25
        asked = asked_bytes_s(link.clock.t) if callable(asked_bytes_s) else asked_bytes_s
        owed += asked * streams.factor * 0.25 / PACKET
        sent, owed = int(owed), owed - int(owed)
        carried = sent
        if capacity_bytes_s is not None:
            room = min(room + capacity_bytes_s * 0.25 / PACKET, capacity_bytes_s * 0.25 / PACKET + 1)
            carried = min(sent, int(room))
            room -= carried
        arrived = sum(1 for _ in range(carried) if rng.random() >= random_loss)
        if cut is not None and cut[0] <= link.clock.t < cut[1]:  # nothing crosses; the gap is counted when it ends
            missed += sent
            link.silent_s += 0.25
            sent = arrived = 0
        elif missed:
            link.stats.lost += missed
            missed, link.silent_s = 0, 0.0
        link.stats.received += arrived
        link.stats.lost += sent - arrived
        link.stats.bytes_received += arrived * PACKET
        link.stats.bytes_sent += int(our_bytes_s * 0.25)
        for ticker in link.tickers:
            ticker(link.clock.t)
        history.append((sent * PACKET / 0.25, arrived * PACKET / 0.25))
    return fitter, link, streams, history


def test_a_known_57600_baud_radio_gets_telemetry_within_its_budget():
    capacity = capacity_of_baud(57600)
    assert capacity == 5760
    fitter, link, streams, history = _fly(FitOptions(capacity_bytes_s=capacity), asked_bytes_s=9000, capacity_bytes_s=capacity)
    budget = 0.6 * capacity - 800
    sent_at_end = sum(h[0] for h in history[-40:]) / 40
    assert 0.5 * budget <= sent_at_end <= 1.1 * budget, f"{sent_at_end:.0f} B/s for a budget of {budget:.0f}"
    assert fitter.state.factor == pytest.approx(streams.factor)
    assert any("to fit 5760 B/s" in text for _, text in link.reports)
    assert fitter.state.adjustments <= 3, "it settles instead of oscillating"


def test_a_saturated_link_of_unknown_capacity_is_found_by_probing_and_fitted():
    fitter, link, _streams, history = _fly(FitOptions(), asked_bytes_s=9000, capacity_bytes_s=3000)
    assert fitter.state.capacity_bytes_s == pytest.approx(3000, rel=0.1)
    assert any("saturates near" in text for _, text in link.reports)
    last = history[-40:]  # the last 10 s
    sent, arrived = (sum(h[i] for h in last) / len(last) for i in (0, 1))
    assert sent <= 0.65 * 3000 and arrived == pytest.approx(sent, rel=0.02), "nothing lost once it fits"


def test_random_loss_is_not_taken_for_congestion_and_the_rates_come_back():
    fitter, link, streams, history = _fly(FitOptions(), asked_bytes_s=4000, capacity_bytes_s=None, random_loss=0.2, seconds=50)
    assert streams.factor == 1.0 and fitter.state.capacity_bytes_s is None
    assert any("is not congestion" in text for _, text in link.reports)
    probes = sum(1 for _, text in link.reports if "is not congestion" in text)
    assert probes == 1, "no probing again within the hold-off"


def test_rates_come_back_up_when_the_link_has_room_again():
    # the vehicle sends 9000 B/s at the first rates for 40 s, then a fifth of that (another sender on the radio went quiet)
    fitter, link, streams, history = _fly(FitOptions(capacity_bytes_s=5760), asked_bytes_s=lambda t: 9000 if t < 40 else 1800,
                                          capacity_bytes_s=5760, seconds=100)
    low = sum(h[0] for h in history[120:160]) / 40 / 9000  # the factor over 30-40 s
    assert low < 0.5
    assert streams.factor > 2 * low and streams.factor <= 1.0
    assert sum(h[0] for h in history[-40:]) / 40 <= 1.1 * (0.6 * 5760 - 800)


def test_a_negative_link_rate_is_refused_with_the_option_named():
    with pytest.raises(ValueError, match="--link-rate"):
        FitOptions(capacity_bytes_s=-1)


def test_a_cut_link_is_not_taken_for_congestion():
    """5 s with nothing heard, then the gap counted as loss at once: no probe, no fit; the
    telemetry stays at the rates asked (a cut's windows say nothing of the link's capacity)."""
    fitter, link, streams, _ = _fly(FitOptions(), asked_bytes_s=2000.0, capacity_bytes_s=None, cut=(30.0, 35.0), seconds=90.0)
    assert streams.factor == pytest.approx(1.0) and fitter.state.adjustments == 0, link.reports
