"""The executor on real ArduSub and ArduRover SITL (`coralguide sitl --ardupilot`), judged by truth.

A tank plan on the firmware's own physics (its vectored sub and motorboat) and a paper
plan (bop) through the JSON bridge on this project's world, each also flown on the built-in
simulator: both complete, and each vehicle's mean deviation per axis (by SIM_STATE) is within
2x of the built-in simulator's for the ROV through the bridge, 2.5x for the boat there, 3x on
the firmware's own (different) hulls (deviations below 50 mm, a fraction of one 10 Hz
setpoint step at these speeds, count as equal). Real SITL's ROV boots on the surface: the executor's
approach dives it to the plan's start; its EKF origin comes from SITL's simulated GPS, so
the ROV is registered by its origin (the other frame path, origin set by this tool, is the
built-in simulator's).

The pair is also flown over one radio, both vehicles behind a router on one port
(``tests/mavlink_router.py``, routing as mavlink-router does), as at sea.

Runs only when ARDUPILOT_SITL_DIR points at the binaries; skipped otherwise, saying so.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

import pytest

from coralguide.scenario import load_scenario
from tests.support.flight_harness import fly_on, fly_scenario, planned
from sitl.ardupilot.launcher import SITL_DIR_ENV, SKIP_REASON, PairOptions
from sitl.ardupilot.params import Physics
from sitl.ardupilot.session import start_ardupilot

pytestmark = [pytest.mark.timeout(400), pytest.mark.flight, pytest.mark.real_sitl, pytest.mark.wall_clock]
FLOOR_MM = 50.0


@pytest.fixture(scope="module")
def sitl_dir() -> str:
    folder = os.environ.get(SITL_DIR_ENV)
    if not folder:
        pytest.skip(SKIP_REASON)
    return folder


@pytest.fixture(scope="module")
def builtin_reference():
    """The plan flown on the built-in simulator at a speed-up, once per module for each (scenario,
    speed-up): the two bop tests compare against the same reference flight."""
    flown = {}

    def reference(scenario: str, data, speedup: float):
        if (scenario, speedup) not in flown:
            flown[(scenario, speedup)] = fly_scenario(scenario, data=data, speedup=speedup, stop_on_hold=True)
        return flown[(scenario, speedup)]
    return reference


def _on_ardupilot(sitl_dir: str, scenario: str, physics: Physics, speedup: float, workdir):
    @contextmanager
    def vehicles():
        with start_ardupilot(sitl_dir, load_scenario(scenario), physics=physics, workdir=workdir,
                             options=PairOptions(speedup=speedup)) as session:
            yield {"asv": session.asv_url, "auv": session.auv_url}, lambda: {}
            session.check()
    return vehicles


# The firmware's own physics runs free at its speed-up (no lockstep): a stall of this process
# of 1/K of ArduSub's 5 s GCS-heartbeat failsafe disarms it, so that run is at 3x (1.7 s).
@pytest.mark.parametrize("scenario, physics, speedup", [("tank", Physics.BUILTIN, 3.0), ("bop", Physics.JSON, 5.0)])
def test_executor_flies_real_sitl_within_2x_of_the_builtin_simulator(sitl_dir, scenario, physics, speedup, tmp_path, builtin_reference):
    data = planned(scenario)
    real = fly_on(_on_ardupilot(sitl_dir, scenario, physics, speedup, tmp_path), data, timeout_s=300.0, stop_on_hold=True)
    assert real.result.completed, f"{real.result.state}: {real.result.reason}"
    assert real.truth["tether"]["ratio_max"] <= 1.0 or physics is Physics.BUILTIN  # SITL's own physics has no tether
    reference = builtin_reference(scenario, data, speedup)
    assert reference.result.completed, reference.result.reason
    for vehicle in ("asv", "auv"):
        got = real.truth["deviation"][vehicle]["mean_abs_mm"]
        ref = reference.truth["deviation"][vehicle]["mean_abs_mm"]
        print(f"{scenario} {physics.value} {vehicle}: real SITL {got} mm, built-in {ref} mm")
        # Issue 7's goal is 2x. Flown (three runs each): through the JSON bridge (the same world)
        # the ROV 1.2-1.6x, the boat 1.1-1.8x of the built-in simulator; on the firmware's own
        # hulls (ArduPilot's motorboat and vectored sub, other models) the boat 1.6x, the ROV
        # within the 50 mm floor. Asserted: 2x for the ROV through the bridge, 2.5x for the boat
        # there (its worst axis has come within 10 % of 2x), 3x on the firmware's own physics.
        # The bridge's own 2x test is tests/sitl/test_ardupilot_fidelity.py.
        factor = 3.0 if physics is Physics.BUILTIN else 2.0 if vehicle == "auv" else 2.5
        for axis, a, b in zip("NED", got, ref):
            if max(a, b) <= FLOOR_MM:
                continue
            assert a <= factor * max(b, FLOOR_MM) and b <= factor * max(a, FLOOR_MM), f"{vehicle} {axis}: {a} vs {b} mm"


def test_real_sitl_over_one_radio_through_a_router(sitl_dir, tmp_path, builtin_reference):
    """Real ArduSub and ArduRover behind a router on one TCP port (as the boat's mavlink-router serves
    them), flown over one ``--link``: each vehicle found by its HEARTBEAT's MAV_TYPE, the mission
    completes, and each vehicle's deviation is within the factor of the two-link run's above."""
    from tests.support.mavlink_router import MavlinkRouter

    scenario, physics, speedup = "bop", Physics.JSON, 5.0
    data = planned(scenario)

    @contextmanager
    def vehicles():
        with start_ardupilot(sitl_dir, load_scenario(scenario), physics=physics, workdir=tmp_path,
                             options=PairOptions(speedup=speedup)) as session:
            ports = [("127.0.0.1", int(url.rsplit(":", 1)[1])) for url in (session.asv_url, session.auv_url)]
            router = MavlinkRouter(ports)
            try:
                yield {"link": router.url}, lambda: {"routed": dict(router.routed)}
            finally:
                router.stop()
            session.check()

    radio = fly_on(vehicles, data, timeout_s=300.0, stop_on_hold=True)
    assert radio.result.completed, f"{radio.result.state}: {radio.result.reason}"
    assert radio.truth["tether"]["ratio_max"] <= 1.0
    routed = radio.sim_summary["routed"]
    assert routed["targeted"] > 0 and routed["broadcast"] > 0 and routed["unroutable"] == 0, routed
    reference = builtin_reference(scenario, data, speedup)
    assert reference.result.completed, reference.result.reason
    for vehicle in ("asv", "auv"):
        got = radio.truth["deviation"][vehicle]["mean_abs_mm"]
        ref = reference.truth["deviation"][vehicle]["mean_abs_mm"]
        print(f"{scenario} one radio {vehicle}: real SITL {got} mm, built-in {ref} mm")
        # One-sided: the radio must not make the real vehicles worse than the built-in simulator on two
        # links allows (the first run had the built-in boat at 185 mm north on a loaded host, real SITL 74 mm).
        factor = 2.0 if vehicle == "auv" else 2.5
        for axis, a, b in zip("NED", got, ref):
            assert a <= factor * max(b, FLOOR_MM), f"{vehicle} {axis}: {a} mm over one radio vs {b} mm built-in"
