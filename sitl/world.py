"""The simulated world: both vehicles, the tether, the current and the contacts, stepped together.

``SimWorld`` is pure (no sockets, threads or clocks): the caller decides how simulated
time maps to wall time and calls ``step(dt_s)``. Internally physics runs at a fixed
rate (``PHYSICS_RATE_HZ``, 100 Hz by default: the controllers, thrusters, hulls, tether
force and vehicle contacts every 10 ms; sensors at their own rates on the same
grid; the tether's catenary shape and its contacts at ``TetherParams.shape_rate_hz``).
Time advances in whole physics steps; a remainder of ``dt_s`` is carried to the next
call, so stepping by any sizes adds up to the same run.

Step order: current at t -> tether force from the attachment points -> each vehicle's
controller, mixer and dynamics -> contacts pushed out -> sensors sampled at t + h ->
tether shape and its contacts when due.
"""

from __future__ import annotations

import numpy as np

from coralguide.scenario import Scenario
from sitl.interface import SimCounters, SimEvent, TetherStatus
from sitl.physics.contact import ContactMonitor
from sitl.physics.current import CurrentModel, UniformCurrent
from sitl.physics.geometry import WorldGeometry
from sitl.physics.sensors import SensorConfig
from sitl.physics.tether import TetherModel, TetherParams
from sitl.physics.vehicles import SimAsv, SimAuv
from sitl.physics.waves import WaveField, WaveParams

PHYSICS_RATE_HZ = 100.0
MAX_EVENT_HISTORY = 1000  # SimCounters.events keeps the latest this many

# The world's events counted as contacts, by the counter (``SimCounters``) each adds to.
CONTACT_COUNTERS = {"collision": "collisions", "seabed": "seabed_contacts", "tether_seabed": "seabed_contacts", "tether_snag": "tether_snags"}


class SimWorld:
    """A scenario's world with a simulated surface vehicle ("asv") and BlueROV2 ("auv") on one tether.

    The surface vehicle is the scenario's ``asv_vehicle``: a BlueBoat (``SimAsv``), or a second
    BlueROV2 (``SimAuv`` named "asv", as in the seed paper's tank trials) that starts floating
    at the surface above its start (its net buoyancy holds it there; its autopilot holds it a
    few centimetres down), with the ROV's sensors (DVL, Bar30, no GPS). Waves are the boat's only.

    Args:
        scenario: the coralguide scenario (world geometry, tether, starts and start yaws,
            vehicle radii, geodetic origin).
        current: water velocity (north, east, down) m/s, or any ``CurrentModel`` (e.g. a
            ``SinusoidalCurrent`` for slow variation); None is still water.
        seed: seeds every sensor's noise; the same seed and calls give the same run.
        asv_sensors, auv_sensors: sensor fits and noise (defaults: ``SensorConfig.asv()``,
            ``SensorConfig.auv()``).
        tether_params: tether stiffness, damping, shape rate.
        physics_rate_hz: the fixed internal step rate.
        waves: the sea the boat rides (``WaveParams(sea_state=3)``); None or sea state 0 is flat.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        current: tuple[float, float, float] | CurrentModel | None = None,
        seed: int = 0,
        asv_sensors: SensorConfig | None = None,
        auv_sensors: SensorConfig | None = None,
        tether_params: TetherParams | None = None,
        physics_rate_hz: float = PHYSICS_RATE_HZ,
        waves: WaveParams | None = None,
    ) -> None:
        if physics_rate_hz <= 0:
            raise ValueError("physics_rate_hz must be positive")
        self.scenario = scenario
        self.geometry = WorldGeometry(scenario.world)
        self.origin = scenario.origin
        if current is None:
            self.current: CurrentModel = UniformCurrent()
        elif isinstance(current, tuple):
            self.current = UniformCurrent(*(float(v) for v in current))
        else:
            self.current = current
        self.physics_dt_s = 1.0 / physics_rate_hz
        seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(3)]
        self.waves = WaveField(waves, seeds[2]) if waves is not None else None
        t = scenario.tether
        self.asv: SimAsv | SimAuv
        if scenario.asv_vehicle == "bluerov2":
            north, east, _ = scenario.asv.start_ned
            self.asv = SimAuv(
                (north, east, 0.0), scenario.asv.start_yaw_rad, origin=self.origin, seed=seeds[0],
                range_down=self.geometry.range_down, radius_m=scenario.asv.radius_m,
                attach_offset_ned=t.asv_attach_ned, sensors=asv_sensors, name="asv",
            )
        else:
            self.asv = SimAsv(
                scenario.asv.start_ned, scenario.asv.start_yaw_rad, origin=self.origin, seed=seeds[0],
                range_down=self.geometry.range_down, radius_m=scenario.asv.radius_m,
                attach_offset_ned=t.asv_attach_ned, sensors=asv_sensors, waves=self.waves,
            )
        self.auv = SimAuv(
            scenario.auv.start_ned, scenario.auv.start_yaw_rad, origin=self.origin, seed=seeds[1],
            range_down=self.geometry.range_down, radius_m=scenario.auv.radius_m,
            attach_offset_ned=t.auv_attach_ned, sensors=auv_sensors,
        )
        self.vehicles: dict[str, SimAsv | SimAuv] = {"asv": self.asv, "auv": self.auv}
        self.tether = TetherModel(t.length_m, t.lumped_points, scenario.world, tether_params)
        self._contacts = (
            (self.asv, ContactMonitor(self.geometry, "asv", self.asv.radius_m)),
            (self.auv, ContactMonitor(self.geometry, "auv", self.auv.radius_m)),
        )
        self.counters = SimCounters()
        self._pending: list[SimEvent] = []
        self._steps = 0
        self._carry_s = 0.0
        # Initial shape and forces, so status and sensors are valid before the first step.
        self.tether.forces(self.asv.attach_point_ned(), self.auv.attach_point_ned(), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._record(self.tether.update_shape(0.0, self.asv.attach_point_ned(), self.auv.attach_point_ned()))

    # ------------------------------------------------------------------ public

    @property
    def time_s(self) -> float:
        """Simulated time [s] since the world was built (a whole number of physics steps)."""
        return self._steps * self.physics_dt_s

    def vehicle(self, name: str) -> SimAsv | SimAuv:
        """The vehicle called ``name`` ("asv" or "auv"); both implement ``SimVehicle``."""
        return self.vehicles[name]

    def step(self, dt_s: float) -> None:
        """Advance simulated time by ``dt_s`` (in whole physics steps, remainder carried)."""
        if dt_s < 0:
            raise ValueError("cannot step backwards in time")
        h = self.physics_dt_s
        total = self._carry_s + dt_s
        n = int(total / h + 1e-9)
        self._carry_s = max(total - n * h, 0.0)
        for _ in range(n):
            self._step_once(h)

    def tether_status(self) -> TetherStatus:
        """The tether now: shape (at its shape rate), chord, tension, taut, snag, clearance."""
        return self.tether.status()

    def drain_events(self) -> list[SimEvent]:
        """Events since the last call (oldest first); they stay in ``counters.events``."""
        out, self._pending = self._pending, []
        return out

    # ------------------------------------------------------------------ internals

    def _step_once(self, h: float) -> None:
        t0 = self._steps * h
        cur = self.current.velocity_ned(t0)
        asv, auv = self.asv, self.auv
        f_asv, f_auv = self.tether.forces(asv.attach_point_ned(), auv.attach_point_ned(), asv.velocity_ned(), auv.velocity_ned())
        self._steps += 1
        t1 = self._steps * h
        asv.step(h, t1, f_asv, cur)
        auv.step(h, t1, f_auv, cur)
        for vehicle, monitor in self._contacts:
            events = monitor.resolve(vehicle.body, cur, t1)
            if events:
                self._record(events)
        asv.sample_sensors()
        auv.sample_sensors()
        if self.tether.shape_due(t1):
            events = self.tether.update_shape(t1, asv.attach_point_ned(), auv.attach_point_ned())
            if events:
                self._record(events)

    def _record(self, events: list[SimEvent]) -> None:
        c = self.counters
        for event in events:
            counter = CONTACT_COUNTERS.get(event.kind)
            if counter is not None:
                setattr(c, counter, getattr(c, counter) + 1)
            c.events.append(event)
            self._pending.append(event)
        if len(c.events) > MAX_EVENT_HISTORY:
            del c.events[: len(c.events) - MAX_EVENT_HISTORY]
