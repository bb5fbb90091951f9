"""One implementation of the simulated Underwater GPS's API: the HTTP server and the in-memory
transport (``hardware.ugps_memory``) onto the same ``sitl.ugps_api.UgpsApi`` answer every request
alike, status, reason and body, the errors (404, 400, 405) included."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from coralguide.geodesy import GeoPoint
from hardware.timebase import WALL
from hardware.ugps import UgpsClient, UgpsError
from hardware.ugps_memory import MemoryUgpsTransport
from hardware.ugps_transport import HttpTransport
from sitl.ugps_api import MAX_BODY_BYTES, MEMORY_URL, UgpsApi
from sitl.ugps_model import UgpsErrorModel
from sitl.ugps_server import UgpsServer

pytestmark = pytest.mark.timeout(60)
ORIGIN = GeoPoint(59.9, 10.7, 0.0)


def _json(payload: object) -> bytes:
    return json.dumps(payload).encode()


REQUESTS = [
    ("GET", "/api/", None),
    ("GET", "/api/v1/about", None),
    ("GET", "/api/v1/about?verbose=1", None),  # a query string is ignored
    ("GET", "/api/v1/position/global", None),
    ("GET", "/api/v1/position/master", None),
    ("GET", "/api/v1/position/acoustic/filtered", None),
    ("GET", "/api/v1/position/acoustic/raw", None),
    ("GET", "/api/v1/external/orientation", None),
    ("GET", "/api/v1/no/such/path", None),  # 404
    ("GET", "/api/v2/about", None),  # 404: an API version it does not serve
    ("PUT", "/api/v1/external/depth", _json({"depth": 4.5, "temp": 11.0})),
    ("PUT", "/api/v1/external/depth", _json({"depth": 600.0, "temp": 11.0})),  # 400: out of range
    ("PUT", "/api/v1/external/depth", _json({"depth": True, "temp": 11.0})),  # 400: not a number
    ("PUT", "/api/v1/external/depth", _json({"depth": 4.5})),  # 400: a field missing
    ("PUT", "/api/v1/external/depth", b"{not json"),  # 400
    ("PUT", "/api/v1/external/depth", None),  # 400: no body
    ("PUT", "/api/v1/external/depth", b" " * (MAX_BODY_BYTES + 10)),  # 400: too long
    ("PUT", "/api/v1/external/orientation", _json({"orientation": 123.5})),
    ("PUT", "/api/v1/external/orientation", _json({"orientation": -1})),
    ("PUT", "/api/v1/external/orientation", _json({"orientation": 360.0})),  # 400
    ("PUT", "/api/v1/no/such/path", _json({"x": 1})),  # 404
    ("POST", "/api/v1/external/depth", _json({"depth": 4.5, "temp": 11.0})),  # 405
]


@pytest.fixture(scope="module")
def topside():
    """A topside with a valid fix of a ROV 12 m ahead of the boat: the same API over HTTP and in memory."""
    api = UgpsApi(origin=ORIGIN, seed=4, model=UgpsErrorModel(dropout_every_s=0.0, outlier_probability=0.0))
    for k in range(200):  # 4 s of simulated time at 50 Hz, the depth sent every 0.25 s
        t = k * 0.02
        if k % 12 == 0:
            api.handle("PUT", "/api/v1/external/depth", _json({"depth": 6.0, "temp": 11.0}))
        api.update(t, np.array([12.0, 2.0, 6.0]), np.zeros(3), math.radians(30.0), (0.0, 0.0, 0.0))
    with UgpsServer(api=api) as server:
        yield api, server


@pytest.mark.parametrize(("method", "path", "body"), REQUESTS, ids=[f"{m} {p} {i}" for i, (m, p, _) in enumerate(REQUESTS)])
def test_http_and_memory_give_the_same_answer(topside, method: str, path: str, body: bytes | None) -> None:
    api, server = topside
    over_http = HttpTransport().exchange(method, server.url + path, body, 2.0)
    in_memory = MemoryUgpsTransport(api.handle, WALL).exchange(method, MEMORY_URL + path, body, 2.0)
    assert (in_memory.status, in_memory.reason) == (over_http.status, over_http.reason)
    assert json.loads(in_memory.body) == json.loads(over_http.body)
    assert over_http.status in (200, 400, 404, 405)
    if path.startswith("/api/v1/position/") and over_http.status == 200:
        assert json.loads(over_http.body).get("position_valid", True), "the fixture has a valid fix"


def test_the_client_reads_the_same_over_both(topside) -> None:
    api, server = topside
    http = UgpsClient(server.url, timeout_s=2.0)
    memory = UgpsClient(MEMORY_URL, timeout_s=2.0, transport=MemoryUgpsTransport(api.handle, WALL))
    assert http.about() == memory.about()
    assert http.locator_global() == memory.locator_global()
    assert http.locator_acoustic() == memory.locator_acoustic() and memory.locator_acoustic().valid
    assert http.master() == memory.master()
    errors = []
    for client in (http, memory):
        with pytest.raises(UgpsError) as caught:
            client._request("GET", "/api/v1/no/such/path")
        errors.append((caught.value.kind, str(caught.value).replace(client.base_url, "URL")))
    assert errors[0] == errors[1] and errors[0][0] == "http" and "HTTP 404 Not Found" in errors[0][1]
