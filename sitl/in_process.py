"""The built-in simulator in the ground station's own process, on the flight's clock.

For a flight in virtual time (``hardware.virtual_time``) the simulator cannot be a child
process on sockets: it is one more thread of the flight, its loop ticking on the same
clock as the executor, each vehicle's MAVLink on an in-process byte pipe
(``sitl.mavlink.memory_endpoint``). ``InProcessSimulator`` has the surface of
``sitl.child.SimulatorChild`` (``endpoints``, ``summary``, ``inject``, a context manager), so
a caller flies against either the same way. The simulator still imports nothing of the
ground station's: the pipes, the clock, the sleep and the thread factory are handed in.

The Underwater GPS (``spec.ugps``) is served in process too: its API (``sitl.ugps_api.UgpsApi``,
the request handling its HTTP server runs) is stepped by the loop and handed, as
``handle(method, path, body)``, to the ``ugps_transport`` factory the caller gives (the ground
station's in-memory transport, ``hardware.ugps_memory``, on the flight's clock); the result is
``ugps_transport``, and ``endpoints.ugps_url`` is ``memory://ugps``. Not served in process: the
DVL's TCP JSON (a socket); it is left out (``endpoints.dvl`` is None).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

from sitl.child import SimulatorEndpoints, SimulatorSpec
from sitl.mavlink.memory_endpoint import MemoryEndpoint, PipeEnd
from sitl.ugps_api import UgpsApi
from sitl.ugps_model import UgpsErrorModel

UgpsHandler = Callable[[str, str, "bytes | None"], "tuple[int, bytes]"]  # UgpsApi.handle: method, path, body -> status, JSON

VEHICLE_PIPES = ("asv", "auv")
RADIO_PIPE = "radio"


class InProcessSimulator:
    """The simulator of ``spec`` as a thread of the caller's flight (see the module docstring).

    ``pipes``: one ``PipeEnd`` per vehicle ("asv", "auv"), or with ``spec.radio`` one "radio";
    ``clock``/``sleep``/``thread``: the flight's timebase's ``monotonic``, ``sleep`` and
    ``Thread``; ``transport_factory``: what the ground station opens its links with (the
    caller's, kept here so that one handle carries what a flight needs); ``ugps_transport``: with
    ``spec.ugps``, ``factory(handle)`` makes the ground station's transport onto the simulated
    topside's request handling (its result is ``self.ugps_transport`` once started)."""

    def __init__(self, spec: SimulatorSpec, pipes: Mapping[str, PipeEnd], *, clock: Callable[[], float],
                 sleep: Callable[[float], None], thread: Callable[..., Any], transport_factory: Callable[..., Any],
                 ugps_transport: Callable[[UgpsHandler], Any] | None = None) -> None:
        if spec.ugps and ugps_transport is None:
            raise ValueError("the Underwater GPS in process needs the flight's in-memory transport (ugps_transport="
                             "lambda handle: hardware.ugps_memory.MemoryUgpsTransport(handle, timebase))")
        self.spec = spec
        self._pipes = pipes
        self._clock, self._sleep, self._thread_factory = clock, sleep, thread
        self.transport_factory = transport_factory
        self._ugps_transport_factory = ugps_transport
        self.ugps_transport: Any = None  # the ground station's transport onto the simulated topside, once started
        self.endpoints: SimulatorEndpoints | None = None
        self.summary: dict[str, Any] | None = None
        self.runner = None
        self._stop = False
        self._thread = None

    def start(self) -> SimulatorEndpoints:
        from coralguide.scenario import load_scenario, randomized
        from sitl.runner import SimulatorConfig, SimulatorRunner

        config = dict(self.spec.config)
        scenario = load_scenario(self.spec.scenario, asv_vehicle=config.pop("asv_vehicle", None))
        if self.spec.scenario_seed is not None:
            scenario = randomized(scenario, self.spec.scenario_seed)
        config["speedup"] = 1.0  # one simulated second per second of the flight's clock: the clock is virtual
        sim_config = SimulatorConfig(**config)
        if self.spec.radio:
            radio = [MemoryEndpoint(self._pipes[RADIO_PIPE])]
            endpoints: dict[str, list] = {}
        else:
            radio = []
            endpoints = {v: [MemoryEndpoint(self._pipes[v])] for v in VEHICLE_PIPES}
        ugps = None
        if self.spec.ugps:
            assert self._ugps_transport_factory is not None
            ugps = UgpsApi(origin=scenario.origin, seed=sim_config.seed, model=UgpsErrorModel(master_gps_sigma_m=self.spec.ugps_gnss_sigma_m))
            self.ugps_transport = self._ugps_transport_factory(ugps.handle)
        self.runner = SimulatorRunner(scenario, endpoints, sim_config, wall_clock=self._clock, sleep=self._sleep, radio=radio, ugps=ugps)
        urls = {v: "" if self.spec.radio else f"memory:{self._pipes[v].name}" for v in VEHICLE_PIPES}
        self.endpoints = SimulatorEndpoints(urls["asv"], urls["auv"], None,
                                            radio=f"memory:{self._pipes[RADIO_PIPE].name}" if self.spec.radio else None,
                                            ugps_url=ugps.url if ugps is not None else None)
        self._thread = self._thread_factory(self._loop, "simulator")
        self._thread.start()
        return self.endpoints

    def _loop(self) -> None:
        assert self.runner is not None
        try:
            self.runner.run(lambda: self._stop)
        finally:
            self.runner.close()

    def stop(self, timeout_s: float = 10.0) -> dict[str, Any] | None:
        """Stop the loop (at its next tick); the summary: simulated seconds, contacts, links."""
        runner = self.runner
        if runner is None:
            return None
        self._stop = True
        if self._thread is not None:
            self._thread.join(timeout_s)
        self.summary = runner.summary()
        return self.summary

    def inject(self, fault: str) -> None:
        """Inject ``fault`` (``sitl.faults``) into the running simulator, at once in simulated time."""
        assert self.runner is not None, "start the simulator first"
        self.runner.faults.inject(fault)

    @property
    def pid(self) -> int | None:
        return None  # no process of its own

    def __enter__(self) -> "InProcessSimulator":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
