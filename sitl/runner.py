"""The built-in simulator loop: one world, two simulated autopilots, one simulated clock.

``SimulatorRunner`` owns a ``SimWorld`` (both vehicles, the tether, the current, the
scenario's obstacles and seabed) and one MAVLink personality per vehicle: ArduSub
for the BlueROV2 and ArduRover for the BlueBoat, each a separate MAVLink system on
its own endpoints. Each ``tick`` advances the world by one control period, hands the
world's events (collisions, tether snags) to the autopilots as STATUSTEXT, and lets
each autopilot poll its sockets, run its failsafes and send its due telemetry, all
on the simulated clock. ``run`` paces ticks against the wall clock at ``speedup``
times real time (0: as fast as the machine goes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

from coralguide.scenario import Scenario
from sitl.dvl_a50 import DvlA50Server
from sitl.interface import SimEvent
from sitl.mavlink import ArduRoverAutopilot, ArduSubAutopilot, AutopilotOptions, MavlinkEndpoint, SimAutopilot, open_endpoint
from sitl.physics.current import OrnsteinUhlenbeckCurrent
from sitl.world import SimWorld

VEHICLES = ("auv", "asv")
# As ArduPilot SITL: instance 0 (the ROV) on TCP 5760, instance 1 (the boat) +10.
DEFAULT_ENDPOINTS = {"auv": "tcpin:127.0.0.1:5760", "asv": "tcpin:127.0.0.1:5770"}
SYSTEM_IDS = {"auv": 1, "asv": 2}
FIRMWARE = {"auv": "ArduSub (BlueROV2)", "asv": "ArduRover (BlueBoat)"}
# If the loop falls this far behind the wall clock, in simulated seconds, it stops trying to
# catch up. Counted in simulated time: catching up runs the vehicles' clocks flat out, and at
# speed-up K a lag of L wall seconds would be a burst of K*L simulated seconds in which the
# ground station (pacing its heartbeats and pilot input on its estimate of that clock) cannot
# keep up, and the vehicles' GCS and pilot-input failsafes fire.
_MAX_LAG_SIM_S = 0.5


@dataclass(frozen=True)
class SimulatorConfig:
    """How to run the simulator.

    ``speedup``: simulated seconds per wall second (0 = unpaced, as fast as possible).
    ``control_rate_hz``: how often the autopilots run (their main loop, the telemetry
    scheduler's resolution); the physics runs at its own, higher rate inside the world.
    ``params``: per-vehicle parameter overrides ({"auv": {"FS_PILOT_TIMEOUT": 5}}).
    """

    speedup: float = 1.0
    current_ned: tuple[float, float, float] | None = None
    # Slow random variation of the current around ``current_ned``: (std m/s,
    # correlation time s), an Ornstein-Uhlenbeck process per horizontal axis.
    current_variation: tuple[float, float] | None = None
    seed: int = 0
    control_rate_hz: float = 50.0
    params: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    autopilot_options: AutopilotOptions | None = None


@dataclass
class RunStats:
    """What a run did: simulated and wall seconds, and how often pacing fell behind."""

    sim_s: float = 0.0
    wall_s: float = 0.0
    ticks: int = 0
    lag_resets: int = 0

    @property
    def speed(self) -> float:
        """Achieved simulated seconds per wall second."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


class SimulatorRunner:
    """Both simulated vehicles of a scenario, wired to their MAVLink endpoints."""

    def __init__(
        self,
        scenario: Scenario,
        endpoints: Mapping[str, Sequence[MavlinkEndpoint]],
        config: SimulatorConfig = SimulatorConfig(),
        *,
        wall_clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        dvl: DvlA50Server | None = None,
    ) -> None:
        if config.speedup < 0:
            raise ValueError("speedup must be positive (or 0 for as fast as possible)")
        if config.control_rate_hz <= 0:
            raise ValueError("control_rate_hz must be positive")
        unknown = set(config.params) - set(VEHICLES)
        if unknown:
            raise ValueError(f"params for unknown vehicles {sorted(unknown)}; use 'asv' or 'auv'")
        self.scenario = scenario
        self.config = config
        current: tuple[float, float, float] | OrnsteinUhlenbeckCurrent | None = config.current_ned
        if config.current_variation is not None:
            std, tau = config.current_variation
            current = OrnsteinUhlenbeckCurrent(config.current_ned or (0.0, 0.0, 0.0), std, tau, seed=config.seed)
        self.world = SimWorld(scenario, current=current, seed=config.seed)
        origin = scenario.origin
        common = dict(origin=(origin.lat_deg, origin.lon_deg, origin.alt_m), options=config.autopilot_options)
        self.autopilots: dict[str, SimAutopilot] = {
            "auv": ArduSubAutopilot(
                self.world.vehicle("auv"), list(endpoints.get("auv", ())), system_id=SYSTEM_IDS["auv"], params=dict(config.params.get("auv", {})), **common
            ),
            "asv": ArduRoverAutopilot(
                self.world.vehicle("asv"), list(endpoints.get("asv", ())), system_id=SYSTEM_IDS["asv"], params=dict(config.params.get("asv", {})), **common
            ),
        }
        self.endpoints = {v: list(endpoints.get(v, ())) for v in VEHICLES}
        # The ROV's DVL, also served as a Water Linked A50 speaks it (TCP JSON).
        self.dvl = dvl
        self.dt_s = 1.0 / config.control_rate_hz
        self._wall_clock = wall_clock
        self._sleep = sleep
        self.stats = RunStats()
        self._closed = False
        for autopilot in self.autopilots.values():
            autopilot.update(self.world.time_s)

    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return self.world.time_s

    def tick(self) -> None:
        """Advance the world by one control period, then run both autopilots."""
        self.world.step(self.dt_s)
        for event in self.world.drain_events():
            self._report(event)
        now = self.world.time_s
        for autopilot in self.autopilots.values():
            autopilot.update(now)
        if self.dvl is not None:
            auv = self.world.vehicle("auv")
            self.dvl.update(now, auv.sensors().dvl, auv.truth().attitude_rpy_rad)
        self.stats.ticks += 1

    def _report(self, event: SimEvent) -> None:
        targets = VEHICLES if event.vehicle not in VEHICLES else (event.vehicle,)
        for vehicle in targets:
            self.autopilots[vehicle].report_event(event)

    def run(self, should_stop: Callable[[], bool], duration_s: float | None = None) -> RunStats:
        """Tick until ``should_stop()`` is true (checked every tick) or ``duration_s`` of
        simulated time has passed, paced at ``config.speedup``."""
        speedup = self.config.speedup
        sim0 = self.world.time_s
        wall0 = self._wall_clock()
        pace_sim0, pace_wall0 = sim0, wall0
        while not should_stop():
            if duration_s is not None and self.world.time_s - sim0 >= duration_s - 1e-9:
                break
            self.tick()
            if speedup > 0:
                target = pace_wall0 + (self.world.time_s - pace_sim0) / speedup
                ahead = target - self._wall_clock()
                if ahead > 0:
                    self._sleep(ahead)
                elif -ahead * speedup > _MAX_LAG_SIM_S:
                    # The machine cannot keep this speed-up: run on, without bursts.
                    pace_sim0, pace_wall0 = self.world.time_s, self._wall_clock()
                    self.stats.lag_resets += 1
        self.stats.sim_s += self.world.time_s - sim0
        self.stats.wall_s += self._wall_clock() - wall0
        return self.stats

    def describe(self) -> list[str]:
        """One line per vehicle: firmware, system id and what to connect to."""
        lines = []
        for vehicle in VEHICLES:
            urls = ", ".join(e.client_url for e in self.endpoints[vehicle]) or "(no endpoint)"
            lines.append(f"{vehicle.upper()} {FIRMWARE[vehicle]}, system id {SYSTEM_IDS[vehicle]}: {urls}")
        if self.dvl is not None:
            host, port = self.dvl.address
            lines.append(f"AUV DVL (Water Linked A50 JSON over TCP): {host}:{port}")
        return lines

    def close(self) -> None:
        """Close every endpoint (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for autopilot in self.autopilots.values():
            autopilot.close()
        if self.dvl is not None:
            self.dvl.close()

    def __enter__(self) -> "SimulatorRunner":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_endpoints(specs: Mapping[str, Sequence[str]]) -> dict[str, list[MavlinkEndpoint]]:
    """Open the endpoints named by ``specs`` ({"auv": ["tcpin:127.0.0.1:5760"], ...}).

    Raises ValueError naming the vehicle and the spec when one is malformed or its
    port cannot be bound; endpoints opened before the failure are closed.
    """
    opened: dict[str, list[MavlinkEndpoint]] = {v: [] for v in VEHICLES}
    try:
        for vehicle, vehicle_specs in specs.items():
            if vehicle not in VEHICLES:
                raise ValueError(f"unknown vehicle {vehicle!r}; use 'asv' or 'auv'")
            for spec in vehicle_specs:
                try:
                    opened[vehicle].append(open_endpoint(spec))
                except OSError as exc:
                    raise ValueError(f"--{vehicle} {spec}: cannot open it ({exc.strerror or exc}); pick another port") from None
                except ValueError as exc:
                    raise ValueError(f"--{vehicle} {spec}: {exc}") from None
    except ValueError:
        for endpoints in opened.values():
            for endpoint in endpoints:
                endpoint.close()
        raise
    return opened
