"""The built-in simulator end to end, through real pymavlink clients on loopback TCP."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from coralguide.cli_parsers import parse_current, parse_variation
from sitl.runner import SimulatorConfig, SimulatorRunner, open_endpoints
from coralguide.scenario import load_scenario

from tests.support.sim_fixtures import running_simulator

pytestmark = [pytest.mark.timeout(90), pytest.mark.flight, pytest.mark.wall_clock]

GCS_SYSID = 255


def _connect(url: str) -> mavutil.mavfile:
    conn = mavutil.mavlink_connection(url, source_system=GCS_SYSID, source_component=190, autoreconnect=False)
    hb = conn.wait_heartbeat(timeout=10)
    assert hb is not None, f"no heartbeat on {url}"
    return conn


def _recv(conn: mavutil.mavfile, kind: str, timeout_s: float = 10.0, condition=lambda m: True):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and condition(msg):
            return msg
    return None


def _command(conn, command: int, *params: float, timeout_s: float = 5.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, 1, command, 0, *p)
    return _recv(conn, "COMMAND_ACK", timeout_s, lambda m: m.command == command)


def test_each_vehicle_is_its_own_mavlink_system_of_the_right_type():
    with running_simulator(speedup=5.0) as sim:
        auv = _connect(sim.urls["auv"])
        asv = _connect(sim.urls["asv"])
        hb_auv = _recv(auv, "HEARTBEAT", condition=lambda m: m.get_srcSystem() == 1)
        hb_asv = _recv(asv, "HEARTBEAT", condition=lambda m: m.get_srcSystem() == 2)
        assert hb_auv.type == mavutil.mavlink.MAV_TYPE_SUBMARINE
        assert hb_asv.type == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
        assert hb_auv.autopilot == hb_asv.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert mavutil.mode_string_v10(hb_auv) == "MANUAL"
        assert not hb_auv.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        auv.close()
        asv.close()


def test_guided_rov_flies_to_a_local_target_and_the_boat_to_a_global_one():
    with running_simulator("open", speedup=8.0) as sim:
        auv = _connect(sim.urls["auv"])
        origin = sim.runner.scenario.origin
        # ArduSub has no GPS: it needs the EKF origin before GUIDED.
        auv.mav.set_gps_global_origin_send(1, int(origin.lat_deg * 1e7), int(origin.lon_deg * 1e7), int(origin.alt_m * 1000))
        assert _recv(auv, "GPS_GLOBAL_ORIGIN", 10) is not None
        # GUIDED is refused until the EKF has started and has a position: retry, as a GCS does.
        guided = None
        deadline = time.monotonic() + 15
        while guided is None and time.monotonic() < deadline:
            auv.set_mode("GUIDED")
            guided = _recv(auv, "HEARTBEAT", 1.0, lambda m: m.get_srcSystem() == 1 and mavutil.mode_string_v10(m) == "GUIDED")
        assert guided is not None, "ArduSub never entered GUIDED"
        start = _recv(auv, "LOCAL_POSITION_NED", 10)
        target = (start.x + 3.0, start.y - 2.0, start.z + 1.0)

        def keep_pilot_alive():
            auv.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            auv.mav.manual_control_send(1, 0, 0, 500, 0, 0)

        deadline = time.monotonic() + 20
        ack = None
        while time.monotonic() < deadline and (ack is None or ack.result != 0):
            keep_pilot_alive()
            ack = _command(auv, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=1.0)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
        mask = 0b0000_1111_1111_1000  # position only
        closest = math.inf
        deadline = time.monotonic() + 30
        sent_s = -math.inf
        while time.monotonic() < deadline and closest > 0.3:
            keep_pilot_alive()
            if time.monotonic() - sent_s > 0.5:  # re-sent fast, a position-only target crawls (as on ArduSub)
                auv.mav.set_position_target_local_ned_send(0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, mask, *target, 0, 0, 0, 0, 0, 0, 0, 0)
                sent_s = time.monotonic()
            pos = _recv(auv, "LOCAL_POSITION_NED", 1.0)
            if pos is not None:
                closest = min(closest, math.dist((pos.x, pos.y, pos.z), target))
        assert closest <= 0.3, f"the ROV came no closer than {closest:.2f} m to its target"
        hb = _recv(auv, "HEARTBEAT", 5, lambda m: m.get_srcSystem() == 1)
        assert hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED, "the pilot-input failsafe disarmed a vehicle that was fed MANUAL_CONTROL"
        auv.close()

        # The boat has GPS: its EKF sets its own origin once the fix is good.
        asv = _connect(sim.urls["asv"])
        fix = _recv(asv, "GPS_RAW_INT", 10, lambda m: m.fix_type >= 3)
        assert fix is not None, "the boat reports no 3D GPS fix"
        here = _recv(asv, "GLOBAL_POSITION_INT", 10)
        goal_lat = here.lat + int(round(6.0 / 111_320.0 * 1e7))  # 6 m north
        armed = False
        deadline = time.monotonic() + 25
        while not armed and time.monotonic() < deadline:
            asv.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            asv.set_mode("GUIDED")
            ack = _command(asv, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=1.0)
            armed = ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
        assert armed, "the boat never armed in GUIDED"
        mask = 0b0000_1111_1111_1000
        best = math.inf
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and best > 1.5:
            asv.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            asv.mav.set_position_target_global_int_send(0, 2, 1, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, goal_lat, here.lon, 0, 0, 0, 0, 0, 0, 0, 0, 0)
            pos = _recv(asv, "GLOBAL_POSITION_INT", 1.0)
            if pos is not None:
                best = min(best, abs(pos.lat - goal_lat) * 111_320.0 / 1e7 + abs(pos.lon - here.lon) * 1e-7 * 111_320.0 * math.cos(math.radians(pos.lat * 1e-7)))
        assert best <= 1.5, f"the boat came no closer than {best:.2f} m to its GPS target"
        asv.close()


def test_runner_reports_events_and_stops_on_duration():
    endpoints = open_endpoints({"asv": ["udpin:127.0.0.1:0"], "auv": ["udpin:127.0.0.1:0"]})
    with SimulatorRunner(load_scenario("tank"), endpoints, SimulatorConfig(speedup=0)) as runner:
        stats = runner.run(lambda: False, duration_s=5.0)
        assert stats.sim_s == pytest.approx(5.0, abs=runner.dt_s)
        assert stats.ticks == round(5.0 / runner.dt_s)


def test_bad_options_are_refused_with_the_option_named():
    with pytest.raises(ValueError, match="--current"):
        parse_current("0.2,0")
    with pytest.raises(ValueError, match="--current"):
        parse_current("a,b,c")
    assert parse_current("0.2,-0.1,0") == (0.2, -0.1, 0.0)
    with pytest.raises(ValueError, match="--auv"):
        open_endpoints({"auv": ["serial:/dev/ttyACM0"]})
    taken = open_endpoints({"auv": ["tcpin:127.0.0.1:0"]})
    try:
        port = taken["auv"][0].port
        with pytest.raises(ValueError, match="pick another port"):
            open_endpoints({"auv": [f"tcpin:127.0.0.1:{port}"]})
    finally:
        taken["auv"][0].close()


def test_the_current_wanders_around_its_mean_when_asked_to():
    endpoints = open_endpoints({"asv": ["udpin:127.0.0.1:0"], "auv": ["udpin:127.0.0.1:0"]})
    config = SimulatorConfig(speedup=0, current_ned=(0.3, 0.0, 0.0), current_variation=(0.05, 20.0), seed=4)
    with SimulatorRunner(load_scenario("open"), endpoints, config) as runner:
        samples = [runner.world.current.velocity_ned(t) for t in range(0, 600, 5)]
    north = [s[0] for s in samples]
    assert abs(sum(north) / len(north) - 0.3) < 0.03
    assert 0.02 < (max(north) - min(north)) < 0.5
    assert parse_variation("0.05,60") == (0.05, 60.0)
    with pytest.raises(ValueError, match="--current-variation"):
        parse_variation("0.05")


@pytest.mark.parametrize("stall_wall_s", [0.04, 0.3, 2.0])
def test_a_stalled_loop_never_catches_up_in_a_burst_of_more_than_half_a_simulated_second(stall_wall_s):
    """At speed-up 10 a stall of 0.3 wall s is 3 simulated s: caught up flat out, the ground
    station could not pace its heartbeats and pilot input through it (the failsafes fire)."""
    wall = [0.0]
    endpoints = open_endpoints({"asv": ["udpin:127.0.0.1:0"], "auv": ["udpin:127.0.0.1:0"]})
    config = SimulatorConfig(speedup=10.0)

    def sleep(s: float) -> None:
        wall[0] += s

    with SimulatorRunner(load_scenario("open"), endpoints, config, wall_clock=lambda: wall[0], sleep=sleep) as runner:
        tick, trace = runner.tick, []

        def slow_tick() -> None:
            tick()
            wall[0] += 1e-4 + (stall_wall_s if len(trace) == 100 else 0.0)  # one tick stalls the loop
            trace.append((wall[0], runner.world.time_s))

        runner.tick = slow_tick
        runner.run(lambda: len(trace) >= 300)
    # the most simulated time run within any 10 ms of wall time after the stall
    burst = max(s1 - s0 for (w0, s0) in trace[100:] for (w1, s1) in trace[100:] if 0 <= w1 - w0 <= 0.01)
    assert burst <= 0.5 + 2 * runner.dt_s, f"{burst:.2f} simulated s in 10 ms of wall time after a {stall_wall_s} s stall"
    (w0, s0), (w1, s1) = trace[200], trace[-1]
    assert (s1 - s0) / (w1 - w0) == pytest.approx(10.0, rel=0.05), "and after it, paced at the speed-up again"
