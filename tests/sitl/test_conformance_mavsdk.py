"""Conformance with MAVSDK 4 (the ``mavsdk`` package: a ctypes binding of MAVSDK's C++ core).

One MAVSDK instance connects to both simulated vehicles (``tcpout://`` to each TCP
server) and sees one ``System`` per system id. The tests use MAVSDK's own plugins the
way an application would against ArduSub and ArduRover:

- Telemetry (armed, flight mode, position, health, GPS global origin), Action (arm,
  set_gps_global_origin, goto_location), ManualControl (pilot input), MavlinkDirect (the
  MAVLink passthrough, for what MAVSDK has no API for).
- MAVSDK maps ArduPilot modes for Copter, Plane and Rover only. The boat (SURFACE_BOAT)
  gets the Rover table: MANUAL is ``FlightMode.MANUAL``, GUIDED is ``OFFBOARD``, and
  ``goto_location`` first switches it to GUIDED itself. For a SUBMARINE MAVSDK reads the
  mode through its Copter table (GUIDED is 4 in both, so GUIDED shows as ``OFFBOARD``;
  MANUAL 19 shows as UNKNOWN) and refuses to *set* any mode ("Cannot translate flight mode
  to ArduPilot mode, for MAV_TYPE: 12"), so the ROV is put in GUIDED with
  MAV_CMD_DO_SET_MODE through MavlinkDirect, after which ``goto_location`` (a
  MAV_CMD_DO_REPOSITION, COMMAND_INT, frame GLOBAL_INT) works unchanged.
- MAVSDK identifies itself as system 245 by default; ArduSub accepts MANUAL_CONTROL only
  from its GCS system id (SYSID_MYGCS, 255) and disarms after FS_PILOT_TIMEOUT (3 s) without
  it. So the instance flying the vehicles is configured as system 255, and a thread feeds
  neutral MANUAL_CONTROL through the ManualControl plugin while the ROV is armed. The last
  test shows what happens to a MAVSDK left at its default id.

The simulator runs at ``SPEEDUP``; MAVSDK's 1 Hz heartbeat (wall time) is then one every
``SPEEDUP`` simulated seconds, inside ArduSub's 5 s GCS failsafe timeout.
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass
from typing import Iterator

import pytest
from pymavlink import mavutil

from conformance_helpers import horizontal_distance_m, offset_location, wait_until
from tests.support.sim_fixtures import RunningSim, running_simulator

# The native binding (mavsdk >= 4); the gRPC-era package (< 4) has none of these names.
from mavsdk import Autopilot, ComponentType, Configuration, ConnectionResult, Mavsdk, MavsdkError, System, Vehicle
from mavsdk.plugins.action import Action, ActionError, ActionResult
from mavsdk.plugins.manual_control import ManualControl
from mavsdk.plugins.mavlink_direct import MavlinkDirect, MavlinkMessage
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, Telemetry

pytestmark = [pytest.mark.timeout(60), pytest.mark.flight, pytest.mark.wall_clock]

SPEEDUP = 3.0
ROV, BOAT = 1, 2  # MAVLink system ids
GCS_SYSTEM_ID, GCS_COMPONENT_ID = 255, 190  # ArduPilot's default SYSID_MYGCS; MAV_COMP_ID_MISSIONPLANNER
MAVSDK_DEFAULT_GCS_SYSTEM_ID = 245
SUB_MODES = {name: number for number, name in mavutil.mode_mapping_sub.items()}  # name -> ArduSub custom_mode


@dataclass
class Peer:
    """A MAVSDK instance and what it discovered."""

    mavsdk: Mavsdk
    systems: dict[int, System]


@dataclass
class Rig:
    sim: RunningSim
    gcs: Peer


def _tcp_url(client_url: str) -> str:
    """``tcp:HOST:PORT`` (what the simulator prints) as a MAVSDK connection URL."""
    return "tcpout://" + client_url.removeprefix("tcp:")


def _connect(urls: list[str], config: Configuration, expected: int) -> Peer:
    instance = Mavsdk(config)
    try:
        for url in urls:
            result = instance.add_any_connection(url)
            assert result == ConnectionResult.SUCCESS, f"MAVSDK could not open {url}: {result!r}"
        found = wait_until(lambda: instance.system_count() >= expected, 10)
        assert found, f"MAVSDK discovered {instance.system_count()} of {expected} systems"
        return Peer(instance, {s.get_system_id(): s for s in instance.get_systems()})
    except BaseException:
        instance.destroy()
        raise


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    with running_simulator("open", speedup=SPEEDUP, max_wall_s=100) as sim:
        config = Configuration.create_manual(GCS_SYSTEM_ID, GCS_COMPONENT_ID, True)
        peer = _connect([_tcp_url(sim.urls["auv"]), _tcp_url(sim.urls["asv"])], config, expected=2)
        try:
            yield Rig(sim, peer)
        finally:
            peer.mavsdk.destroy()
            config.destroy()


class PilotStick:
    """Neutral stick (MANUAL_CONTROL x=y=r=0, z=0.5 -> 500) at 10 Hz through MAVSDK's ManualControl."""

    def __init__(self, system: System) -> None:
        self._control = ManualControl(system)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavsdk-pilot", daemon=True)

        self.error: Exception | None = None

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._control.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
                self._stop.wait(0.1)
        except Exception as exc:  # noqa: BLE001 - reported by __exit__
            self.error = exc

    def __enter__(self) -> "PilotStick":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        assert self.error is None, f"MAVSDK's ManualControl failed: {self.error}"


class HeartbeatWatch:
    """The last HEARTBEAT fields of one system as MAVSDK's MavlinkDirect decodes them."""

    def __init__(self, system: System) -> None:
        self._direct = MavlinkDirect(system)
        self._lock = threading.Lock()
        self._last: dict | None = None
        self._handle = self._direct.subscribe_message("HEARTBEAT", self._on_message)

    def _on_message(self, message: MavlinkMessage, _user_data: object) -> None:
        if message.component_id == 1:
            with self._lock:
                self._last = json.loads(message.fields_json)

    def last(self) -> dict | None:
        with self._lock:
            return self._last

    def close(self) -> None:
        self._direct.unsubscribe_message(self._handle)


def _set_mode_via_passthrough(direct: MavlinkDirect, system_id: int, custom_mode: int) -> int:
    """MAV_CMD_DO_SET_MODE (custom mode) through MavlinkDirect; the COMMAND_ACK result."""
    fields = {
        "target_system": system_id, "target_component": 1, "command": mavutil.mavlink.MAV_CMD_DO_SET_MODE,
        "confirmation": 0, "param1": float(mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
        "param2": float(custom_mode), "param3": 0.0, "param4": 0.0, "param5": 0.0, "param6": 0.0, "param7": 0.0,
    }  # fmt: skip
    command = MavlinkMessage("COMMAND_LONG", GCS_SYSTEM_ID, GCS_COMPONENT_ID, system_id, 1, json.dumps(fields))
    ack = json.loads(direct.send_command(command).fields_json)
    assert ack["command"] == mavutil.mavlink.MAV_CMD_DO_SET_MODE
    return int(ack["result"])


def _arm_when_ready(action: Action, telemetry: Telemetry, timeout_s: float) -> None:
    """``action.arm()`` until the vehicle reports itself armed.

    ArduPilot refuses (FAILED) while pre-arm checks fail, and answers ACCEPTED at once if
    already armed, which a failsafe may undo a moment later: so retry until telemetry agrees.
    """

    def attempt():
        try:
            action.arm()
        except ActionError as exc:
            if exc.result in (ActionResult.FAILED, ActionResult.COMMAND_DENIED):
                return False
            raise
        return wait_until(telemetry.armed, 2.0)

    assert wait_until(attempt, timeout_s, 0.5), "the vehicle never armed"


def _track_until(telemetry: Telemetry, error_m, tolerance_m: float, timeout_s: float) -> float:
    """Poll MAVSDK's position until ``error_m(position)`` <= tolerance or time is up; the best error."""
    best = math.inf

    def probe():
        nonlocal best
        best = min(best, error_m(telemetry.position()))
        return best <= tolerance_m

    wait_until(probe, timeout_s, 0.1)
    return best


def test_mavsdk_discovers_both_vehicles_with_their_types_and_modes(rig: Rig) -> None:
    systems = rig.gcs.systems
    assert set(systems) == {ROV, BOAT}
    rov, boat = systems[ROV], systems[BOAT]
    for system in (rov, boat):
        # A system is listed at its first packet and "connected" at its first heartbeat.
        assert wait_until(system.is_connected, 10) and system.has_autopilot() and 1 in system.component_ids()
        assert system.autopilot_type() == Autopilot.ARDUPILOT
    assert rov.vehicle_type() == Vehicle.SUBMARINE
    watches = {ROV: HeartbeatWatch(rov), BOAT: HeartbeatWatch(boat)}
    try:
        # ArduRover shows INITIALISING (16) for its first seconds, then MANUAL; ArduSub boots in MANUAL.
        assert wait_until(lambda: (watches[BOAT].last() or {}).get("custom_mode") == 0, 10), watches[BOAT].last()
        assert wait_until(lambda: watches[ROV].last(), 5)
        rov_hb, boat_hb = watches[ROV].last(), watches[BOAT].last()
    finally:
        for watch in watches.values():
            watch.close()
    assert rov_hb["type"] == mavutil.mavlink.MAV_TYPE_SUBMARINE and rov_hb["custom_mode"] == SUB_MODES["MANUAL"]
    assert boat_hb["type"] == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
    # MANUAL (0) reads as MANUAL only through MAVSDK's Rover table (Copter's 0 is STABILIZED).
    boat_telemetry = Telemetry(boat)
    assert wait_until(lambda: boat_telemetry.flight_mode() == FlightMode.MANUAL, 5), boat_telemetry.flight_mode()
    assert not Telemetry(rov).armed() and not boat_telemetry.armed()
    # The parameter protocol through MAVSDK's Param plugin: each vehicle knows its own id.
    for system_id, system in systems.items():
        assert Param(system).get_param_int("SYSID_THISMAV") == system_id


def test_mavsdk_health_reports_both_vehicles_armable(rig: Rig) -> None:
    """Telemetry.health().is_armable is MAV_SYS_STATUS_PREARM_CHECK in SYS_STATUS health, which
    ArduPilot sets while its pre-arm checks pass (``GCS.cpp`` update_sensor_status_flags)."""
    telemetry = {system_id: Telemetry(system) for system_id, system in rig.gcs.systems.items()}
    armable = wait_until(lambda: all(t.health().is_armable for t in telemetry.values()), 15)
    assert armable, {system_id: vars(t.health()) for system_id, t in telemetry.items()}


def test_mavsdk_downloads_each_vehicles_mission_home_item(rig: Rig) -> None:
    """An ArduPilot mission always has item 0, home, readable even before home is set (then all
    zeros: ``AP_Mission::read_cmd_from_storage``). The ROV has no home until it has an EKF
    origin and arms; the boat takes one from GPS."""
    for system_id in (ROV, BOAT):
        items = MissionRaw(rig.gcs.systems[system_id]).download_mission()
        assert len(items) >= 1, f"system {system_id}: empty mission"
        home = items[0]
        assert (home.seq, home.command) == (0, mavutil.mavlink.MAV_CMD_NAV_WAYPOINT), vars(home)


def test_mavsdk_flies_the_rov_in_guided_to_a_position(rig: Rig) -> None:
    rov = rig.gcs.systems[ROV]
    telemetry, action = Telemetry(rov), Action(rov)
    origin = rig.sim.runner.scenario.origin
    assert action.set_gps_global_origin(origin.lat_deg, origin.lon_deg, origin.alt_m) == ActionResult.SUCCESS
    got = wait_until(lambda: _origin_or_none(telemetry), 10)
    assert got is not None, "MAVSDK never learnt the EKF origin it set"
    assert abs(got.latitude_deg - origin.lat_deg) < 1e-6 and abs(got.longitude_deg - origin.lon_deg) < 1e-6

    direct = MavlinkDirect(rov)
    with PilotStick(rov):
        # GUIDED is refused (FAILED) until the EKF has a position: retry as a GCS does.
        guided = wait_until(lambda: _set_mode_via_passthrough(direct, ROV, SUB_MODES["GUIDED"]) == 0, 20, 0.5)
        assert guided, "ArduSub never accepted GUIDED"
        assert wait_until(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5), telemetry.flight_mode()
        _arm_when_ready(action, telemetry, timeout_s=10)

        here = telemetry.position()
        lat, lon = offset_location(here.latitude_deg, here.longitude_deg, north_m=3.0, east_m=2.0)
        alt_amsl_m = here.absolute_altitude_m - 1.0  # one metre deeper
        assert action.goto_location(lat, lon, alt_amsl_m, float("nan")) == ActionResult.SUCCESS

        def error_m(p) -> float:
            return math.hypot(horizontal_distance_m(lat, lon, p.latitude_deg, p.longitude_deg), p.absolute_altitude_m - alt_amsl_m)

        best = _track_until(telemetry, error_m, tolerance_m=0.4, timeout_s=25)
        assert best <= 0.4, f"the ROV came no closer than {best:.2f} m to MAVSDK's goto_location target"
        assert telemetry.armed(), "ArduSub disarmed although MAVSDK fed it MANUAL_CONTROL from its GCS id"
        assert telemetry.flight_mode() == FlightMode.OFFBOARD


def test_mavsdk_flies_the_boat_in_guided_to_a_gps_position(rig: Rig) -> None:
    boat = rig.gcs.systems[BOAT]
    telemetry, action = Telemetry(boat), Action(boat)
    # The MAVSDK examples' readiness check: a global position and a home.
    ready = wait_until(lambda: (h := telemetry.health()).is_global_position_ok and h.is_home_position_ok, 20)
    assert ready, f"the boat never reported a global position and home: {vars(telemetry.health())}"
    _arm_when_ready(action, telemetry, timeout_s=15)

    here = telemetry.position()
    lat, lon = offset_location(here.latitude_deg, here.longitude_deg, north_m=4.0, east_m=3.0)
    # MAVSDK switches an ArduPilot rover to GUIDED itself (its "Offboard") before DO_REPOSITION.
    assert action.goto_location(lat, lon, here.absolute_altitude_m, float("nan")) == ActionResult.SUCCESS
    assert wait_until(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5), telemetry.flight_mode()
    best = _track_until(telemetry, lambda p: horizontal_distance_m(lat, lon, p.latitude_deg, p.longitude_deg), 1.0, 25)
    assert best <= 1.0, f"the boat came no closer than {best:.2f} m to MAVSDK's goto_location target"
    assert telemetry.armed()


def test_mavsdk_at_its_default_system_id_is_not_the_rovs_pilot(rig: Rig) -> None:
    """A second MAVSDK left at its default system id 245 streams MANUAL_CONTROL; ArduSub
    ignores it (not SYSID_MYGCS), reports "Lost manual control" and disarms."""
    rov = rig.gcs.systems[ROV]
    telemetry, action = Telemetry(rov), Action(rov)
    texts: list[str] = []
    handle = telemetry.subscribe_status_text(lambda status, _ud: texts.append(status.text))
    assert Param(rov).get_param_int("SYSID_MYGCS") == GCS_SYSTEM_ID
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    assert config.system_id == MAVSDK_DEFAULT_GCS_SYSTEM_ID != GCS_SYSTEM_ID
    stranger = _connect([_tcp_url(rig.sim.urls["auv"])], config, expected=1)
    try:
        # Start from a clean state: disarmed (an earlier test may have left a pilot loss pending).
        action.disarm()
        assert wait_until(lambda: not telemetry.armed(), 3)
        with PilotStick(rov):
            _arm_when_ready(action, telemetry, timeout_s=10)
            # kept armed well past FS_PILOT_TIMEOUT by MANUAL_CONTROL from system 255
            assert not wait_until(lambda: not telemetry.armed(), 2 * 3.0 / SPEEDUP), "disarmed despite pilot input"
        texts.clear()
        with PilotStick(stranger.systems[ROV]):
            disarmed = wait_until(lambda: not telemetry.armed(), 3.0 / SPEEDUP + 4.0)
        assert disarmed, "ArduSub took MANUAL_CONTROL from a system that is not its GCS as pilot input"
        assert wait_until(lambda: "Lost manual control" in texts, 3), texts
    finally:
        telemetry.unsubscribe_status_text(handle)
        stranger.mavsdk.destroy()
        config.destroy()


def _origin_or_none(telemetry: Telemetry):
    try:
        return telemetry.get_gps_global_origin()
    except MavsdkError:
        return None
