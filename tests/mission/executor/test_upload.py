"""`coralguide upload`: each vehicle's mission through MAVSDK's mission_raw, into the simulator."""

import socket

import pytest

from coralguide.export import vehicle_mission
from mission.upload import UploadError, _mavsdk_url, upload
from tests.support.mission_samples import planned
from tests.support.sim_fixtures import running_simulator

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight, pytest.mark.wall_clock]


def test_both_missions_land_on_their_vehicles():
    plan = planned("bop")
    with running_simulator("bop", speedup=2.0, max_wall_s=60) as sim:
        reports = upload(plan, {"asv": sim.urls["asv"], "auv": sim.urls["auv"]})
        for report in reports:
            expected = vehicle_mission(plan.raw, report.vehicle)
            stored = sim.runner.autopilots[report.vehicle].mission.items
            assert report.items == len(stored) >= len(expected.items)
            assert report.system_id == {"asv": 2, "auv": 1}[report.vehicle]


def test_a_vehicle_not_heard_is_named():
    plan = planned("open")
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        silent = f"udpout:127.0.0.1:{probe.getsockname()[1]}"
    with running_simulator("open", speedup=2.0, max_wall_s=60) as sim:
        with pytest.raises(UploadError, match="auv: "):
            upload(plan, {"asv": sim.urls["asv"], "auv": silent}, discover_timeout_s=2.0)


def test_connection_strings_in_mavsdks_spelling():
    assert _mavsdk_url("tcp:127.0.0.1:5760") == "tcpout://127.0.0.1:5760"
    assert _mavsdk_url("udpin:0.0.0.0:14550") == "udpin://0.0.0.0:14550"
    assert _mavsdk_url("/dev/ttyACM0,57600") == "serial:///dev/ttyACM0:57600"
    with pytest.raises(UploadError):
        _mavsdk_url("bluetooth:x")
