"""The operator's commands during a mission, on the built-in simulator: pause and resume,
return to the start, an obstacle reported (a replan around it)."""

import numpy as np
import pytest

from coralguide.planfile import parse_plan
from coralguide.verify import check_plan
from tests.support.flight_harness import fly_scenario, wait_for_state

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight, pytest.mark.wall_clock]
SPEEDUP = 10.0


def test_pause_stops_the_plan_clock_with_both_in_guided_and_resume_finishes():
    marks = {}

    def pause_then_resume(executor, proxies, snapshots):
        assert wait_for_state(snapshots, "running", 120, after_plan_s=5.0)
        executor.pause()
        assert wait_for_state(snapshots, "paused", 30)
        first = snapshots[-1]
        import time
        time.sleep(0.5)  # 5 simulated seconds
        marks["paused"] = (first, snapshots[-1])
        executor.resume()

    flight = fly_scenario("open", first="asv", speedup=SPEEDUP, during=pause_then_resume, stop_on_hold=False)
    assert flight.result.completed, flight.result.reason
    before, after = marks["paused"]
    assert after.vehicle_time_s - before.vehicle_time_s > 2.0
    assert abs(after.plan_time_s - before.plan_time_s) < 0.3, "the plan clock ran while paused"
    assert after.clock_rate == 0.0 and {after.vehicles[v].mode for v in ("asv", "auv")} == {"GUIDED"}


def test_return_to_start_replans_to_the_starts_and_ends_there():
    def go_back(executor, proxies, snapshots):
        assert wait_for_state(snapshots, "running", 120, after_plan_s=8.0)
        executor.return_to_start()

    flight = fly_scenario("open", first="asv", speedup=SPEEDUP, during=go_back)
    assert flight.result.completed and "returned to the start" in flight.result.reason
    assert flight.result.replans == 1
    final = flight.snapshots[-1]
    for vehicle in ("asv", "auv"):
        where = np.asarray(final.vehicles[vehicle].autopilot.position_ned)
        start = flight.plan.position[vehicle][0]
        assert np.linalg.norm((where - start)[:2]) < 1.0, f"{vehicle} ended {where} for a start at {start}"


def test_an_obstacle_reported_ahead_is_planned_around():
    def report(executor, proxies, snapshots):
        assert wait_for_state(snapshots, "running", 120, after_plan_s=4.0)
        now = snapshots[-1]
        goal = flight_plan.position["auv"][-1]
        here = np.asarray(now.vehicles["auv"].autopilot.position_ned)
        middle = (here + goal) / 2.0
        executor.report_obstacle({"type": "sphere", "center": [float(middle[0]), float(middle[1]), float(middle[2])], "radius": 0.6})

    from tests.support.flight_harness import planned
    flight_plan = planned("open", "asv")
    flight = fly_scenario("open", data=flight_plan, speedup=SPEEDUP, during=report)
    assert flight.result.completed, flight.result.reason
    assert flight.result.replans == 1 and flight.analysis["replans"]["RFRQ"] == 1
    replanned = next(e for e in flight.events if e.kind == "replan" and "plan" in e.data)
    new_plan = parse_plan(replanned.data["plan"], "replan")
    assert len(new_plan.world.obstacles) == len(flight_plan.world.obstacles) + 1
    assert check_plan(new_plan).ok
    flight.assert_no_contact_in_flight()
