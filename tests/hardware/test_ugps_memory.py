"""The in-memory UGPS transport and the feed on a virtual timebase: answers at the flight's
instant, latency and timeouts in the flight's seconds, the feed paced by the timebase."""

from __future__ import annotations

import json
import math
import time

import pytest

from hardware.timebase import WALL
from hardware.ugps import UgpsClient, UgpsError
from hardware.ugps_feed import UgpsFeed
from hardware.ugps_memory import MemoryUgpsTransport
from hardware.virtual_time import VirtualTimebase

pytestmark = pytest.mark.timeout(60)
URL = "memory://ugps"


class _Topside:
    """A handler that answers the paths the feed reads, stamped with the flight's time of each request."""

    def __init__(self, timebase) -> None:
        self.timebase = timebase
        self.seen: list[tuple[str, str, float]] = []

    def __call__(self, method: str, path: str, body: bytes | None) -> tuple[int, bytes]:
        now = self.timebase.monotonic()
        self.seen.append((method, path, now))
        if path == "/api/v1/position/global":
            return 200, json.dumps({"lat": 59.9, "lon": 10.7, "orientation": -1, "cog": -1, "sog": -1, "hdop": 0.9,
                                    "numsats": 12, "fix_quality": 1}).encode()
        if path == "/api/v1/position/acoustic/filtered":  # a new round every 0.5 s
            return 200, json.dumps({"x": math.floor(now * 2) / 2, "y": 0.0, "z": 5.0, "std": 0.2, "position_valid": True}).encode()
        if path == "/api/v1/external/depth":
            return 200, b'{"success": true}'
        return 404, b'{"success": false, "error": "no such path"}'


def test_a_round_trip_is_slept_on_the_flight_clock_and_answered_half_way() -> None:
    tb = VirtualTimebase()
    topside = _Topside(tb)
    client = UgpsClient(URL, timeout_s=1.0, transport=MemoryUgpsTransport(topside, tb, round_trip_s=0.2))

    def flight():
        tb.sleep(3.0)
        started = tb.monotonic()
        relative = client.locator_acoustic()
        return started, tb.monotonic(), relative

    started, ended, relative = tb.run(flight)
    assert (started, ended) == (3.0, pytest.approx(3.2))
    assert topside.seen == [("GET", "/api/v1/position/acoustic/filtered", pytest.approx(3.1))]
    assert relative.x_m == 3.0 and relative.valid


def test_a_round_trip_longer_than_the_timeout_is_a_timeout_in_the_flight_seconds() -> None:
    tb = VirtualTimebase()
    client = UgpsClient(URL, timeout_s=0.5, transport=MemoryUgpsTransport(_Topside(tb), tb, round_trip_s=2.0))

    def flight():
        with pytest.raises(UgpsError) as caught:
            client.locator_global()
        return caught.value, tb.monotonic()

    started = time.monotonic()
    error, now = tb.run(flight)
    assert error.kind == "timeout" and "no answer within 0.5 s" in str(error) and now == pytest.approx(0.5)
    assert time.monotonic() - started < 5.0, "the flight's half second, not the computer's"


def test_http_errors_and_a_memory_url_without_its_transport() -> None:
    client = UgpsClient(URL, transport=MemoryUgpsTransport(_Topside(WALL), WALL))
    with pytest.raises(UgpsError) as caught:
        client.about()
    assert caught.value.kind == "version" and "HTTP 404 Not Found" in str(caught.value)
    with pytest.raises(ValueError, match="memory://ugps.*transport"):
        UgpsClient(URL)


def test_the_feed_polls_at_its_rate_in_virtual_seconds_on_its_timebase() -> None:
    """The feed's thread, pacing and stop are the timebase's: 10 virtual seconds at 4 Hz are 40
    polls however fast the computer runs them, the same on every run."""
    def flight():
        tb = runs[-1]
        topside = _Topside(tb)
        fixes = []
        feed = UgpsFeed(UgpsClient(URL, transport=MemoryUgpsTransport(topside, tb)), rate_hz=4.0, on_fix=fixes.append,
                        depth_source=lambda: (5.0, 10.0), timebase=tb)
        feed.start()
        tb.sleep(10.0)
        feed.close()
        return feed.counters, [f.received_s for f in fixes], not feed.running

    results = []
    runs: list[VirtualTimebase] = []
    for _ in range(2):
        runs.append(VirtualTimebase())
        results.append(runs[-1].run(flight))
    counters, received, stopped = results[0]
    assert results[0] == results[1], "deterministic"
    assert stopped and counters.polls in (40, 41) and counters.depth_sent == counters.polls and counters.failures == 0
    assert 19 <= counters.fixes <= 21 and counters.stale_repeats == counters.polls - counters.fixes  # a round every 0.5 s
    assert received[:3] == [0.0, 0.5, 1.0]
