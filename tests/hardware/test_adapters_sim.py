"""The ArduSub and ArduRover adapters against the built-in simulator, over real loopback TCP.

Both vehicles at once: the ROV's EKF origin set by this tool (it has no GPS) and its
registration, the boat's origin from its GPS; GUIDED, arming, a short position+velocity leg
flown by each (judged by the simulator's own truth), hold, disarm; reconnection after the
endpoint is closed and reopened; and MAVLink2 signing accepted with the right key and
refused without it.
"""

import time

import numpy as np
import pytest

from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.frames import FrameMap, GeoPoint
from hardware.link import MavlinkLink
from hardware.setpoints import Setpoint
from hardware.signing import SigningKey
from tests.support.loopback_proxy import LoopbackProxy
from tests.support.sim_fixtures import running_simulator

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight, pytest.mark.wall_clock]
ORIGIN = GeoPoint(56.55, 2.25, 0.0)


def _truth(sim, vehicle):
    return np.asarray(sim.runner.world.vehicle(vehicle).truth().position_ned, dtype=float).copy()


def _connect(url, name):
    return MavlinkLink(url, name=name).start()


def _ready_rov(link):
    rov = ArduSubAdapter(link, plan_origin=ORIGIN)
    assert rov.wait_heartbeat(10) is not None
    rov.streams.request()
    rov.start_pilot_input()
    assert rov.read_origin(timeout_s=1.0) is None, "the simulated ROV has no GPS: no origin until a GCS sets one"
    assert rov.set_origin(ORIGIN) == ORIGIN
    state = rov.wait_until(lambda s: s.local_position_ned is not None and s.ekf is not None and s.ekf.has_absolute_position, 20)
    assert state is not None
    return rov, state


def test_both_vehicles_fly_a_short_leg_hold_and_disarm():
    with running_simulator("open", speedup=4.0, max_wall_s=100) as sim:
        rov_link, boat_link = _connect(sim.urls["auv"], "auv"), _connect(sim.urls["asv"], "asv")
        try:
            rov, state = _ready_rov(rov_link)
            truth = _truth(sim, "auv")
            # registration: the ROV is where the simulator put it (its start)
            rov.set_frame_map(FrameMap.from_origins(state.ekf_origin, ORIGIN).registered(state.local_position_ned, truth, axes="ne"))
            assert np.allclose(rov.state().position_plan_ned[:2], truth[:2], atol=0.05)
            boat = ArduRoverAdapter(boat_link, plan_origin=ORIGIN)
            assert boat.wait_heartbeat(10) and boat.check_type(boat.state()) is None and rov.check_type(rov.state()) is None
            boat.streams.request()
            boat_state = boat.wait_until(lambda s: s.ekf is not None and s.ekf.has_absolute_position and s.global_position is not None, 30)
            assert boat_state is not None and boat.read_origin() is not None, "the boat's origin comes from its GPS"
            assert np.allclose(boat_state.position_plan_ned[:2], _truth(sim, "asv")[:2], atol=1.5)  # GPS error

            for adapter in (rov, boat):
                assert adapter.set_mode("GUIDED").ok
                assert adapter.arm().ok, adapter.recent_texts(0)
            rov_start, boat_start = _truth(sim, "auv"), _truth(sim, "asv")
            clock = rov_link.clock
            t0 = clock.now_s()
            while clock.now_s() - t0 < 8.0:
                t = min(clock.now_s() - t0, 5.0)
                rov.send_setpoint(Setpoint(rov_start + [0.2 * t, 0.0, 0.0], np.array([0.2 if t < 5.0 else 0.0, 0.0, 0.0]), None))
                boat.send_heading_speed(0.0, 0.3 if t < 5.0 else 0.0)
                time.sleep(0.1 / clock.rate)
            rov_moved = _truth(sim, "auv") - rov_start
            assert rov_moved[0] == pytest.approx(1.0, abs=0.15) and abs(rov_moved[1]) < 0.15 and abs(rov_moved[2]) < 0.15
            assert 0.8 < _truth(sim, "asv")[0] - boat_start[0] < 2.5, "the boat sailed north at 0.3 m/s"

            assert rov.hold().ok and rov.state().mode_name == "POSHOLD"
            assert boat.hold().ok and boat.state().mode_name == "LOITER", "a boat holds by keeping station (its default hold)"
            assert rov.disarm().ok and boat.disarm().ok
            assert not rov.state().armed and not boat.state().armed
        finally:
            rov_link.close()
            boat_link.close()


def test_refusals_come_back_with_the_firmwares_reason():
    with running_simulator("open", speedup=4.0, max_wall_s=60) as sim:
        link = _connect(sim.urls["auv"], "auv")
        try:
            rov = ArduSubAdapter(link, plan_origin=ORIGIN)
            assert rov.wait_heartbeat(10)
            refused = rov.set_mode("GUIDED")  # no origin yet: no position
            assert not refused.ok and any("requires position" in t for t in refused.texts), refused
            with pytest.raises(ValueError, match="no mode 'LOITER'"):
                rov.set_mode("LOITER")
        finally:
            link.close()


def test_link_reconnects_after_the_endpoint_closes_and_reopens():
    with running_simulator("open", speedup=2.0, max_wall_s=60) as sim:
        proxy = LoopbackProxy(sim.ports["auv"])
        link = _connect(proxy.url, "auv")
        try:
            rov = ArduSubAdapter(link, plan_origin=ORIGIN)
            heard = []
            link.subscribe("ATTITUDE", callback=lambda m, w: heard.append(w), maxlen=0)
            assert rov.wait_heartbeat(10)
            proxy.close(1.0)
            assert rov.wait_until(lambda s: not link.connected, 10) is not None
            closed_at = time.monotonic()
            assert rov.wait_until(lambda s: link.connected and heard and heard[-1] > closed_at + 0.5, 15) is not None
            assert link.stats_snapshot().reconnects >= 1
        finally:
            link.close()
            proxy.stop()


def test_signing_right_key_accepted_wrong_or_none_refused():
    key = SigningKey.from_passphrase("coralguide test key")
    with running_simulator("open", speedup=2.0, max_wall_s=60) as sim:
        gcs = _connect(sim.urls["auv"], "auv")
        rogue_link = _connect(sim.urls["auv"], "rogue")
        wrong_link = _connect(sim.urls["auv"], "wrong")
        try:
            rov = ArduSubAdapter(gcs, plan_origin=ORIGIN)
            rogue = ArduSubAdapter(rogue_link, plan_origin=ORIGIN)
            wrong = ArduSubAdapter(wrong_link, plan_origin=ORIGIN)
            for adapter in (rov, rogue, wrong):
                assert adapter.wait_heartbeat(10)
            rov.setup_signing(key)
            wrong_link.enable_signing(SigningKey.from_passphrase("not the key"), require=False)
            rov.start_pilot_input()
            assert rov.set_origin(ORIGIN) is not None, "signed commands are answered"
            assert rov.wait_until(lambda s: s.ekf is not None and s.ekf.has_absolute_position, 20)
            assert rov.arm().ok
            for stranger in (rogue, wrong):
                outcome = stranger.disarm()
                assert not outcome.ok and outcome.outcome.timed_out, "an unsigned or wrongly signed disarm must be ignored"
            assert rov.state().armed
            # only the few unsigned frames already in flight when the vehicle took the key are refused
            assert gcs.signing_counts["good"] > 100 and gcs.signing_counts["rejected"] <= 5
            assert rov.disarm().ok
        finally:
            for link in (gcs, rogue_link, wrong_link):
                link.close()
