"""Real ArduSub and ArduRover SITL binaries, with their own physics and with this project's.

Runs only when ARDUPILOT_SITL_DIR points at a folder with ``ardusub`` and ``ardurover`` (or
``bin/`` or ``build/sitl/bin/`` holding them); skipped otherwise, saying so.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pymap3d
import pytest
from pymavlink import mavutil

from coralguide.scenario import load_scenario
from sitl.ardupilot.launcher import SITL_DIR_ENV, SKIP_REASON, PairOptions
from sitl.ardupilot.params import Physics
from sitl.ardupilot.session import start_ardupilot

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight, pytest.mark.real_sitl, pytest.mark.wall_clock]

MAV_TYPE_SURFACE_BOAT = 11
MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3


@pytest.fixture
def sitl_dir() -> Path:
    folder = os.environ.get(SITL_DIR_ENV)
    if not folder:
        pytest.skip(SKIP_REASON)
    return Path(folder)


def _autopilot_heartbeat(url: str, sysid: int, timeout_s: float = 30.0):  # type: ignore[no-untyped-def]
    """Connect as a GCS (system 255) and return (connection, the autopilot's first heartbeat)."""
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        if (msg is not None and msg.get_srcSystem() == sysid and msg.get_srcComponent() == 1
                and msg.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA):
            return conn, msg
    conn.close()
    raise AssertionError(f"no autopilot heartbeat from system {sysid} on {url} within {timeout_s:g} s")


def _check_heartbeats(session) -> list:  # type: ignore[no-untyped-def]
    conns = []
    for url, sysid, mav_type in ((session.auv_url, 1, MAV_TYPE_SUBMARINE), (session.asv_url, 2, MAV_TYPE_SURFACE_BOAT)):
        conn, heartbeat = _autopilot_heartbeat(url, sysid)
        conns.append(conn)
        assert heartbeat.type == mav_type, f"system {sysid} on {url}: heartbeat type {heartbeat.type}, want {mav_type}"
    return conns


def test_builtin_physics_gives_a_submarine_and_a_boat(sitl_dir: Path, tmp_path: Path) -> None:
    with start_ardupilot(sitl_dir, load_scenario("bop"), physics=Physics.BUILTIN, workdir=tmp_path,
                         options=PairOptions(ready_timeout_s=60.0)) as session:
        conns = _check_heartbeats(session)
        session.check()
        for conn in conns:
            conn.close()


def test_json_physics_runs_both_binaries_on_this_projects_world(sitl_dir: Path, tmp_path: Path) -> None:
    scenario = load_scenario("bop")
    with start_ardupilot(sitl_dir, scenario, physics=Physics.JSON, workdir=tmp_path,
                         options=PairOptions(ready_timeout_s=60.0)) as session:
        conns = _check_heartbeats(session)
        bridge = session.bridge
        assert bridge is not None
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and bridge.world_time_s < 2.0:
            time.sleep(0.1)
        links = bridge.status().links
        assert bridge.world_time_s >= 2.0, f"the world only reached {bridge.world_time_s:.3f} s: {links}"
        assert all(link.counters.frames > 100 and link.present for link in links.values()), links
        # one physics frame per ArduSub loop (SIM_RATE_HZ 400), the world's own step
        assert all(link.frame_rate_hz == 400 for link in links.values()), links
        assert session.world.physics_dt_s == pytest.approx(1 / 400)  # type: ignore[union-attr]
        # the sub's simulated position in the firmware is the one this project's world gave it
        sub = conns[0]
        sub.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                  mavutil.mavlink.MAVLINK_MSG_ID_SIMSTATE, 200_000, 0, 0, 0, 0, 0)
        state = sub.recv_match(type="SIMSTATE", blocking=True, timeout=20.0)
        assert state is not None, "no SIMSTATE from ArduSub"
        with bridge.lock:
            truth = session.world.auv.truth().position_ned  # type: ignore[union-attr]
        o = scenario.origin
        north, east, _ = pymap3d.geodetic2ned(state.lat * 1e-7, state.lng * 1e-7, o.alt_m, o.lat_deg, o.lon_deg, o.alt_m)
        assert abs(north - truth[0]) < 1.0 and abs(east - truth[1]) < 1.0
        session.check()
        for conn in conns:
            conn.close()
