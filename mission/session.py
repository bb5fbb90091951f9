"""Both vehicles' links and adapters, opened from connection strings and closed together.

``VehicleSession`` is what ``coralguide run``, ``demo`` and ``tui`` share: it opens one link
per vehicle (``hardware.link``), or, with ``link`` (``--link CONN``), one radio carrying both
(``hardware.radio``: each vehicle found by its HEARTBEAT or named by ``asv_sysid``/``auv_sysid``,
its telemetry fitted with the other's into the one radio, ``hardware.radio_fit``), wraps them
in the adapters of their platforms (the surface role's ArduRover, or ArduSub for a BlueROV2 held
at the surface; the ROV's ArduSub), and
optionally sets up MAVLink2 signing on both once they are heard, and fits each vehicle's
telemetry to its link (``hardware.telemetry_fit``: to ``link_rate_baud`` when given, else by
probing when the link loses packets). Listening on all
interfaces (``udpin:0.0.0.0:...``) is allowed, since that is how a topside hears BlueOS,
but it is said out loud.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable

from coralguide.geodesy import GeoPoint
from coralguide.vehicles import VEHICLES
from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.link import LinkOptions, MavlinkLink
from hardware.radio import RadioOptions, SharedRadio
from hardware.radio_fit import radio_fitter
from hardware.signing import SigningKey
from hardware.telemetry_fit import FitOptions, TelemetryFitter, capacity_of_baud
from hardware.timebase import WALL, Timebase
from hardware.transport import ConnectionSpec, Transport, open_transport, parse_connection
from hardware.ugps_transport import UgpsTransport

log = logging.getLogger(__name__)
VIRTUAL_POLL_S = 0.02  # a link reader's longest wait before its periodic work, in virtual time (the wall's: LinkOptions.poll_s)


@dataclass(frozen=True)
class SessionOptions:
    """``asv``/``auv``: one connection per vehicle; or ``link``: one radio carrying both (then
    ``asv``/``auv`` stay empty and ``asv_sysid``/``auv_sysid`` may name the vehicles' system ids)."""

    asv: str = ""
    auv: str = ""
    gcs_system_id: int = 255
    signing_key: SigningKey | None = None
    boat_hold_mode: str = "LOITER"  # station keeping; HOLD stops the motors and the boat drifts
    dvl: str | None = None  # HOST:PORT of the ROV's Water Linked A50 (its independent dead reckoning)
    link_rate_baud: float | None = None  # both links' radio rate (--link-rate): telemetry is fitted into it
    fit_telemetry: bool = True  # lower the telemetry rates when a link saturates (hardware.telemetry_fit)
    asv_vehicle: str = "blueboat"  # the surface role's platform: "blueboat" (ArduRover) or "bluerov2" (ArduSub at the surface)
    ugps: str | None = None  # the Water Linked UGPS topside, http://HOST[:PORT] (--ugps; its default address 192.168.2.94),
    # or an in-process simulator's memory://ugps (with VehicleSession's ugps_transport)
    link: str | None = None  # one radio for the pair (--link CONN)
    asv_sysid: int | None = None
    auv_sysid: int | None = None

    def __post_init__(self) -> None:
        if self.link and (self.asv or self.auv):
            raise ValueError("--link carries both vehicles: give it alone, or --asv and --auv (one link each), not both")
        if not self.link and not (self.asv and self.auv):
            raise ValueError("give --link CONN (one radio carrying both vehicles) or --asv CONN and --auv CONN")
        if not self.link and (self.asv_sysid is not None or self.auv_sysid is not None):
            raise ValueError("--asv-sysid/--auv-sysid pick the vehicles out of one radio: use them with --link")

    @property
    def endpoints(self) -> dict[str, str]:
        """What the run log records as each vehicle's connection (over one radio: the radio's)."""
        return {"asv": self.link or self.asv, "auv": self.link or self.auv}


def surface_adapter(options: SessionOptions, link: MavlinkLink, plan_origin: GeoPoint) -> ArduRoverAdapter | ArduSubAdapter:
    """The surface role's adapter for its platform (``options.asv_vehicle``)."""
    if options.asv_vehicle == "bluerov2":
        return ArduSubAdapter(link, plan_origin=plan_origin, name="asv")
    if options.asv_vehicle == "blueboat":
        return ArduRoverAdapter(link, plan_origin=plan_origin, name="asv", hold_mode=options.boat_hold_mode)
    raise ValueError(f"--asv-vehicle {options.asv_vehicle!r}: use blueboat or bluerov2")


class VehicleSession:
    """The boat and the ROV, connected."""

    def __init__(self, options: SessionOptions, plan_origin: GeoPoint, *, warn: Callable[[str], None] = log.warning,
                 timebase: Timebase = WALL, transport_factory: Callable[[ConnectionSpec], Transport] = open_transport,
                 ugps_transport: UgpsTransport | None = None) -> None:
        """``timebase`` and ``transport_factory``: the computer's clock and sockets, or a virtual-time
        flight's (``hardware.virtual_time``, ``hardware.memory_transport``); ``ugps_transport``: how
        the UGPS topside ``options.ugps`` is reached (None: HTTP; a virtual-time flight's simulator
        hands an in-memory one, ``hardware.ugps_memory``)."""
        self.options = options
        self.timebase = timebase
        # In virtual time a reader's idle pass costs CPU and nothing else (no socket to drain): 50 Hz.
        link_options = LinkOptions(gcs_system_id=options.gcs_system_id, **({"poll_s": VIRTUAL_POLL_S} if timebase.virtual else {}))
        self.radio: SharedRadio | None = None
        if options.link:
            self.radio = open_radio(options, link_options, warn=warn, timebase=timebase, transport_factory=transport_factory)
            self.links: dict[str, MavlinkLink] = dict(self.radio.links)
        else:
            specs = {"asv": parse_connection(options.asv), "auv": parse_connection(options.auv)}
            for vehicle, spec in specs.items():
                if spec.listens_on_all_interfaces:
                    warn(f"--{vehicle} {spec.text} listens on every network interface: anyone on the network can reach it")
            self.links = {v: MavlinkLink(specs[v], name=v, options=link_options, timebase=timebase, transport_factory=transport_factory)
                          for v in VEHICLES}
        self.adapters = {"asv": surface_adapter(options, self.links["asv"], plan_origin),
                         "auv": ArduSubAdapter(self.links["auv"], plan_origin=plan_origin, name="auv")}
        capacity = capacity_of_baud(options.link_rate_baud) if options.link_rate_baud else None
        self.fitters: dict[str, TelemetryFitter] = {}
        if options.fit_telemetry and self.radio is not None:  # one budget: both vehicles' telemetry in the one radio
            self.fitters = {"radio": radio_fitter(self.radio, [a.streams for a in self.adapters.values()],
                                                  FitOptions(capacity_bytes_s=capacity))}
        elif options.fit_telemetry:
            self.fitters = {v: TelemetryFitter(a.link, a.streams, FitOptions(capacity_bytes_s=capacity))
                            for v, a in self.adapters.items()}

        self.dvl = None
        if options.dvl:
            from hardware.dvl_a50 import DvlA50Client

            host, _, port = options.dvl.rpartition(":")
            if not host or not port.isdigit():
                raise ValueError(f"--dvl {options.dvl!r}: expected HOST:PORT (the A50 listens on 16171)")
            self.dvl = DvlA50Client(host, int(port))

        self.ugps = None  # mission.executor.ugps.UgpsFixes: the Water Linked UGPS topside's fixes of the ROV
        if options.ugps:
            self.ugps = _open_ugps(options.ugps, self.adapters["auv"], plan_origin, timebase=timebase, transport=ugps_transport)

    def start(self) -> "VehicleSession":
        if self.radio is not None:
            self.radio.start()
        for link in self.links.values():
            link.start()
        if self.dvl is not None:
            self.dvl.start()
        if self.ugps is not None:
            self.ugps.feed.start()
        return self

    def setup_signing(self, timeout_s: float = 10.0) -> list[str]:
        """Give both vehicles the key once they are heard; the problems, if any."""
        key = self.options.signing_key
        if key is None:
            return []
        problems = []
        for vehicle, adapter in self.adapters.items():
            if adapter.wait_heartbeat(timeout_s) is None:
                problems.append(f"{vehicle}: not heard, signing not set up")
                continue
            adapter.setup_signing(key)
        return problems

    def close(self) -> None:
        for link in self.links.values():
            link.close()
        if self.radio is not None:
            self.radio.close()
        if self.dvl is not None:
            self.dvl.close()
        if self.ugps is not None:
            self.ugps.feed.close(timeout_s=2.0)

    def __enter__(self) -> "VehicleSession":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_radio(options: SessionOptions, link_options: LinkOptions, *, warn: Callable[[str], None] = log.warning,
               timebase: Timebase = WALL, transport_factory: Callable[[ConnectionSpec], Transport] = open_transport) -> SharedRadio:
    """The one radio ``options.link`` names, with a link for each vehicle on it (not started)."""
    assert options.link
    spec = parse_connection(options.link)
    if spec.listens_on_all_interfaces:
        warn(f"--link {spec.text} listens on every network interface: anyone on the network can reach both vehicles")
    ids = {v: s for v, s in (("asv", options.asv_sysid), ("auv", options.auv_sysid)) if s is not None}
    radio = SharedRadio(spec, RadioOptions(system_ids=ids), timebase=timebase, transport_factory=transport_factory)
    for vehicle in VEHICLES:
        radio.link(vehicle, link_options)
    return radio


def _open_ugps(url: str, rov, plan_origin: GeoPoint, *, timebase: Timebase = WALL, transport: UgpsTransport | None = None):
    """The UGPS topside's fixes of the ROV, polled on the ROV's clock (the feed's thread and pacing on
    ``timebase``), the ROV's depth sent to its Locator (the A1 needs it) from its pressure sensor."""
    from hardware.ugps import MEMORY_SCHEME, UgpsClient, normalize_url
    from hardware.ugps_feed import UgpsFeed
    from mission.executor.ugps import UgpsFixes

    client = UgpsClient(url if url.startswith(MEMORY_SCHEME) else normalize_url(url), transport=transport)

    def depth():
        state = rov.state()
        return None if state.depth_m is None else (float(state.depth_m), 10.0)

    clock = rov.link.clock
    rate_hz = 10.0  # polled faster than the topside's 1-4 Hz, so that a new fix is at most 0.1 s old when read ...
    latency_s = 0.5 + 0.5 / rate_hz  # ... and its stated latency (Water Linked: about 0.5 s) gets half of that on top
    return UgpsFixes(lambda on_fix: UgpsFeed(client, rate_hz=rate_hz, on_fix=on_fix, depth_source=depth, latency_s=latency_s,
                                             clock=lambda: clock.now_s() or 0.0, pace=lambda: clock.rate, timebase=timebase),
                     plan_origin)
