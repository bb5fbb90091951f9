"""The tank flown as the seed paper flew it (its Table II): a BlueROV2 in the surface role.

Two ArduSub personalities on the built-in simulator (system ids 1 and 2): the ROV below, and a
second BlueROV2 held at the surface on its DVL (no GPS), planned and flown as a nonholonomic
surface vehicle. Judged as the e2e flights are, by the simulator's truth (SIM_STATE): the
mission completes, nothing touches anything once arming begins, the tether stays within its
length, each vehicle's mean deviation per axis is at most 200 mm, and the run log's analysis
names the platform that flew the surface role.
"""

from __future__ import annotations

import pytest

from tests.support.flight_harness import fly_scenario, planned

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight]
MAX_MEAN_MM = 200.0  # as tests/mission/test_e2e.py


def test_bluerov2_flies_the_surface_role_in_the_tank():
    data = planned("tank", asv_vehicle="bluerov2")
    assert data.asv_vehicle == "bluerov2"
    flight = fly_scenario("tank", data=data, speedup=10.0, stop_on_hold=True)
    assert flight.result.completed, f"{flight.result.state}: {flight.result.reason}"
    preflight = {(i.name, i.vehicle): i for i in flight.result.preflight.items}
    assert ("gps_fix", "asv") not in preflight, "preflight asked the surface BlueROV2 for a GPS fix"
    assert preflight[("estimator", "asv")].passed and preflight[("registration", "asv")].passed
    assert preflight[("firmware", "asv")].reason.startswith("ArduSub")
    flight.assert_no_contact_in_flight()
    truth = flight.truth
    assert truth["tether"]["ratio_max"] <= 1.0, f"true tether chord {truth['tether']['ratio_max']:.3f} of its length"
    for vehicle in ("asv", "auv"):
        stats = truth["deviation"][vehicle]
        print(f"tank, surface BlueROV2: {vehicle} mean |dev| N/E/D {stats['mean_abs_mm']} mm, max {stats['max_abs_mm']} mm")
        assert stats["samples"] > 100
        assert max(stats["mean_abs_mm"]) <= MAX_MEAN_MM, f"{vehicle} mean deviation {stats['mean_abs_mm']} mm"
    # the surface BlueROV2 floats awash, held a few centimetres down: never below 0.2 m
    assert truth["deviation"]["asv"]["max_abs_mm"][2] <= 200.0
    assert flight.analysis["platforms"] == {"asv": "bluerov2", "auv": "bluerov2"}
