"""Flights registered and kept on the Water Linked UGPS (mission.executor.ugps), judged by the truth.

The built-in simulator serves the UGPS API from its truth with its documented error model
(sitl/ugps_model.py: range noise, a bearing bias, latency, dropouts, outliers, the topside's
GNSS); the autopilots' estimates err as the ``realistic`` and ``poor`` presets say, and the
vehicles boot for real (tens of seconds) in a current, so the ROV has drifted before the run.
With ``realistic`` the ROV is held within 0.2 m per axis; with ``poor`` the UGPS at least halves
its true deviation against DVL only on the same draw (the draw chosen: docs/ugps.md says on which
``poor`` draws it cannot, and why; ``bench/ugps_accuracy.py`` gives the figures over many).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from coralguide.planfile import parse_plan
from coralguide.planner import PlannerOptions, plan as make_plan
from coralguide.scenario import load_scenario
from coralguide.uncertainty import budget_of_option
from tests.support.flight_harness import DEFAULT_OPTIONS, fly_scenario, planned
from mission.executor.preflight import PreflightOptions

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight]
CURRENT = (0.08, 0.05, 0.0)
# On the wall clock (the HTTP flight) a fix is stamped on the ROV's clock when it is read: at a
# speed-up of K a wall millisecond of HTTP or scheduling is K of them in vehicle time, and at
# 0.5 m/s each 0.1 s is 5 cm along the track. In virtual time (the others) there is no such delay.
SPEEDUP = 4.0
RTK_TOPSIDE_M = 0.02  # the topside's GNSS, 1-sigma per axis: an RTK receiver (the model's default, 0.3 m, is a plain one)
POOR_SEED = 3  # a poor draw that can halve (see the poor test's docstring)


def _fly(plan, registration: str, estimation: str, *, ugps: bool, seed: int = 1, gnss_sigma_m: float = 0.3, clock: str = "virtual"):
    """In virtual time (the UGPS in memory, hardware.ugps_memory) unless ``clock="wall"`` (HTTP on loopback)."""
    options = replace(DEFAULT_OPTIONS, preflight=PreflightOptions(auv_registration=registration))
    return fly_scenario("bop", data=plan, options=options, current=CURRENT, ugps=ugps, fast_boot=False, speedup=SPEEDUP,
                        world={"estimation_error": estimation, "seed": seed, "ugps_gnss_sigma_m": gnss_sigma_m}, clock=clock)


def _realistic_plan():
    budgeted = make_plan(load_scenario("bop"), PlannerOptions(first_vehicle="auv", uncertainty=budget_of_option("realistic,k=1")))
    return parse_plan(budgeted.plan, "bop-auv-realistic-k1")


def _rov_true_mean_mm(flight) -> np.ndarray:
    return np.asarray(flight.truth["deviation"]["auv"]["mean_abs_mm"], dtype=float)


def test_realistic_estimation_registered_and_kept_on_the_ugps_holds_the_rov_within_0_2_m():
    """The USBL's own errors (range noise, bearing bias, latency, dropouts, outliers) with a topside
    whose GNSS is RTK-grade: no USBL places the ROV better than its topside's GNSS (with the
    default 0.3 m the ROV is as far off as that draw: docs/ugps.md). Seed 1 draws a bearing bias
    of 1.27 degrees, inside the model's 1-2; a bias is an error across the line of sight of the
    range times the bias (0.2 m at 9 m for 1.27 degrees) that no filtering of the fixes removes.

    The plan budgets for the boat's ``realistic`` GPS (0.7 m 1-sigma, k = 1; k = 2 has no plan on
    bop: docs/uncertainty.md), as an operator would plan at sea: this draw's boat is 1.4 m off its
    plan by the truth, and on the unbudgeted plan its tether caught the BOP frame's corner in 1 of 4
    flights on the wall clock (and twice in the suite's runs), the ROV itself within 0.1 m each time.
    Flown in virtual time: the UGPS's API in memory, its answers those at the flight's instant."""
    flight = _fly(_realistic_plan(), "ugps", "realistic", ugps=True, gnss_sigma_m=RTK_TOPSIDE_M, seed=1)
    _assert_held_within_0_2_m(flight)
    counters = flight.executor.ugps_corrector.fixes.feed.counters
    assert counters.failures == 0 and counters.fixes > 100, counters


@pytest.mark.wall_clock
def test_the_same_flight_over_http_on_a_loopback_socket():
    """The flight above on the wall clock at speed-up 4, the simulator in a process of its own serving
    the UGPS over HTTP on 127.0.0.1 (the client's default transport, urllib): the same holds."""
    flight = _fly(_realistic_plan(), "ugps", "realistic", ugps=True, gnss_sigma_m=RTK_TOPSIDE_M, seed=1, clock="wall")
    _assert_held_within_0_2_m(flight)
    client = flight.executor.ugps_corrector.fixes.feed.client
    assert client.base_url.startswith("http://127.0.0.1:") and type(client.transport).__name__ == "HttpTransport"


def _assert_held_within_0_2_m(flight) -> None:
    assert flight.result.completed, flight.result.reason
    registered = next(e for e in flight.events if e.kind == "registration" and e.data.get("how") == "ugps")
    assert registered.data["sigma_m"] < 0.5
    corrections = [e for e in flight.events if e.kind == "ugps" and "correction_ne" in e.data]
    assert corrections, "the map was kept on the fixes"
    mean = _rov_true_mean_mm(flight)
    assert np.all(mean <= 200.0), f"ROV true mean deviation N/E/D {mean} mm"
    flight.assert_no_contact_in_flight()


def _flown_to_the_end(flight) -> bool:
    """The executor flew the plan to its end: done, or failed only for a contact on the way (in
    ``poor`` the boat's own GPS is metres off, and the tether may touch the BOP: reported, judged
    elsewhere) - not aborted, not held."""
    return flight.result.completed or flight.result.reason.startswith("plan flown")


def test_poor_estimation_the_ugps_at_least_halves_the_rov_true_deviation_against_dvl_only_on_the_same_draw():
    """``poor`` (the ROV's DVL 2 % scale, 4 degrees of heading, a wandering 0.01 m/s bias; the boat
    on a 2 m GPS) flown twice on the same draw (seed 3: the estimation errors, the USBL's errors,
    the sea): DVL only, registered by ``origin``, and DVL + UGPS (RTK-grade topside), registered
    and kept on the fixes. Judged by the truth, per horizontal axis: the ROV's true mean |deviation|
    with UGPS at most half of DVL only's, on north and on east alike (the stricter reading; on this
    draw both axes carry dead-reckoning drift). Down is the pressure sensor's, the same in both.

    Not every ``poor`` draw can halve (docs/ugps.md, figures): on a draw whose boat GPS is 4-5 m
    off, the tether holds the ROV off its plan whatever it knows; and the simulated ArduSub's EKF
    flags the DVL's bias on some (the executor holds both runs alike). Seed 3 is neither: its boat
    is about 2 m off, within the tether's slack; measured (bench/ugps_accuracy.py): N/E 481/314 mm
    DVL only, 101/79 with UGPS (the poor draws flown to the end: 4 of 5 halve)."""
    plan = planned("bop", "auv")
    dvl = _fly(plan, "origin", "poor", ugps=False, gnss_sigma_m=RTK_TOPSIDE_M, seed=POOR_SEED)
    ugps = _fly(plan, "ugps", "poor", ugps=True, gnss_sigma_m=RTK_TOPSIDE_M, seed=POOR_SEED)
    for name, flight in (("DVL only", dvl), ("DVL + UGPS", ugps)):
        assert _flown_to_the_end(flight), f"{name}: {flight.result.reason}"
    corrections = [e for e in ugps.events if e.kind == "ugps" and "correction_ne" in e.data]
    assert corrections, "the map was kept on the fixes"
    dvl_mm, ugps_mm = _rov_true_mean_mm(dvl)[:2], _rov_true_mean_mm(ugps)[:2]
    assert np.all(ugps_mm <= 0.5 * dvl_mm), f"ROV true mean deviation N/E: DVL only {dvl_mm} mm, DVL + UGPS {ugps_mm} mm"
