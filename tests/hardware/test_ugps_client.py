"""The Underwater GPS client against recorded responses on a loopback HTTP server, its errors,
and the background feed."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from hardware.frames import GeoPoint, geodetic_to_plan
from hardware.ugps import UgpsClient, UgpsError, normalize_url
from hardware.ugps_feed import UgpsFeed, fix_to_plan_ne
from ugps_fixture_server import FixtureServer, fixture

pytestmark = pytest.mark.timeout(60)


@pytest.fixture()
def server():
    with FixtureServer() as s:
        yield s


def test_reads_the_recorded_responses_with_units(server: FixtureServer) -> None:
    client = UgpsClient(server.url, timeout_s=2.0)
    about = client.about()
    assert about.product_name == "Underwater GPS" and about.version_short == "1.0.0" and about.api_versions == ("v1",)
    g = client.locator_global()
    assert (g.lat_deg, g.lon_deg, g.fix_quality, g.hdop, g.numsats) == (63.422, 10.424, 1, 1.9, 11) and g.valid
    assert g.sog_m_s == pytest.approx(0.5 / 3.6) and g.orientation_deg == 42
    rel = client.locator_acoustic()
    assert (rel.x_m, rel.y_m, rel.z_m, rel.std_m, rel.valid) == (32.1, 11.2, 10.2, 0.5, True)
    raw = client.locator_acoustic(filtered=False)
    assert raw.std_m == 0.62 and raw.x_m == 32.4
    m = client.master()
    assert (m.lat_deg, m.lon_deg, m.heading_deg, m.cog_deg) == (63.422, 10.424, 42, 42) and m.valid
    assert [p for _, p, _ in server.received] == ["/api/", "/api/v1/about", "/api/v1/position/global",
                                                 "/api/v1/position/acoustic/filtered", "/api/v1/position/acoustic/raw",
                                                 "/api/v1/position/master"]


def test_no_data_values_are_none_and_the_fix_invalid(server: FixtureServer) -> None:
    server.routes[("GET", "/api/v1/position/global")] = "position_global_no_fix.json"
    server.routes[("GET", "/api/v1/position/acoustic/filtered")] = "position_acoustic_invalid.json"
    client = UgpsClient(server.url)
    g = client.locator_global()
    assert not g.valid and g.hdop is None and g.numsats is None and g.orientation_deg is None and g.sog_m_s is None
    assert not client.locator_acoustic().valid


def test_external_depth_and_orientation_are_put_as_the_api_names_them(server: FixtureServer) -> None:
    client = UgpsClient(server.url)
    client.send_external_depth(4.25, 11.5)
    client.send_external_depth(-0.03, 11.5)  # a ROV at the surface: clamped into the API's 0-500 m
    client.send_locator_orientation(-90.0)
    assert server.received == [("PUT", "/api/v1/external/depth", {"depth": 4.25, "temp": 11.5}),
                               ("PUT", "/api/v1/external/depth", {"depth": 0.0, "temp": 11.5}),
                               ("PUT", "/api/v1/external/orientation", {"orientation": 270.0})]
    server.routes[("PUT", "/api/v1/external/depth")] = "operation_refused.json"
    with pytest.raises(UgpsError, match="refused it: something went wrong"):
        client.send_external_depth(1.0, 10.0)
    with pytest.raises(ValueError, match="finite"):
        client.send_external_depth(float("nan"), 10.0)


def test_an_api_the_client_cannot_read_is_refused_naming_it(server: FixtureServer) -> None:
    server.routes[("GET", "/api/")] = "api_v2_only.json"
    with pytest.raises(UgpsError, match=r"offers API v2; this client reads v1") as exc:
        UgpsClient(server.url).about()
    assert exc.value.kind == "version" and exc.value.field == "versions"
    server.routes[("GET", "/api/")] = 404  # firmware before 1.5
    with pytest.raises(UgpsError, match=r"before 1.5 has no /api/.*update the topside software") as exc:
        UgpsClient(server.url).about()
    assert exc.value.kind == "version"


def test_http_status_bad_json_and_missing_fields_name_the_url_and_field(server: FixtureServer) -> None:
    client = UgpsClient(server.url)
    server.routes[("GET", "/api/v1/position/master")] = 404
    with pytest.raises(UgpsError, match=r"/api/v1/position/master: the Underwater GPS answered HTTP 404") as exc:
        client.master()
    assert exc.value.kind == "http" and exc.value.url == server.url + "/api/v1/position/master"
    server.routes[("GET", "/api/v1/position/global")] = b"<html>router login</html>"
    with pytest.raises(UgpsError, match=r"not JSON .*router login.*reachable") as exc:
        client.locator_global()
    assert exc.value.kind == "json"
    body = fixture("position_acoustic_filtered.json")
    del body["std"]
    server.routes[("GET", "/api/v1/position/acoustic/filtered")] = body
    with pytest.raises(UgpsError, match=r"filtered: the answer has no field 'std'") as exc:
        client.locator_acoustic()
    assert exc.value.kind == "field" and exc.value.field == "std"
    server.routes[("GET", "/api/v1/position/acoustic/filtered")] = {**body, "std": 0.5, "x": "32.1"}
    with pytest.raises(UgpsError, match=r"field 'x' is '32.1', not a float"):
        client.locator_acoustic()
    server.routes[("GET", "/api/v1/position/global")] = {**fixture("position_global.json"), "lat": 163.0}
    with pytest.raises(UgpsError, match=r"'lat' is 163.0, outside -90..90"):
        client.locator_global()


def test_a_silent_topside_times_out_within_the_bound(server: FixtureServer) -> None:
    server.delay_s["/api/v1/position/global"] = 1.5
    client = UgpsClient(server.url, timeout_s=0.3)
    t0 = time.monotonic()
    with pytest.raises(UgpsError, match=r"no answer within 0.3 s; is the topside at 127.0.0.1 reachable") as exc:
        client.locator_global()
    assert exc.value.kind == "timeout" and time.monotonic() - t0 < 1.2


def test_nothing_listening_is_a_refusal_with_the_fix() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    with pytest.raises(UgpsError, match=r"connection refused.*--ugps http://HOST\[:PORT\]") as exc:
        UgpsClient(f"127.0.0.1:{port}", timeout_s=1.0).about()
    assert exc.value.kind == "refused"


def test_urls_are_normalised_or_refused() -> None:
    assert normalize_url("192.168.2.94") == "http://192.168.2.94"
    assert normalize_url("http://192.168.2.94:8080/") == "http://192.168.2.94:8080"
    assert normalize_url("localhost:81") == "http://localhost:81"
    for bad in ("ftp://x", "http://", "http://host/api", "host:99999"):
        with pytest.raises(ValueError, match="expected http://HOST"):
            normalize_url(bad)


def test_the_feed_delivers_new_fixes_counts_repeats_and_sends_depth(server: FixtureServer) -> None:
    fixes = []
    now = [100.0]
    depths = iter([(4.0, 12.0), None, (4.1, 12.0)])
    feed = UgpsFeed(UgpsClient(server.url), rate_hz=10.0, on_fix=fixes.append, depth_source=lambda: next(depths),
                    clock=lambda: now[0], latency_s=0.5)
    first = feed.poll_once()
    assert first is not None and fixes == [first]
    assert (first.lat_deg, first.lon_deg, first.depth_m, first.horizontal_std_m) == (63.422, 10.424, 10.2, 0.5)
    assert first.received_s == 100.0 and first.measured_s == 99.5
    assert feed.poll_once() is None  # the same acoustic round again
    moved = {**fixture("position_acoustic_filtered.json"), "x": 33.0}
    server.routes[("GET", "/api/v1/position/acoustic/filtered")] = moved
    now[0] = 100.25
    assert feed.poll_once().relative.x_m == 33.0
    c = feed.counters
    assert (c.polls, c.fixes, c.stale_repeats, c.depth_sent, c.depth_missing) == (3, 2, 1, 2, 1)
    assert [b for m, p, b in server.received if m == "PUT"] == [{"depth": 4.0, "temp": 12.0}, {"depth": 4.1, "temp": 12.0}]
    # into the plan frame through hardware.frames
    origin = GeoPoint(63.42, 10.42, 0.0)
    assert fix_to_plan_ne(first, origin) == pytest.approx(geodetic_to_plan(GeoPoint(63.422, 10.424), origin)[:2])
    assert fix_to_plan_ne(first, origin)[0] == pytest.approx(222.6, abs=0.5)


def test_the_feed_thread_survives_failures_and_stops_promptly(server: FixtureServer) -> None:
    got = threading.Event()

    def on_fix(fix) -> None:
        got.set()
        raise RuntimeError("a buggy consumer")

    server.routes[("GET", "/api/v1/position/global")] = 500
    feed = UgpsFeed(UgpsClient(server.url, timeout_s=0.5), rate_hz=20.0, on_fix=on_fix)
    with feed:
        deadline = time.monotonic() + 5.0
        while feed.counters.failures < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert feed.counters.failures >= 3 and "HTTP 500" in feed.counters.last_error
        server.routes[("GET", "/api/v1/position/global")] = "position_global.json"
        assert got.wait(5.0)
        assert feed.running
    t0 = time.monotonic()
    feed.close()
    assert not feed.running and time.monotonic() - t0 < 1.0
    assert feed.counters.callback_errors == 1 and feed.counters.fixes == 1 and feed.latest is not None
    assert np.isfinite(feed.latest.lat_deg)
