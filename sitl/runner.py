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
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from coralguide.scenario import Scenario
from coralguide.vehicles import ROV_FIRST
from sitl.dvl_a50 import DvlA50Server
from sitl.faults import FaultEvent, FaultInjector, FaultTargets, parse_faults
from sitl.interface import SimEvent
from sitl.mavlink import ArduRoverAutopilot, ArduSubAutopilot, AutopilotOptions, MavlinkEndpoint, SimAutopilot, open_endpoint
from sitl.mavlink.estimator import DvlDeadReckoningEstimate, EstimationErrorConfig, Estimator, GpsFollowingEstimate
from sitl.mavlink.frames import SimFrame
from sitl.mavlink.impairment import ImpairedEndpoint, LinkImpairment, link_stats, parse_links
from sitl.mavlink.link_gate import GatedEndpoint
from sitl.physics.current import OrnsteinUhlenbeckCurrent
from sitl.physics.sensors import DVL_DROPOUT, SensorConfig
from sitl.physics.waves import WaveParams
from sitl.ugps_api import UgpsApi
from sitl.ugps_server import UgpsServer
from sitl.radio import RadioHub
from sitl.world import CONTACT_COUNTERS, SimWorld

# As ArduPilot SITL: instance 0 (the ROV) on TCP 5760, instance 1 (the boat) +10.
DEFAULT_ENDPOINTS = {"auv": "tcpin:127.0.0.1:5760", "asv": "tcpin:127.0.0.1:5770"}
SYSTEM_IDS = {"auv": 1, "asv": 2}
FIRMWARE = {"auv": "ArduSub (BlueROV2)", "asv": "ArduRover (BlueBoat)"}
SURFACE_FIRMWARE = {"blueboat": "ArduRover (BlueBoat)", "bluerov2": "ArduSub (BlueROV2 at the surface, on its DVL, no GPS)"}
# If the loop falls this far behind the wall clock, in simulated seconds, it stops trying to
# catch up. Counted in simulated time: catching up runs the vehicles' clocks flat out, and at
# speed-up K a lag of L wall seconds would be a burst of K*L simulated seconds in which the
# ground station (pacing its heartbeats and pilot input on its estimate of that clock) cannot
# keep up, and the vehicles' GCS and pilot-input failsafes fire.
_MAX_LAG_SIM_S = 0.5
_ESTIMATOR_STREAM = 0xE57  # the estimate models' seed stream, apart from the world's
_LINK_STREAM = 0x11C  # the impaired links' seed stream


@dataclass(frozen=True)
class SimulatorConfig:
    """How to run the simulator.

    ``speedup``: simulated seconds per wall second (0 = unpaced, as fast as possible).
    ``control_rate_hz``: how often the autopilots run (their main loop, the telemetry
    scheduler's resolution); the physics runs at its own, higher rate inside the world.
    ``params``: per-vehicle parameter overrides ({"auv": {"FS_PILOT_TIMEOUT": 5}}).
    ``fast_boot``: the vehicles' start-up (EKF alignment, GPS fix, origin) within about a
    second of simulated time instead of the firmware's tens of seconds, for tests that
    do not test start-up (``AutopilotOptions.fast()``); ``autopilot_options`` wins if given.
    ``sea_state``: WMO code 0 (flat) .. 6 of the waves the boat rides (``physics.waves``).
    ``estimation_error``: how the autopilots' position estimates err (``mavlink.estimator``):
    an ``EstimationErrorConfig`` or a preset name ("off", "realistic", "poor", "rtk"); None is off,
    the estimates are the truth. Seeded from ``seed``.
    ``faults``: fault specs (``sitl.faults``: "auv:leak@120", "gps-loss@90+30") injected
    from the start; more can be injected while running through ``runner.faults``.
    ``links``: impaired links (``sitl.mavlink.impairment``: "loss=0.2,delay=0.1,rate=57600" for
    both vehicles, "auv:..." for one), on every endpoint of the vehicle, both directions, seeded
    from ``seed``; ``runner.link_stats()`` counts what they did.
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
    fast_boot: bool = False
    sea_state: float = 0.0
    estimation_error: EstimationErrorConfig | str | None = None
    faults: tuple[str, ...] = ()
    links: tuple[str, ...] = ()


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
        ugps: UgpsServer | UgpsApi | None = None,
        on_fault: Callable[[FaultEvent], None] | None = None,
        radio: Sequence[MavlinkEndpoint] = (),
    ) -> None:
        if config.speedup < 0:
            raise ValueError("speedup must be positive (or 0 for as fast as possible)")
        if config.control_rate_hz <= 0:
            raise ValueError("control_rate_hz must be positive")
        unknown = set(config.params) - set(ROV_FIRST)
        if unknown:
            raise ValueError(f"params for unknown vehicles {sorted(unknown)}; use 'asv' or 'auv'")
        initial_faults = parse_faults(config.faults)
        self.surface_rov = scenario.asv_vehicle == "bluerov2"
        impairments = parse_links(config.links, source="links")
        self.scenario = scenario
        self.config = config
        current: tuple[float, float, float] | OrnsteinUhlenbeckCurrent | None = config.current_ned
        if config.current_variation is not None:
            std, tau = config.current_variation
            current = OrnsteinUhlenbeckCurrent(config.current_ned or (0.0, 0.0, 0.0), std, tau, seed=config.seed)
        waves = WaveParams(sea_state=config.sea_state) if config.sea_state > 0 else None
        estimators, auv_sensors, asv_sensors = _estimators(scenario, config)
        self.world = SimWorld(scenario, current=current, seed=config.seed, waves=waves, auv_sensors=auv_sensors, asv_sensors=asv_sensors)
        origin = scenario.origin
        options = config.autopilot_options or (AutopilotOptions.fast() if config.fast_boot else AutopilotOptions())
        common = dict(origin=origin, options=options)
        # Every endpoint behind a gate the link faults can silence or close (and an impaired link if asked).
        def wrap(vehicle: str, index: int, endpoint: MavlinkEndpoint) -> MavlinkEndpoint:
            if vehicle not in impairments:
                return endpoint
            seed = int(np.random.SeedSequence([config.seed, _LINK_STREAM, ROV_FIRST.index(vehicle), index]).generate_state(1)[0])
            return ImpairedEndpoint(endpoint, impairments[vehicle], clock=lambda: self.world.time_s, seed=seed)  # type: ignore[arg-type]

        self.radios: list[RadioHub] = []
        if radio:  # one radio for the pair (sitl.radio): --link is the radio's, shared by both vehicles
            impairments = self._radio_impairment(impairments, config)
            for index, endpoint in enumerate(radio):
                if impairments.get("radio") is not None:
                    seed = int(np.random.SeedSequence([config.seed, _LINK_STREAM, len(ROV_FIRST), index]).generate_state(1)[0])
                    endpoint = ImpairedEndpoint(endpoint, impairments["radio"], clock=lambda: self.world.time_s, seed=seed)  # type: ignore[arg-type]
                self.radios.append(RadioHub(endpoint))
        self.endpoints: dict[str, list[GatedEndpoint]] = {
            v: [GatedEndpoint(wrap(v, i, e)) for i, e in enumerate(endpoints.get(v, ()))]  # type: ignore[arg-type]
            + [GatedEndpoint(hub.tap(SYSTEM_IDS[v])) for hub in self.radios] for v in ROV_FIRST  # type: ignore[arg-type]
        }
        self.impairments = impairments
        self.autopilots: dict[str, SimAutopilot] = {
            "auv": ArduSubAutopilot(
                self.world.vehicle("auv"), list(self.endpoints["auv"]), system_id=SYSTEM_IDS["auv"], params=dict(config.params.get("auv", {})),
                estimator=estimators["auv"], **common
            ),
            # The surface role: ArduRover on a BlueBoat, or a second ArduSub (its own system id) on a BlueROV2.
            "asv": (ArduSubAutopilot if self.surface_rov else ArduRoverAutopilot)(
                self.world.vehicle("asv"), list(self.endpoints["asv"]), system_id=SYSTEM_IDS["asv"], params=dict(config.params.get("asv", {})),
                estimator=estimators["asv"], **common
            ),
        }
        # Faults on demand: thread-safe inject()/clear(), applied at the start of each tick.
        self.faults = FaultInjector(FaultTargets(self.world.vehicles, self.autopilots, self.endpoints), on_event=on_fault)
        for fault in initial_faults:
            self.faults.inject(fault)
        # The ROV's DVL, also served as a Water Linked A50 speaks it (TCP JSON).
        self.dvl = dvl
        # The ROV's position as a Water Linked Underwater GPS on the boat (or fixed) measures it (HTTP JSON, or in process).
        self.ugps = ugps
        self.dt_s = 1.0 / config.control_rate_hz
        self._wall_clock = wall_clock
        self._sleep = sleep
        self.stats = RunStats()
        # When either vehicle first armed [simulated s], and the contacts before it: what no mission
        # commanded (a vehicle adrift while it boots), told apart by the truth, not by a STATUSTEXT a
        # lossy link may have dropped.
        self.first_armed_s: float | None = None
        self.contacts_before_arming = 0
        self._closed = False
        for autopilot in self.autopilots.values():
            autopilot.update(self.world.time_s)

    @staticmethod
    def _radio_impairment(impairments: dict[str, LinkImpairment], config: SimulatorConfig) -> dict[str, LinkImpairment]:
        """With a radio, ``--link`` is the radio's as a whole: one spec for both vehicles, none per vehicle."""
        if not impairments:
            return {}
        if any(":" in spec.partition("=")[0] for spec in config.links):
            raise ValueError(f"--link {' '.join(config.links)}: with --radio the impairment is the radio's, shared by both "
                             "vehicles; give it without auv:/asv:")
        return {"radio": impairments["asv"]}

    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return self.world.time_s

    def tick(self) -> None:
        """Apply the faults due, advance the world by one control period, then run both autopilots."""
        self.faults.apply(self.world.time_s)
        self.world.step(self.dt_s)
        for event in self.world.drain_events():
            if self.first_armed_s is None and event.kind in CONTACT_COUNTERS:
                self.contacts_before_arming += 1
            self._report(event)
        now = self.world.time_s
        for autopilot in self.autopilots.values():
            autopilot.update(now)
        if self.first_armed_s is None and any(autopilot.armed for autopilot in self.autopilots.values()):
            self.first_armed_s = now
        if self.dvl is not None:
            auv = self.world.auv
            if auv.dvl_state != DVL_DROPOUT:  # a DVL that drops out answers nothing at all
                self.dvl.update(now, auv.sensors().dvl, auv.truth().attitude_rpy_rad)
        if self.ugps is not None:
            rov, boat = self.world.auv.truth(), self.world.vehicle("asv").truth()
            self.ugps.update(now, rov.position_ned, boat.position_ned, float(boat.attitude_rpy_rad[2]), boat.velocity_ned)
        self.stats.ticks += 1

    def _report(self, event: SimEvent) -> None:
        targets = ROV_FIRST if event.vehicle not in ROV_FIRST else (event.vehicle,)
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

    def summary(self) -> dict[str, Any]:
        """What the run did, for whoever started it: simulated and wall seconds, the contacts by
        kind (all, and those before either vehicle first armed), the links and the signing."""
        counters = self.world.counters
        return {"sim_s": self.stats.sim_s, "wall_s": self.stats.wall_s, "collisions": counters.collisions,
                "seabed_contacts": counters.seabed_contacts, "tether_snags": counters.tether_snags,
                "contacts_before_arming": self.contacts_before_arming, "first_armed_s": self.first_armed_s,
                "links": self.link_stats(), "signing": self.signing_stats()}

    def link_stats(self) -> dict[str, dict[str, dict[str, float]]]:
        """What each impaired link did: ``{vehicle: {"up"|"down": counters}}`` (``up``: to the vehicle)."""
        stats = link_stats(self.endpoints)
        merged = link_stats({"radio": [hub.endpoint for hub in self.radios]})
        return {**stats, **merged}

    def signing_stats(self) -> dict[str, dict[str, int]]:
        """Per vehicle, what MAVLink2 signing let in and kept out (``SimAutopilot.signing_counts``)."""
        return {v: dict(a.signing_counts) for v, a in self.autopilots.items()}  # type: ignore[attr-defined]

    def describe(self) -> list[str]:
        """One line per vehicle: firmware, system id and what to connect to."""
        lines = []
        for hub in self.radios:
            link = f"; radio link {self.impairments['radio'].describe()}" if "radio" in self.impairments else ""
            lines.append(f"one radio for both (system ids {SYSTEM_IDS['asv']} boat, {SYSTEM_IDS['auv']} ROV, merged as the boat's "
                         f"router would): {hub.client_url}{link}")
        for vehicle in ROV_FIRST:
            urls = ", ".join(e.client_url for e in self.endpoints[vehicle][:len(self.endpoints[vehicle]) - len(self.radios)]) or "(no endpoint)"
            link = f"; link {self.impairments[vehicle].describe()}" if vehicle in self.impairments else ""
            firmware = SURFACE_FIRMWARE["bluerov2" if self.surface_rov else "blueboat"] if vehicle == "asv" else FIRMWARE[vehicle]
            lines.append(f"{vehicle.upper()} {firmware}, system id {SYSTEM_IDS[vehicle]}: {urls}{link}")
        if self.dvl is not None:
            host, port = self.dvl.address
            lines.append(f"AUV DVL (Water Linked A50 JSON over TCP): {host}:{port}")
        if self.ugps is not None:
            e = self.ugps.emulation
            where = "on the boat" if e.fixed_antenna is None else f"fixed at plan N,E {e.fixed_antenna[0]:g},{e.fixed_antenna[1]:g}"
            lines.append(f"AUV Underwater GPS (Water Linked G2 HTTP API, antenna {where}): {self.ugps.url}")
        return lines

    def close(self) -> None:
        """Close every endpoint (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for autopilot in self.autopilots.values():
            autopilot.close()
        for hub in self.radios:
            hub.close()
        if self.dvl is not None:
            self.dvl.close()
        if self.ugps is not None:
            self.ugps.close()

    def __enter__(self) -> "SimulatorRunner":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _estimators(scenario: Scenario, config: SimulatorConfig) -> tuple[dict[str, Estimator | None], SensorConfig | None, SensorConfig | None]:
    """Each vehicle's estimate model, and the sensor configurations the models share with
    the physics (the ROV's DVL scale error, the boat's slowly varying GPS error)."""
    chosen = config.estimation_error
    if chosen is None:
        return {"auv": None, "asv": None}, None, None
    est = EstimationErrorConfig.preset(chosen) if isinstance(chosen, str) else chosen
    rov_rng, boat_rng = (np.random.default_rng(s) for s in np.random.SeedSequence([config.seed, _ESTIMATOR_STREAM]).spawn(2))
    estimators: dict[str, Estimator | None] = {"auv": None, "asv": None}
    auv_sensors = asv_sensors = None
    if est.rov is not None:
        rov = DvlDeadReckoningEstimate(est.rov, rov_rng)
        auv_sensors = SensorConfig.auv()
        auv_sensors = replace(auv_sensors, dvl=replace(auv_sensors.dvl, scale_factor=1.0 + rov.scale_error))
        estimators["auv"] = rov
    if scenario.asv_vehicle == "bluerov2":  # a BlueROV2 at the surface: the ROV's DVL dead reckoning
        if est.rov is not None:
            surface = DvlDeadReckoningEstimate(est.rov, boat_rng)
            asv_sensors = SensorConfig.auv()
            asv_sensors = replace(asv_sensors, dvl=replace(asv_sensors.dvl, scale_factor=1.0 + surface.scale_error))
            estimators["asv"] = surface
    elif est.boat is not None:
        b = est.boat
        asv_sensors = SensorConfig.asv()
        gps = replace(asv_sensors.gps, horizontal_sigma_m=b.gps_sigma_m, correlation_time_s=b.gps_tau_s, white_sigma_m=b.gps_white_m,
                      rtk_float_s=b.rtk_float_s)
        asv_sensors = replace(asv_sensors, gps=gps)
        estimators["asv"] = GpsFollowingEstimate(b, boat_rng, SimFrame(scenario.origin))
    return estimators, auv_sensors, asv_sensors


def open_endpoints(specs: Mapping[str, Sequence[str]]) -> dict[str, list[MavlinkEndpoint]]:
    """Open the endpoints named by ``specs`` ({"auv": ["tcpin:127.0.0.1:5760"], ...}).

    Raises ValueError naming the vehicle and the spec when one is malformed or its
    port cannot be bound; endpoints opened before the failure are closed.
    """
    opened: dict[str, list[MavlinkEndpoint]] = {v: [] for v in ROV_FIRST}
    try:
        for vehicle, vehicle_specs in specs.items():
            if vehicle not in ROV_FIRST:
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
