"""``coralguide sitl``: run the simulated pair until stopped, printing where to connect."""

from __future__ import annotations

import signal
import threading
from typing import Callable, Sequence

from coralguide.scenario import Scenario
from sitl.dvl_a50 import DvlA50Server
from sitl.faults import parse_faults
from sitl.mavlink import AutopilotOptions
from sitl.mavlink.estimator import EstimationErrorConfig
from sitl.mavlink.impairment import parse_links
from sitl.physics.waves import significant_wave_height_m
from sitl.runner import DEFAULT_ENDPOINTS, SimulatorConfig, SimulatorRunner, open_endpoints
from sitl.ugps_server import UgpsServer


def parse_dvl(text: str | None) -> tuple[str, int] | None:
    """"HOST:PORT" or "off" -> where to serve the DVL A50 JSON API (None: not at all)."""
    if text is None or text.lower() == "off":
        return None
    host, sep, port_text = text.rpartition(":")
    if not sep or not host or not port_text.isdigit() or int(port_text) > 65535:
        raise ValueError(f"--dvl {text!r}: expected HOST:PORT (the A50 listens on 16171) or 'off'")
    return host, int(port_text)


def parse_ugps(text: str | None) -> tuple[str, int] | None:
    """"HOST:PORT" or "off" -> where to serve the Underwater GPS HTTP API (None: not at all)."""
    if text is None or text.lower() == "off":
        return None
    host, sep, port_text = text.rpartition(":")
    if not sep or not host or not port_text.isdigit() or int(port_text) > 65535:
        raise ValueError(f"--ugps {text!r}: expected HOST:PORT (e.g. 127.0.0.1:8094; the topside serves port 80) or 'off'")
    return host, int(port_text)


def parse_ugps_antenna(text: str | None) -> tuple[tuple[float, float], float] | None:
    """"boat" (or None) -> None, the antenna on the boat; "N,E[,HEADING]" (plan metres, degrees
    clockwise from north) -> a fixed antenna ((north, east), heading)."""
    if text is None or text.strip().lower() == "boat":
        return None
    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (2, 3):
        raise ValueError(f"--ugps-antenna {text!r}: expected 'boat' or N,E[,HEADING] (plan metres, degrees), e.g. 0,-5,90")
    return (values[0], values[1]), (values[2] if len(values) == 3 else 0.0)


_EVERY_INTERFACE = ("0.0.0.0", "", "::", "*")


def listening_warnings(asv: Sequence[str], auv: Sequence[str], dvl: tuple[str, int] | None,
                       ugps: tuple[str, int] | None = None) -> list[str]:
    """A warning for each socket that would listen on every network interface (0.0.0.0): anyone on
    the network could then command the vehicles. Every default binds 127.0.0.1."""
    warnings = []
    for vehicle, specs in (("asv", asv), ("auv", auv)):
        for spec in specs:
            kind, _, rest = spec.partition(":")
            host = rest.rpartition(":")[0]
            if kind.lower() in ("udpin", "udp", "tcpin", "tcp") and host in _EVERY_INTERFACE:
                warnings.append(f"warning: --{vehicle} {spec} listens on every network interface: anyone on the network "
                                "can command the vehicle (use 127.0.0.1 unless another machine must connect)")
    if dvl is not None and dvl[0] in _EVERY_INTERFACE:
        warnings.append(f"warning: --dvl {dvl[0]}:{dvl[1]} serves the DVL on every network interface")
    if ugps is not None and ugps[0] in _EVERY_INTERFACE:
        warnings.append(f"warning: --ugps {ugps[0]}:{ugps[1]} serves the Underwater GPS on every network interface "
                        "(anyone on the network can read the ROV's position and send it depths)")
    return warnings


def _open_radio(spec: str, out: Callable[[str], None]):
    """The one endpoint both vehicles share (``--radio``); ValueError naming the option and the fix."""
    from sitl.mavlink.endpoint import open_endpoint

    if listening_warnings([spec], [], None):
        out(f"warning: --radio {spec} listens on every network interface: anyone on the network can command both vehicles")
    try:
        return open_endpoint(spec)
    except OSError as exc:
        raise ValueError(f"--radio {spec}: cannot open it ({exc.strerror or exc}); pick another port") from None
    except ValueError as exc:
        raise ValueError(f"--radio {spec}: {exc}") from None


def run_sitl(
    scenario: Scenario,
    *,
    speedup: float = 1.0,
    asv: Sequence[str] | None = None,
    auv: Sequence[str] | None = None,
    current: tuple[float, float, float] | None = None,
    current_variation: tuple[float, float] | None = None,
    seed: int = 0,
    duration_s: float | None = None,
    dvl: tuple[str, int] | None = None,
    ugps: tuple[str, int] | None = None,
    ugps_antenna: tuple[tuple[float, float], float] | None = None,
    out: Callable[[str], None] = print,
    stop: threading.Event | None = None,
    fast_boot: bool = False,
    estimation_error: str = "off",
    sea_state: float = 0.0,
    faults: Sequence[str] = (),
    links: Sequence[str] = (),
    radio: str | None = None,
) -> int:
    """Run the simulator for ``scenario`` until SIGINT/SIGTERM, ``stop`` or ``duration_s``.

    Returns the process exit code (0). Raises ValueError on a bad endpoint, fault, link,
    estimation preset or sea state (the message names the option).
    """
    try:
        EstimationErrorConfig.preset(estimation_error)
    except ValueError as exc:
        raise ValueError(f"--estimation-error: {exc}") from None
    try:
        significant_wave_height_m(sea_state)
    except ValueError as exc:
        raise ValueError(f"--sea-state: {exc}") from None
    parse_faults(faults)
    parse_links(links)
    config = SimulatorConfig(speedup=speedup, current_ned=current, current_variation=current_variation, seed=seed,
                             fast_boot=fast_boot, estimation_error=None if estimation_error == "off" else estimation_error,
                             sea_state=sea_state, faults=tuple(faults), links=tuple(links))  # fmt: skip
    if radio:  # one radio for both (sitl.radio): the vehicles' own endpoints only if asked for
        specs = {"asv": list(asv or []), "auv": list(auv or [])}
    else:
        specs = {"asv": list(asv or [DEFAULT_ENDPOINTS["asv"]]), "auv": list(auv or [DEFAULT_ENDPOINTS["auv"]])}
    for warning in listening_warnings(specs["asv"], specs["auv"], dvl, ugps):
        out(warning)
    radio_endpoints = [_open_radio(radio, out)] if radio else []
    try:
        endpoints = open_endpoints(specs)
    except ValueError:
        for e in radio_endpoints:
            e.close()
        raise
    server = ugps_server = None
    try:
        if dvl is not None:
            try:
                server = DvlA50Server(dvl[0], dvl[1], epoch_offset_s=AutopilotOptions().unix_time_at_zero_s)
            except OSError as exc:
                raise ValueError(f"--dvl {dvl[0]}:{dvl[1]}: cannot listen there ({exc.strerror or exc}); pick another port or 'off'") from None
        if ugps is not None:
            fixed = {} if ugps_antenna is None else {"antenna_plan_ne_m": ugps_antenna[0], "antenna_heading_deg": ugps_antenna[1]}
            try:
                ugps_server = UgpsServer(ugps[0], ugps[1], origin=scenario.origin, seed=seed, **fixed)
            except OSError as exc:
                raise ValueError(f"--ugps {ugps[0]}:{ugps[1]}: cannot listen there ({exc.strerror or exc}); pick another port or 'off'") from None
    except ValueError:
        for e in [*radio_endpoints, *(e for eps in endpoints.values() for e in eps)]:
            e.close()
        if server is not None:
            server.close()
        raise
    stop = stop or threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
    try:
        with SimulatorRunner(scenario, endpoints, config, dvl=server, ugps=ugps_server, on_fault=lambda e: out("  " + e.text),
                             radio=radio_endpoints) as runner:
            drift = f", varying by {current_variation[0]:g} m/s over ~{current_variation[1]:g} s" if current_variation else ""
            out(f"CoralGuide simulator: scenario '{scenario.name}', speed-up {speedup:g}x" + (f", current {current} m/s" if current else "") + drift)
            extras = [("fast boot" if fast_boot else "the firmware's start-up (--fast-boot to skip)"),
                      f"estimation error {estimation_error}", f"sea state {sea_state:g}"]  # fmt: skip
            out("  " + ", ".join(extras) + (f"; faults: {', '.join(faults)}" if faults else ""))
            for line in runner.describe():
                out("  " + line)
            o = scenario.origin
            out("  e.g. mavproxy.py --master " + (runner.radios[0].client_url if runner.radios else runner.endpoints["auv"][0].client_url)
                + f"  then 'setorigin {o.lat_deg:.7f} {o.lon_deg:.7f} {o.alt_m:g}' (the ROV has no GPS)")
            out("  Ctrl-C stops the simulator")
            stats = runner.run(stop.is_set, duration_s)
            counters = runner.world.counters
            out(
                f"stopped after {stats.sim_s:.1f} s simulated in {stats.wall_s:.1f} s "
                f"({stats.speed:.1f}x); collisions {counters.collisions}, seabed contacts "
                f"{counters.seabed_contacts}, tether snags {counters.tether_snags}"
            )
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def run_ardupilot(
    scenario: Scenario,
    sitl_dir: str,
    *,
    physics: str = "builtin",
    speedup: float = 1.0,
    current: tuple[float, float, float] | None = None,
    seed: int = 0,
    duration_s: float | None = None,
    out: Callable[[str], None] = print,
) -> int:
    """Run the user's real ``ardusub`` and ``ardurover`` SITL for ``scenario`` until
    SIGINT/SIGTERM or ``duration_s`` (wall seconds), with their own physics
    (``physics="builtin"``) or this project's world and tether (``"coralguide"``).

    Raises ``SitlLaunchError`` (a RuntimeError) naming the folder and what is missing.
    """
    from sitl.ardupilot.launcher import PairOptions
    from sitl.ardupilot.params import Physics
    from sitl.ardupilot.session import start_ardupilot

    stop = threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
    try:
        with start_ardupilot(sitl_dir, scenario, physics=Physics(physics), current=current, seed=seed, options=PairOptions(speedup=speedup)) as session:
            out(session.describe())
            out("  note: ArduPilot SITL's own TCP ports listen on every interface (the binaries offer no bind address)")
            out("  Ctrl-C stops both binaries")
            elapsed = 0.0
            while not stop.is_set() and (duration_s is None or elapsed < duration_s):
                session.serve(duration_s=0.5)
                elapsed += 0.5
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0

