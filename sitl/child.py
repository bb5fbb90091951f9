"""The built-in simulator in a child process, for ``coralguide demo`` and end-to-end tests.

The ground station (the executor) and the simulator each get a Python interpreter of their
own, as they would on two machines, so neither's work slows the other's clock. The child
opens TCP servers on free loopback ports (as SITL's 5760/5770), reports their URLs through a
pipe, and runs until told to stop, until ``max_wall_s`` has passed, or until its parent goes
away (it never outlives the process that started it). ``inject("auv:link-drop+30")`` hands the
running simulator a fault (``sitl.faults``), applied at once in simulated time.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from dataclasses import dataclass, field
from typing import Any

from coralguide.vehicles import VEHICLES

_READY_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class SimulatorSpec:
    """What to simulate: a scenario (built-in name or TOML path, optionally randomised with
    ``scenario_seed``) and the ``SimulatorConfig`` fields to set (speedup, current_ned, ...);
    ``config["asv_vehicle"]`` ("blueboat" or "bluerov2") overrides the scenario's surface platform."""

    scenario: str
    scenario_seed: int | None = None
    config: dict[str, Any] = field(default_factory=dict)
    dvl: bool = True
    ugps: bool = False  # serve the Underwater GPS API (antenna on the boat), seeded by config["seed"]
    ugps_gnss_sigma_m: float = 0.3  # its topside's GNSS error, 1-sigma per axis (sitl.ugps_model)
    max_wall_s: float = 3600.0
    radio: bool = False  # both vehicles on one TCP server, merged as the boat's router would (sitl.radio)


@dataclass(frozen=True)
class SimulatorEndpoints:
    """Where to connect: one URL per vehicle, or with ``radio`` one for both (then ``asv``/``auv`` are empty)."""

    asv: str
    auv: str
    dvl: tuple[str, int] | None
    ugps: tuple[str, int] | None = None  # the Underwater GPS API's HOST, PORT (url http://HOST:PORT)
    radio: str | None = None
    ugps_url: str | None = None  # the Underwater GPS API's URL: http://HOST:PORT, or in process memory://ugps (no socket)


def _child_main(spec: SimulatorSpec, conn, stop) -> None:  # runs in the child
    from coralguide.scenario import load_scenario, randomized
    from sitl.dvl_a50 import DvlA50Server
    from sitl.mavlink import AutopilotOptions
    from sitl.mavlink.endpoint import open_endpoint
    from sitl.runner import SimulatorConfig, SimulatorRunner, open_endpoints
    from sitl.ugps_model import UgpsErrorModel
    from sitl.ugps_server import UgpsServer

    try:
        config = dict(spec.config)
        scenario = load_scenario(spec.scenario, asv_vehicle=config.pop("asv_vehicle", None))
        if spec.scenario_seed is not None:
            scenario = randomized(scenario, spec.scenario_seed)
        radio = [open_endpoint("tcpin:127.0.0.1:0")] if spec.radio else []
        endpoints = open_endpoints({} if spec.radio else {"asv": ["tcpin:127.0.0.1:0"], "auv": ["tcpin:127.0.0.1:0"]})
        dvl = DvlA50Server("127.0.0.1", 0, epoch_offset_s=AutopilotOptions().unix_time_at_zero_s) if spec.dvl else None
        sim_config = SimulatorConfig(**config)
        ugps = UgpsServer("127.0.0.1", 0, origin=scenario.origin, seed=sim_config.seed,
                          model=UgpsErrorModel(master_gps_sigma_m=spec.ugps_gnss_sigma_m)) if spec.ugps else None
        runner = SimulatorRunner(scenario, endpoints, sim_config, dvl=dvl, ugps=ugps, radio=radio)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    urls = {v: endpoints[v][0].client_url if endpoints[v] else "" for v in VEHICLES}
    conn.send(("ready", SimulatorEndpoints(urls["asv"], urls["auv"], dvl.address if dvl is not None else None,
                                           ugps=ugps.address if ugps is not None else None,
                                           radio=radio[0].client_url if radio else None,
                                           ugps_url=ugps.url if ugps is not None else None)))
    parent = os.getppid()
    deadline = time.monotonic() + spec.max_wall_s
    checks = [0]

    def should_stop() -> bool:
        checks[0] += 1
        if checks[0] % 50:
            return False
        while conn.poll():
            kind, payload = conn.recv()
            if kind == "fault":
                try:
                    runner.faults.inject(payload)
                except ValueError:
                    pass  # the parent checked it (SimulatorChild.inject parses it first)
        return stop.is_set() or os.getppid() != parent or time.monotonic() > deadline

    try:
        runner.run(should_stop)
        conn.send(("stopped", runner.summary()))
    finally:
        runner.close()


class SimulatorChild:
    """A running simulator child process; a context manager that always stops it."""

    def __init__(self, spec: SimulatorSpec) -> None:
        ctx = mp.get_context("spawn")
        self._parent_conn, child_conn = ctx.Pipe()
        self._stop = ctx.Event()
        self._process = ctx.Process(target=_child_main, args=(spec, child_conn, self._stop), name="coralguide-sim", daemon=True)
        self.endpoints: SimulatorEndpoints | None = None
        self.summary: dict[str, float] | None = None
        self.transport_factory = None  # sockets: the ground station opens its links itself (sitl.in_process hands one)
        self.ugps_transport = None  # the Underwater GPS over HTTP (endpoints.ugps_url): the client's default transport

    def start(self) -> SimulatorEndpoints:
        self._process.start()
        if not self._parent_conn.poll(_READY_TIMEOUT_S):
            self.stop()
            raise RuntimeError("the simulator did not start within 30 s")
        try:
            kind, payload = self._parent_conn.recv()
        except EOFError:
            kind, payload = "error", f"the child process ended (exit code {self._process.exitcode})"
        if kind != "ready":
            self.stop()
            raise RuntimeError(f"the simulator could not start: {payload}")
        self.endpoints = payload
        return payload

    def stop(self, timeout_s: float = 10.0) -> dict[str, float] | None:
        """Stop the child; its summary (simulated seconds, collisions, snags) if it sent one."""
        self._stop.set()
        if self._parent_conn.poll(timeout_s if self._process.is_alive() else 0.1):
            try:
                kind, payload = self._parent_conn.recv()
                if kind == "stopped":
                    self.summary = payload
            except EOFError:
                pass
        self._process.join(timeout=timeout_s)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(timeout=timeout_s)
        return self.summary

    def inject(self, fault: str) -> None:
        """Inject ``fault`` (``[VEHICLE:]KIND[:ARG][@T][+D]``, see ``sitl.faults``) into the running simulator."""
        from sitl.faults import parse_fault

        parse_fault(fault, source="fault")
        self._parent_conn.send(("fault", fault))

    @property
    def pid(self) -> int | None:
        return self._process.pid

    def __enter__(self) -> "SimulatorChild":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
