"""Real ArduSub and ArduRover through the JSON bridge fly a plan as the built-in simulator does.

One plan (``bop``) is flown by the same small ground station (``plan_flier``) through the
real firmware on this project's world and through the built-in simulator; the mean
deviation from the plan per axis, judged by SIM_STATE truth, must be within 2x of each
other for both vehicles. The same bridge flight checks that the depth ArduSub reports is
the true depth from boot, through arming and a 7.5 m dive, to the end of the plan (it was
4.5 m off when the ROV booted at its start depth, issue 15).

Runs only when ARDUPILOT_SITL_DIR points at the binaries; skipped otherwise, saying so.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from coralguide.planner import plan
from coralguide.scenario import load_scenario
from plan_flier import SETPOINT_PERIOD_S, PlanFlier, VehicleFlight, tracks_from_plan
from tests.support.sim_fixtures import running_simulator
from sitl.ardupilot.launcher import SITL_DIR_ENV, SKIP_REASON, PairOptions
from sitl.ardupilot.params import Physics
from sitl.ardupilot.session import start_ardupilot

pytestmark = [pytest.mark.timeout(420), pytest.mark.flight, pytest.mark.real_sitl, pytest.mark.wall_clock]

SCENARIO = "bop"
SPEEDUP = 8.0  # asked of both simulators; the bridge achieves about 7x on two shared cores
RATIO_MAX = 2.0
AXES = "NED"


@pytest.fixture(scope="module")
def sitl_dir() -> Path:
    folder = os.environ.get(SITL_DIR_ENV)
    if not folder:
        pytest.skip(SKIP_REASON)
    return Path(folder)


@pytest.fixture(scope="module")
def bop_plan():  # type: ignore[no-untyped-def]
    return plan(load_scenario(SCENARIO))


@pytest.fixture(scope="module")
def bridge_flights(sitl_dir: Path, bop_plan, tmp_path_factory: pytest.TempPathFactory) -> dict[str, VehicleFlight]:  # type: ignore[no-untyped-def]
    with start_ardupilot(sitl_dir, load_scenario(SCENARIO), physics=Physics.JSON,
                         workdir=tmp_path_factory.mktemp("bridge"), options=PairOptions(speedup=SPEEDUP)) as session:
        flights = PlanFlier({"auv": session.auv_url, "asv": session.asv_url}, tracks_from_plan(bop_plan.data),
                            boot_timeout_s=150.0).fly(timeout_s=330.0)
        session.check()
    return flights


@pytest.fixture(scope="module")
def builtin_flights(bop_plan) -> dict[str, VehicleFlight]:  # type: ignore[no-untyped-def]
    with running_simulator(SCENARIO, speedup=SPEEDUP, max_wall_s=300.0) as sim:
        return PlanFlier(sim.urls, tracks_from_plan(bop_plan.data), boot_timeout_s=150.0).fly(timeout_s=280.0)


def _floor_m(bop_plan, vehicle: str) -> float:  # type: ignore[no-untyped-def]
    """Half the way the vehicle goes between two 10 Hz setpoints at the plan's top speed: a
    mean deviation below this says nothing about the simulator behind it."""
    top_speed = float(np.max(np.linalg.norm(bop_plan.data.velocity[vehicle], axis=1)))
    return 0.5 * top_speed * SETPOINT_PERIOD_S


def test_arduSub_reports_the_true_depth_through_boot_arming_a_dive_and_the_plan(bridge_flights) -> None:  # type: ignore[no-untyped-def]
    rov = bridge_flights["auv"]
    reports = rov.reported_vs_truth
    t = np.array([r.time_s for r in reports])
    reported_d = np.array([r.reported_ned[2] for r in reports])
    true_d = np.array([r.truth_ned[2] for r in reports])
    armed_at = rov.phase_end_s["arm"]
    # the record covers the boot on the surface, the arming and the dive to 7.5 m
    assert t.min() < armed_at - 5.0 and true_d[t < armed_at].max() < 0.05, "the ROV did not boot on the surface"
    assert true_d.max() > 7.0
    error_m = np.abs(reported_d - true_d)
    assert error_m.max() < 0.15, (
        f"ArduSub's depth is off by up to {error_m.max():.2f} m (at {t[error_m.argmax()]:.1f} s, true depth "
        f"{true_d[error_m.argmax()]:.2f} m); the mean error is {error_m.mean():.3f} m"
    )
    assert error_m.mean() < 0.05


@pytest.mark.parametrize("vehicle", ["asv", "auv"])
def test_position_and_heading_reported_are_the_truth_from_boot_on(bridge_flights, vehicle: str) -> None:  # type: ignore[no-untyped-def]
    """What the firmware sets up at boot (its EKF origin from SITL's GPS, the boat's home at its
    first fix, the compass, the gyros) leaves no offset: reports agree with the world's truth."""
    reports = bridge_flights[vehicle].reported_vs_truth
    assert len(reports) > 100
    horizontal_m = np.array([np.linalg.norm(r.reported_ned[:2] - r.truth_ned[:2]) for r in reports])
    assert np.median(horizontal_m) < 0.1, np.percentile(horizontal_m, [50, 90, 100])
    yaw_error = np.array([abs(math.remainder(r.reported_yaw_rad - r.truth_yaw_rad, 2 * math.pi))
                          for r in reports if r.reported_yaw_rad is not None])
    assert len(yaw_error) > 100 and math.degrees(np.median(yaw_error)) < 2.0, np.degrees(np.percentile(yaw_error, [50, 90, 100]))


@pytest.mark.parametrize("vehicle", ["asv", "auv"])
def test_the_bridge_tracks_the_plan_within_2x_of_the_builtin_simulator(bridge_flights, builtin_flights, bop_plan,
                                                                         vehicle: str) -> None:  # type: ignore[no-untyped-def]
    bridge = bridge_flights[vehicle].mean_abs_deviation_ned_m()
    builtin = builtin_flights[vehicle].mean_abs_deviation_ned_m()
    floor = _floor_m(bop_plan, vehicle)
    axes = 2 if vehicle == "asv" else 3  # the boat's depth is 0 on both
    table = ", ".join(f"{AXES[k]} {1000 * bridge[k]:.0f} vs {1000 * builtin[k]:.0f} mm" for k in range(axes))
    for k in range(axes):
        a, b = max(bridge[k], floor), max(builtin[k], floor)
        assert max(a, b) <= RATIO_MAX * min(a, b), f"{vehicle} mean deviation, bridge vs built-in: {table}"


def test_the_rov_ends_at_its_goal_through_the_bridge(bridge_flights) -> None:  # type: ignore[no-untyped-def]
    assert bridge_flights["auv"].end_distance_m() < 0.3
