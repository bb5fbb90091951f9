"""A ground station on a fixed script in simulated time, for both vehicles of ``SimulatorRunner``,
on in-process byte pipes: the same seed gives the same bytes, whatever the machine's load.

``ScriptedPipe`` is a vehicle's end of a pipe (``sitl.mavlink.memory_endpoint.PipeEnd``) that
keeps every write the vehicle makes; ``ScriptedGroundStation`` writes the script's packets into
it before each tick: open loop (it never reads), so what it sends depends on simulated time
only. ``ScriptedFlight`` builds the runner and ticks it with the script (``bench/sim_speed.py``
times it); ``scripted_flight`` flies it for ``sim_s`` seconds and returns each vehicle's writes. The script asks for everything a ground station of this
project asks for: every data stream at 10 Hz, HOME_POSITION and POSITION_TARGET_LOCAL_NED by
SET_MESSAGE_INTERVAL, AUTOPILOT_VERSION by REQUEST_MESSAGE, the parameter list, the EKF
origin (ROV), GUIDED and arming until they stick, heartbeats, pilot input and a moving target.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.scenario import load_scenario
from coralguide.vehicles import ROV_FIRST
from sitl.mavlink.memory_endpoint import MemoryEndpoint
from sitl.runner import SYSTEM_IDS, SimulatorConfig, SimulatorRunner

# The bench's heaviest variant: estimation error, waves and faults all on (bench/sim_speed.py "all").
FAULTS = ("auv:battery:drain=2x", "auv:thruster:6=0.8", "auv:leak")
ALL_MODELS = {"estimation_error": "realistic", "sea_state": 3.0, "faults": FAULTS}
GUIDED = {"auv": 4, "asv": 15}
_GCS_SYSID, _GCS_COMPID = 255, 190


class ScriptedPipe:
    """One vehicle's end of an in-process pipe; ``writes`` keeps every write of the vehicle, in order,
    with the number of the simulator tick (``tick``, set by the caller) it was made in."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.up = bytearray()
        self.writes: list[tuple[int, bytes]] = []  # (tick, bytes written)
        self.tick = 0
        self.open = True

    def vehicle_read(self) -> bytes:
        data, self.up = bytes(self.up), bytearray()
        return data

    def vehicle_write(self, data: bytes) -> None:
        if self.open:
            self.writes.append((self.tick, bytes(data)))

    def vehicle_close(self) -> None:
        self.open = False
        self.up.clear()

    def vehicle_reopen(self) -> None:
        self.open = True


class _Sink:
    """Where pymavlink's encoder writes: the pipe's ground-to-vehicle buffer."""

    def __init__(self, pipe: ScriptedPipe) -> None:
        self._pipe = pipe

    def write(self, data: bytes) -> None:
        self._pipe.up += data


class ScriptedGroundStation:
    """The script for ``vehicle`` (see the module docstring), on the simulated clock."""

    def __init__(self, vehicle: str, pipe: ScriptedPipe, origin: tuple[float, float, float]) -> None:
        self.vehicle = vehicle
        self.sysid = SYSTEM_IDS[vehicle]
        self.mav = mavlink2.MAVLink(_Sink(pipe), _GCS_SYSID, _GCS_COMPID)
        self.origin = origin
        self._next = {"heartbeat": 0.0, "pilot": 0.0, "target": 0.0, "setup": 0.0}
        self._once: set[str] = set()

    def _due(self, name: str, now_s: float, every_s: float) -> bool:
        if now_s + 1e-9 < self._next[name]:
            return False
        self._next[name] = now_s + every_s
        return True

    def _at(self, name: str, now_s: float, when_s: float) -> bool:
        if name in self._once or now_s + 1e-9 < when_s:
            return False
        self._once.add(name)
        return True

    def step(self, now_s: float) -> None:
        """Send what the script has due at simulated time ``now_s``."""
        mav, sysid = self.mav, self.sysid
        if self._due("heartbeat", now_s, 1.0):
            mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if self._due("pilot", now_s, 0.1):
            mav.manual_control_send(sysid, 0, 0, 500, 0, 0)
        if now_s < 40.0 and self._due("setup", now_s, 1.0):  # until the firmware's start-up lets it
            mav.request_data_stream_send(sysid, 1, mavlink2.MAV_DATA_STREAM_ALL, 10, 1)
            if self.vehicle == "auv":
                lat, lon, alt = self.origin
                mav.set_gps_global_origin_send(sysid, int(lat * 1e7), int(lon * 1e7), int(alt * 1000))
            mav.command_long_send(sysid, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED[self.vehicle], 0, 0, 0, 0, 0)
            mav.command_long_send(sysid, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        if self._at("intervals", now_s, 1.0):
            for msg_id, interval_us in ((mavlink2.MAVLINK_MSG_ID_HOME_POSITION, 1e6),
                                        (mavlink2.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 2e5)):
                mav.command_long_send(sysid, 1, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, interval_us, 0, 0, 0, 0, 0)
            mav.command_long_send(sysid, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                                  mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        if self._at("params", now_s, 2.0):
            mav.param_request_list_send(sysid, 1)
        if self._due("target", now_s, 0.1):
            phase = now_s * 0.5
            depth = 4.0 if self.vehicle == "auv" else 0.0
            mask = 0b0000_1111_1111_1000
            mav.set_position_target_local_ned_send(int(now_s * 1000), sysid, 1, mavlink2.MAV_FRAME_LOCAL_NED, mask,
                                                   5.0 * math.cos(phase), 5.0 * math.sin(phase), depth,
                                                   0, 0, 0, 0, 0, 0, 0, 0)


class ScriptedFlight:
    """Both vehicles of ``scenario`` on scripted pipes, ticked by ``run``; ``config``: ``SimulatorConfig``
    fields (``ALL_MODELS`` when none are given); ``pipes[v].writes`` keeps what each vehicle sent."""

    def __init__(self, *, scenario: str = "bop", seed: int = 1, **config: object) -> None:
        self.pipes = {v: ScriptedPipe(v) for v in ROV_FIRST}
        loaded = load_scenario(scenario)
        self.runner = SimulatorRunner(loaded, {v: [MemoryEndpoint(p)] for v, p in self.pipes.items()},
                                      SimulatorConfig(speedup=0, seed=seed, current_ned=(0.2, 0.1, 0.0), **(config or ALL_MODELS)))
        origin = (loaded.origin.lat_deg, loaded.origin.lon_deg, loaded.origin.alt_m)
        self.stations = [ScriptedGroundStation(v, self.pipes[v], origin) for v in ROV_FIRST]

    def run(self, until_s: float) -> None:
        """Tick (the script first, then the simulator) until simulated time ``until_s``."""
        runner = self.runner
        while runner.time_s < until_s - 1e-9:
            for station in self.stations:
                station.step(runner.time_s)
            for pipe in self.pipes.values():
                pipe.tick += 1
            runner.tick()

    def close(self) -> None:
        self.runner.close()


def scripted_flight(sim_s: float, *, scenario: str = "bop", seed: int = 1, **config: object) -> dict[str, list[tuple[int, bytes]]]:
    """Every write each vehicle made in ``sim_s`` simulated seconds of the script, with its tick
    (0: the runner's construction; tick ``n`` ends at ``n / control_rate_hz`` s); ``config``:
    ``SimulatorConfig`` fields, ``ALL_MODELS`` when none are given."""
    flight = ScriptedFlight(scenario=scenario, seed=seed, **config)
    try:
        flight.run(sim_s)
    finally:
        flight.close()
    return {v: p.writes for v, p in flight.pipes.items()}
