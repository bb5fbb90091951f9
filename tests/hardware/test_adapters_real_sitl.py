"""The adapters against real ArduSub and ArduRover SITL (4.7-dev, their own physics).

Real SITL simulates a GPS for the ROV too, so its EKF sets its own origin (the other frame
path from the built-in simulator's, where this tool sets it): read, mapped to the plan frame,
then GUIDED (refused until the EKF has a position, so waited for), armed, a short dive with
position + velocity targets, POSHOLD/HOLD, disarmed; the boat likewise, a short leg by heading
and speed. Judged by SIM_STATE, the simulator's truth.

Runs only when ARDUPILOT_SITL_DIR points at the binaries; skipped otherwise, saying so.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from coralguide.scenario import load_scenario
from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.frames import FrameMap, GeoPoint, geodetic_to_plan
from hardware.link import MavlinkLink
from hardware.setpoints import Setpoint
from sitl.ardupilot.launcher import SITL_DIR_ENV, SKIP_REASON, PairOptions
from sitl.ardupilot.params import Physics
from sitl.ardupilot.session import start_ardupilot

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight, pytest.mark.real_sitl, pytest.mark.wall_clock]


@pytest.fixture(scope="module")
def sitl_dir() -> str:
    folder = os.environ.get(SITL_DIR_ENV)
    if not folder:
        pytest.skip(SKIP_REASON)
    return folder


def _truth(link: MavlinkLink, origin: GeoPoint) -> np.ndarray:
    sub = link.subscribe("SIM_STATE", maxlen=1)
    got = sub.get(5.0)
    link.unsubscribe(sub)
    assert got is not None, "no SIM_STATE from SITL"
    msg = got[0]
    lat, lon = (msg.lat_int * 1e-7, msg.lon_int * 1e-7) if getattr(msg, "lat_int", 0) else (msg.lat * 1e-7, msg.lon * 1e-7)
    return geodetic_to_plan(GeoPoint(lat, lon, msg.alt), origin)


def test_both_adapters_on_real_sitl(sitl_dir, tmp_path):
    scenario = load_scenario("tank")
    o = scenario.origin
    origin = GeoPoint(o.lat_deg, o.lon_deg, o.alt_m)
    with start_ardupilot(sitl_dir, scenario, physics=Physics.BUILTIN, workdir=tmp_path, options=PairOptions(speedup=5.0)) as session:
        rov_link, boat_link = MavlinkLink(session.auv_url, name="auv").start(), MavlinkLink(session.asv_url, name="asv").start()
        try:
            rov, boat = ArduSubAdapter(rov_link, plan_origin=origin), ArduRoverAdapter(boat_link, plan_origin=origin)
            for adapter in (rov, boat):
                assert adapter.wait_heartbeat(30) is not None
                assert adapter.check_type(adapter.state()) is None
                adapter.streams.request()
            rov.start_pilot_input()
            ready = lambda s: s.ekf is not None and s.ekf.has_absolute_position and s.local_position_ned is not None
            state = rov.wait_vehicle_s(ready, 120.0)
            assert state is not None, "ArduSub's EKF never had a position"
            vehicle_origin = rov.read_origin()
            assert vehicle_origin is not None, "SITL's GPS sets the ROV's origin itself"
            rov.set_frame_map(FrameMap.from_origins(vehicle_origin, origin))
            truth = _truth(rov_link, origin)
            assert np.allclose(rov.state().position_plan_ned[:2], truth[:2], atol=0.5)
            assert boat.wait_vehicle_s(lambda s: s.home is not None or s.ekf is not None and s.ekf.has_absolute_position, 120.0)
            for adapter in (rov, boat):
                for _ in range(40):  # GUIDED is refused until the EKF is ready, and ArduRover drops it again without a home
                    if adapter.set_mode("GUIDED").ok and adapter.wait_vehicle_s(lambda s: s.mode_name != "GUIDED", 2.0) is None:
                        break
                    time.sleep(0.5)
                assert adapter.state().mode_name == "GUIDED"
                assert adapter.arm().ok, adapter.recent_texts(0)
            rov_start, boat_start = _truth(rov_link, origin), _truth(boat_link, origin)
            clock = rov_link.clock
            t0 = clock.now_s()
            while clock.now_s() - t0 < 12.0:
                t = min(clock.now_s() - t0, 8.0)
                rov.send_setpoint(Setpoint(rov_start + [0.0, 0.0, 0.125 * t], np.array([0.0, 0.0, 0.125 if t < 8.0 else 0.0]), None))
                boat.send_heading_speed(0.0, 0.5 if t < 8.0 else 0.0)
                time.sleep(0.1 / clock.rate)
            dived = _truth(rov_link, origin) - rov_start
            assert dived[2] == pytest.approx(1.0, abs=0.3) and np.linalg.norm(dived[:2]) < 0.5
            assert _truth(boat_link, origin)[0] - boat_start[0] > 1.5, "the boat sailed north"
            assert rov.hold().ok and boat.hold().ok
            assert rov.disarm().ok and boat.disarm().ok
        finally:
            rov_link.close()
            boat_link.close()
