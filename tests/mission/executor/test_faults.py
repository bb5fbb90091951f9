"""Faults during a mission, on the built-in simulator, judged by what the vehicles did.

- one vehicle's link cut for 5 s (simulated) mid-mission: both hold within 1 s of the
  detection, the mission resumes on the operator's command and completes;
- a vehicle that refuses to arm: a clear error with the firmware's reason, nothing moves;
- the ROV disarmed mid-mission by someone else: the boat holds;
- a plan that fails its check: refused before anything is armed.
"""

import json

import numpy as np
import pytest

from coralguide.planfile import parse_plan
from tests.support.flight_harness import OPERATOR_OPTIONS, fly_scenario, planned, wait_for_state
from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.frames import GeoPoint
from hardware.link import LinkOptions, MavlinkLink
from mission.events import MissionState

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight]
SPEEDUP = 10.0
ORIGIN = GeoPoint(56.55, 2.25, 0.0)


@pytest.mark.wall_clock
def test_link_cut_for_5_s_both_hold_then_resume_and_complete():
    resumed = {}

    def cut_and_resume(executor, proxies, snapshots):
        assert wait_for_state(snapshots, "running", 120, after_plan_s=10.0)
        proxies["auv"].drop(5.0 / SPEEDUP)
        assert wait_for_state(snapshots, "holding", 60)
        # wait for the link to come back, then the operator resumes
        for _ in range(400):
            if snapshots[-1].vehicles["auv"].link.connected:
                break
            __import__("time").sleep(0.05)
        resumed["at"] = snapshots[-1].plan_time_s
        executor.resume()

    flight = fly_scenario("open", first="asv", speedup=SPEEDUP, proxied=("auv",), during=cut_and_resume, options=OPERATOR_OPTIONS)
    assert flight.result.completed, flight.result.reason
    detect = next(e for e in flight.events if e.kind == "failsafe" and e.data.get("failsafe") == "link")
    assert "auv" in detect.text and detect.vehicle == "auv"
    boat_hold = next(e for e in flight.events if e.kind == "hold" and e.vehicle == "asv" and e.log_time_s >= detect.log_time_s)
    assert boat_hold.data["ok"] and "mode LOITER done" in boat_hold.text  # the boat keeps station (its default hold)
    took = boat_hold.vehicle_time_s - detect.vehicle_time_s
    assert took <= 1.0, f"the boat held {took:.2f} s after the loss was detected"
    rov_hold = next(e for e in flight.events if e.kind == "hold" and e.vehicle == "auv" and e.log_time_s >= detect.log_time_s)
    assert "unreachable" in rov_hold.text
    states = [s.state.value for s in flight.snapshots]
    assert states.index("holding") < len(states) - 1 - states[::-1].index("running"), "it ran again after holding"
    flight.assert_no_contact_in_flight()


@pytest.mark.wall_clock
def test_a_vehicle_that_refuses_to_arm_is_a_clear_error_and_nothing_moves():
    def another_gcs_breaks_the_boat(gate, question):
        if gate != "arm":
            return True
        # between preflight and arming, someone at another station sets WP_SPEED to 0
        link = MavlinkLink(flight_urls["asv"], name="other-gcs", options=LinkOptions(gcs_system_id=254)).start()
        try:
            boat = ArduRoverAdapter(link, plan_origin=ORIGIN)
            boat.wait_heartbeat(10)
            assert boat.params.set("WP_SPEED", 0.0)
        finally:
            link.close()
        return True

    flight_urls = {}

    def remember_the_boats_url(executor, proxies, snapshots):  # the other station connects through the same proxy
        flight_urls["asv"] = proxies["asv"].url

    flight = fly_scenario("open", first="asv", speedup=SPEEDUP, proxied=("asv",), during=remember_the_boats_url,
                          confirm=another_gcs_breaks_the_boat)
    assert flight.result.state is MissionState.FAILED
    assert "asv refused to arm" in flight.result.reason and "WP_SPEED too low" in flight.result.reason
    assert "nothing was moved" in flight.result.reason
    assert not any(s.vehicles["asv"].armed for s in flight.snapshots[-3:]) and not any(s.vehicles["auv"].armed for s in flight.snapshots[-3:])
    assert flight.analysis["states"].get("running", 0) == 0 and flight.analysis["states"].get("approach", 0) == 0, "something flew"


@pytest.mark.wall_clock
def test_rov_disarmed_mid_mission_the_boat_holds():
    def disarm_the_rov(executor, proxies, snapshots):
        assert wait_for_state(snapshots, "running", 120, after_plan_s=8.0)
        link = MavlinkLink(proxies["auv"].url, name="rogue", options=LinkOptions(gcs_system_id=254)).start()
        try:
            rov = ArduSubAdapter(link, plan_origin=ORIGIN)
            rov.wait_heartbeat(10)
            rov.disarm(force=True)
        finally:
            link.close()
        assert wait_for_state(snapshots, "holding", 60)
        executor.abort()

    flight = fly_scenario("open", first="asv", speedup=SPEEDUP, proxied=("auv",), during=disarm_the_rov)
    trigger = next(e for e in flight.events if e.kind == "failsafe" and e.data.get("failsafe") == "disarmed")
    assert trigger.vehicle == "auv"
    hold = next(e for e in flight.events if e.kind == "hold" and e.vehicle == "asv" and e.log_time_s >= trigger.log_time_s)
    assert hold.data["ok"] and "mode LOITER done" in hold.text  # the boat keeps station (its default hold)
    assert flight.result.state is MissionState.ABORTED


def test_a_plan_failing_its_check_is_refused_before_arming():
    raw = json.loads(json.dumps(planned("bop", "asv").raw))
    i = len(raw["t"]) // 2
    raw["vehicles"]["auv"]["position"][i] = [0.0, 0.0, 8.0]  # inside the BOP stack
    bad = parse_plan(raw, "corrupted.json")
    flight = fly_scenario("bop", data=bad, speedup=SPEEDUP)
    assert flight.result.state is MissionState.FAILED and "plan_check" not in flight.result.reason
    assert "violations" in flight.result.reason and "coralguide check" in flight.result.reason
    assert not [e for e in flight.events if e.kind == "arming"], "something was armed"
