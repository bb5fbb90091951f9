"""The tank as the seed paper flew it, on real ArduPilot SITL: two ``ardusub`` binaries.

Instance 0 is the ROV below, instance 1 (system id 2) a BlueROV2 flying the surface role, both
through the launcher and the JSON bridge on this project's world (tether, tank, mock-up).
Judged by truth (SIM_STATE) within the e2e's bounds: the mission completes, nothing touches
anything once arming begins, the tether stays within its length, and each vehicle's mean
deviation per axis is at most 200 mm. As in tests/mission/test_real_sitl.py both ROVs are
registered by their EKF origins (from SITL's simulated GPS: the firmware's own SITL has no
DVL), and preflight must not ask the surface ArduSub for a GPS fix.

Runs only when ARDUPILOT_SITL_DIR points at the binaries; skipped otherwise, saying so.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

import pytest

from coralguide.scenario import load_scenario
from tests.support.flight_harness import fly_on, planned
from sitl.ardupilot.launcher import SITL_DIR_ENV, SKIP_REASON, PairOptions
from sitl.ardupilot.params import Physics
from sitl.ardupilot.session import start_ardupilot

pytestmark = [pytest.mark.timeout(400), pytest.mark.flight, pytest.mark.real_sitl, pytest.mark.wall_clock]
MAX_MEAN_MM = 200.0  # as tests/mission/test_e2e.py


@pytest.fixture(scope="module")
def sitl_dir() -> str:
    folder = os.environ.get(SITL_DIR_ENV)
    if not folder:
        pytest.skip(SKIP_REASON)
    return folder


def test_two_ardusub_binaries_fly_the_tank_with_a_bluerov2_on_the_surface(sitl_dir, tmp_path):
    scenario = load_scenario("tank", asv_vehicle="bluerov2")
    data = planned("tank", asv_vehicle="bluerov2")

    @contextmanager
    def vehicles():
        with start_ardupilot(sitl_dir, scenario, physics=Physics.JSON, workdir=tmp_path, options=PairOptions(speedup=5.0)) as session:
            assert session.pair.asv.spec.binary.name == "ardusub" and session.pair.asv.spec.instance == 1
            yield {"asv": session.asv_url, "auv": session.auv_url}, lambda: {}
            session.check()

    flight = fly_on(vehicles, data, timeout_s=300.0, stop_on_hold=True)
    assert flight.result.completed, f"{flight.result.state}: {flight.result.reason}"
    preflight = {(i.name, i.vehicle): i for i in flight.result.preflight.items}
    assert ("gps_fix", "asv") not in preflight
    assert preflight[("firmware", "asv")].reason.startswith("ArduSub")
    before, during = flight.contacts()
    assert not during, f"contacts during the mission: {during}"
    truth = flight.truth
    assert truth["tether"]["ratio_max"] <= 1.0, f"true tether chord {truth['tether']['ratio_max']:.3f} of its length"
    for vehicle in ("asv", "auv"):
        stats = truth["deviation"][vehicle]
        print(f"tank on two ardusub binaries: {vehicle} mean |dev| N/E/D {stats['mean_abs_mm']} mm, max {stats['max_abs_mm']} mm")
        assert stats["samples"] > 100
        assert max(stats["mean_abs_mm"]) <= MAX_MEAN_MM, f"{vehicle} mean deviation {stats['mean_abs_mm']} mm"
    assert flight.analysis["platforms"]["asv"] == "bluerov2"
