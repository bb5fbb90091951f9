"""Start the user's real ArduPilot SITL binaries for the pair: ArduSub (BlueROV2) and ArduRover (BlueBoat).

Give it a folder holding ``ardusub`` and ``ardurover``: the folder itself, its ``bin/`` (as
waf builds them under ``build/sitl``) or its ``build/sitl/bin/`` (an ArduPilot checkout).
Each binary runs in its own working folder (its ``eeprom.bin`` and logs stay apart), with
its output captured to a log file there, a parameter file written there and loaded with
``--defaults``, and its MAVLink on serial0 TCP. The physics is either the binary's own
(``vectored`` for ArduSub, ``motorboat`` for ArduRover) or this project's ``SimWorld``
with the tether and current, through ArduPilot's JSON interface (``sitl.ardupilot.bridge``).
This module launches the binaries (``ArduPilotPair``); ``sitl.ardupilot.session.start_ardupilot``
adds the world and bridge and returns the running session; the parameter sets are in
``sitl.ardupilot.params``.

Facts used (ArduPilot ``libraries/AP_HAL_SITL/SITL_cmdline.cpp``, reference section 4.1):
serial0 is TCP ``base_port``, serial1/serial2 ``base_port + 2/3``; ``-I n`` adds ``10 * n`` to
every port still at its compiled-in default when ``-I`` is parsed (5760, RC in UDP 5501, JSON
physics UDP 9002), so explicit ``--base-port``, ``--rc-in-port``, ``--sim-port-out`` are given
after ``-I`` and always win. Free ports are picked by default so that runs never collide;
``documented_ports(instance)`` gives the classic 5760 + 10 * instance layout. Serial0 is
``tcp:0`` without ``:wait`` so the boot does not block until a GCS connects.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Callable, Sequence

from coralguide.geodesy import GeoPoint, plan_to_geodetic
from coralguide.scenario import Scenario
from sitl.ardupilot.params import BlueBoatParams, BlueRov2Params, Physics, write_param_file

SUB_BINARY = "ardusub"
ROVER_BINARY = "ardurover"
BINARY_SUBDIRS = ("", "bin", "build/sitl/bin")  # where in the given folder the binaries may be
BASE_PORT = 5760
RC_IN_PORT = 5501
SIM_PORT_OUT = 9002
INSTANCE_PORT_STRIDE = 10
SERIAL1_OFFSET = 2
SERIAL2_OFFSET = 3
SUB_MODEL = "vectored"  # ArduSub's built-in BlueROV2 (SIM_Submarine, FRAME_CONFIG 1)
BOAT_MODEL = "motorboat"  # ArduRover's built-in boat (SIM_MotorBoat: servo 1 rudder, servo 3 throttle)
JSON_MODEL = "JSON:127.0.0.1"
AUV_INSTANCE = 0
ASV_INSTANCE = 1
SITL_DIR_ENV = "ARDUPILOT_SITL_DIR"
SKIP_REASON = (
    f"needs real ArduPilot SITL binaries: set {SITL_DIR_ENV} to a folder with ardusub and ardurover "
    "(or bin/ or build/sitl/bin/ holding them, as waf builds them)"
)


class SitlLaunchError(RuntimeError):
    """A binary that could not be found, started or reached, with what to check."""


@dataclass(frozen=True)
class SitlBinaries:
    ardusub: Path
    ardurover: Path


def find_binaries(sitl_dir: str | os.PathLike[str]) -> SitlBinaries:
    """The ``ardusub`` and ``ardurover`` executables in ``sitl_dir``, its ``bin/`` or its
    ``build/sitl/bin/``; ``SitlLaunchError`` naming the folder and the paths tried otherwise."""
    root = Path(sitl_dir).expanduser()
    if not root.is_dir():
        raise SitlLaunchError(
            f"ArduPilot SITL folder {root} does not exist or is not a folder; expected a folder with "
            f"{SUB_BINARY} and {ROVER_BINARY} (or bin/ or build/sitl/bin/ holding them)"
        )
    found: dict[str, Path] = {}
    for name in (SUB_BINARY, ROVER_BINARY):
        candidates = [root / sub / name if sub else root / name for sub in BINARY_SUBDIRS]
        path = next((c for c in candidates if c.is_file() and os.access(c, os.X_OK)), None)
        if path is None:
            present = [c for c in candidates if c.exists()]
            why = f" ({', '.join(str(c) for c in present)} exists but is not an executable file)" if present else ""
            raise SitlLaunchError(
                f"no executable {name} in {root}: looked at {', '.join(str(c) for c in candidates)}{why}; "
                f"build it in an ArduPilot checkout with './waf configure --board sitl && ./waf sub rover' "
                f"and point at the checkout or at build/sitl"
            )
        found[name] = path.resolve()
    return SitlBinaries(ardusub=found[SUB_BINARY], ardurover=found[ROVER_BINARY])


@dataclass(frozen=True)
class SitlHome:
    """Where SITL starts the vehicle: latitude, longitude (deg), altitude (m AMSL), heading
    (deg, 0 = north, clockwise)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    yaw_deg: float

    def arg(self) -> str:
        """The ``--home`` value, ``lat,lon,alt,yaw``."""
        return f"{self.lat_deg:.9f},{self.lon_deg:.9f},{self.alt_m:.3f},{self.yaw_deg:.2f}"


def home_for_start(origin: GeoPoint, start_ned: Sequence[float], start_yaw_rad: float) -> SitlHome:
    """The SITL home for a vehicle starting at ``start_ned`` (metres from the scenario origin).

    The home is on the surface above the start (altitude = origin altitude): a built-in
    model starts the vehicle at its home (a sub then dives from there); ArduSub's simulated
    pressure sensor expects a home at sea level (origin altitude 0), reference section 8.
    """
    home = plan_to_geodetic((start_ned[0], start_ned[1], 0.0), origin)
    return SitlHome(home.lat_deg, home.lon_deg, origin.alt_m, math.degrees(start_yaw_rad) % 360.0)


@dataclass(frozen=True)
class SitlPorts:
    """Ports one SITL binary uses: serial0 MAVLink TCP, RC input UDP, JSON physics UDP."""

    serial0_tcp: int
    rc_in_udp: int
    sim_out_udp: int  # where a JSON-model binary sends servo packets

    @property
    def serial1_tcp(self) -> int:
        return self.serial0_tcp + SERIAL1_OFFSET

    @property
    def serial2_tcp(self) -> int:
        return self.serial0_tcp + SERIAL2_OFFSET

    def mavlink_url(self) -> str:
        """pymavlink / MAVProxy connection string for serial0."""
        return f"tcp:127.0.0.1:{self.serial0_tcp}"


def documented_ports(instance: int) -> SitlPorts:
    """ArduPilot's default layout for ``-I instance``: 5760, 5501, 9002, each plus 10 * instance."""
    if instance < 0:
        raise ValueError(f"instance must be >= 0, got {instance}")
    offset = INSTANCE_PORT_STRIDE * instance
    return SitlPorts(BASE_PORT + offset, RC_IN_PORT + offset, SIM_PORT_OUT + offset)


def free_ports(attempts: int = 50) -> SitlPorts:
    """Ports free right now: a TCP base with base+2 and base+3 also free, and two UDP ports
    (RC in, JSON physics)."""
    for _ in range(attempts):
        base = _free_port(socket.SOCK_STREAM)
        if base + SERIAL2_OFFSET > 65535:
            continue
        if all(_port_is_free(base + off, socket.SOCK_STREAM) for off in (SERIAL1_OFFSET, SERIAL2_OFFSET)):
            return SitlPorts(base, _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_DGRAM))
    raise SitlLaunchError(f"found no free TCP port triple (base, base+2, base+3) in {attempts} tries")


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _port_is_free(port: int, kind: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True



@dataclass(frozen=True)
class SitlInstanceSpec:
    """Everything that goes on one binary's command line."""

    binary: Path
    instance: int
    model: str  # "vectored", "motorboat" or "JSON:127.0.0.1"
    home: SitlHome
    defaults: tuple[Path, ...]
    ports: SitlPorts
    speedup: float = 1.0
    wipe_eeprom: bool = True

    @property
    def uses_json(self) -> bool:
        return self.model.upper().startswith("JSON")


def build_command(spec: SitlInstanceSpec) -> list[str]:
    """The argv for one SITL binary (pure: no files, sockets or processes touched)."""
    if spec.speedup <= 0 or not math.isfinite(spec.speedup):
        raise ValueError(f"speedup must be positive, got {spec.speedup}")
    if spec.instance < 0:
        raise ValueError(f"instance must be >= 0, got {spec.instance}")
    argv = [
        str(spec.binary),
        # -I first: it shifts only ports still at their defaults, the explicit ones below win
        "-I", str(spec.instance),
        "--base-port", str(spec.ports.serial0_tcp),
        "--rc-in-port", str(spec.ports.rc_in_udp),
    ]
    if spec.uses_json:
        argv += ["--sim-port-out", str(spec.ports.sim_out_udp)]
    argv += [
        "--model", spec.model,
        "--speedup", f"{spec.speedup:g}",
        "--home", spec.home.arg(),
        # --uartA is the spelling every version accepts (4.5+ keep it as an alias of --serial0)
        "--uartA", "tcp:0",
    ]
    if spec.defaults:
        argv += ["--defaults", ",".join(str(p) for p in spec.defaults)]
    if spec.wipe_eeprom:
        argv.append("-w")
    return argv


class SitlProcess:
    """One running SITL binary: its log, its MAVLink URL, a bounded readiness wait, a clean stop."""

    def __init__(self, name: str, spec: SitlInstanceSpec, workdir: Path) -> None:
        self.name = name
        self.spec = spec
        self.workdir = workdir
        self.command = build_command(spec)
        self.log_path = workdir / f"{spec.binary.name}.log"
        self._process: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None

    @property
    def mavlink_url(self) -> str:
        return self.spec.ports.mavlink_url()

    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    @property
    def returncode(self) -> int | None:
        """None while running (or never started), else the exit code."""
        return None if self._process is None else self._process.poll()

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def start(self) -> None:
        """Start the binary in its working folder, output to ``log_path``."""
        if self._process is not None:
            raise SitlLaunchError(f"{self.name} ({self.spec.binary.name}) already started")
        self.workdir.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "wb")
        try:
            self._process = subprocess.Popen(
                self.command, cwd=self.workdir, stdin=subprocess.DEVNULL, stdout=self._log,
                stderr=subprocess.STDOUT, start_new_session=True,
            )
        except OSError as err:
            self._log.close()
            self._log = None
            raise SitlLaunchError(f"could not start {self.spec.binary}: {err}") from err

    def wait_ready(self, timeout_s: float, poll_s: float = 0.1) -> None:
        """Return once serial0 accepts a TCP connection; ``SitlLaunchError`` after ``timeout_s``
        or as soon as the process exits."""
        if self._process is None:
            raise SitlLaunchError(f"{self.spec.binary.name} was not started")
        deadline = time.monotonic() + timeout_s
        port = self.spec.ports.serial0_tcp
        while True:
            code = self._process.poll()
            if code is not None:
                raise SitlLaunchError(
                    f"{self.spec.binary} exited with code {code} before opening TCP 127.0.0.1:{port}; "
                    f"see its log {self.log_path}:\n{self.log_tail()}"
                )
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=poll_s):
                    return
            except OSError:
                pass
            if time.monotonic() >= deadline:
                raise SitlLaunchError(
                    f"{self.spec.binary} did not open TCP 127.0.0.1:{port} within {timeout_s:g} s; "
                    f"see its log {self.log_path}:\n{self.log_tail()}"
                )
            time.sleep(poll_s)

    def log_tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return "(no log)"
        return "\n".join(text.splitlines()[-lines:]) or "(empty log)"

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """Terminate, then kill if it has not exited after ``timeout_s``. Returns the exit
        code (None if never started). Idempotent."""
        process = self._process
        if process is not None and process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout_s)
        if self._log is not None:
            self._log.close()
            self._log = None
        return None if process is None else process.returncode


@dataclass(frozen=True)
class PairOptions:
    """How to run the pair. A JSON port given means that binary uses ``--model JSON`` and
    sends its servo packets to that UDP port (a ``JsonBridge`` endpoint); None means the
    built-in ``vectored`` / ``motorboat`` physics. Extra defaults files are loaded before
    ours, so the BlueROV2/BlueBoat values win."""

    speedup: float = 1.0
    wipe_eeprom: bool = True
    auv_json_port: int | None = None
    asv_json_port: int | None = None
    sub_params: BlueRov2Params = field(default_factory=BlueRov2Params)
    boat_params: BlueBoatParams = field(default_factory=BlueBoatParams)
    extra_defaults_auv: tuple[Path, ...] = ()
    extra_defaults_asv: tuple[Path, ...] = ()
    documented_ports: bool = False  # True: 5760 / 5770 (+5501/5511) instead of free ports
    # The surface role: "blueboat" (ardurover, boat_params) or "bluerov2" (a second ardusub,
    # instance 1, with surface_sub_params: its own system id).
    asv_vehicle: str = "blueboat"
    surface_sub_params: BlueRov2Params = field(default_factory=lambda: BlueRov2Params(sysid=2))
    ready_timeout_s: float = 60.0
    stop_timeout_s: float = 5.0


class ArduPilotPair:
    """ArduSub (instance 0, the AUV) and ArduRover (instance 1, the ASV) as a context manager;
    with ``options.asv_vehicle == "bluerov2"`` the ASV is a second ArduSub (instance 1, system
    id 2), a BlueROV2 flying the surface role as in the seed paper's tank trials.

    ``with ArduPilotPair(dir, origin=..., ...) as pair:`` starts both, waits until each
    serial0 accepts connections, and stops both on exit (terminate, then kill). Connect
    with ``pair.auv.mavlink_url`` and ``pair.asv.mavlink_url``.

    Homes: a built-in model starts its vehicle at its ``--home``, so that is put on the
    surface above the vehicle's start; a JSON binary is told where its vehicle is by the
    bridge, in NED from the scenario origin, so its home is the origin itself.
    """

    def __init__(
        self,
        sitl_dir: str | os.PathLike[str],
        *,
        origin: GeoPoint,
        auv_start_ned: Sequence[float] = (0.0, 0.0, 0.0),
        auv_start_yaw_rad: float = 0.0,
        asv_start_ned: Sequence[float] = (0.0, 0.0, 0.0),
        asv_start_yaw_rad: float = 0.0,
        workdir: str | os.PathLike[str] | None = None,
        options: PairOptions | None = None,
    ) -> None:
        self.options = opt = options or PairOptions()
        self.binaries = find_binaries(sitl_dir)
        self.workdir = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="coralguide-sitl-"))
        self.auv = self._process(
            "auv", self.binaries.ardusub, AUV_INSTANCE, opt.auv_json_port, origin, auv_start_ned, auv_start_yaw_rad,
            opt.sub_params.values, opt.extra_defaults_auv, "bluerov2.parm", SUB_MODEL,
        )
        if opt.asv_vehicle == "bluerov2":
            north, east = float(asv_start_ned[0]), float(asv_start_ned[1])
            self.asv = self._process(
                "asv", self.binaries.ardusub, ASV_INSTANCE, opt.asv_json_port, origin, (north, east, 0.0), asv_start_yaw_rad,
                opt.surface_sub_params.values, opt.extra_defaults_asv, "bluerov2-surface.parm", SUB_MODEL,
            )
        elif opt.asv_vehicle == "blueboat":
            self.asv = self._process(
                "asv", self.binaries.ardurover, ASV_INSTANCE, opt.asv_json_port, origin, asv_start_ned, asv_start_yaw_rad,
                opt.boat_params.values, opt.extra_defaults_asv, "blueboat.parm", BOAT_MODEL,
            )
        else:
            raise SitlLaunchError(f"--asv-vehicle {opt.asv_vehicle!r}: use blueboat or bluerov2")

    def _process(self, name: str, binary: Path, instance: int, json_port: int | None, origin: GeoPoint,
                 start_ned: Sequence[float], start_yaw_rad: float,
                 params: Callable[[Physics], dict[str, float]], extra_defaults: tuple[Path, ...],
                 param_file: str, builtin_model: str) -> SitlProcess:
        opt = self.options
        physics = Physics.BUILTIN if json_port is None else Physics.JSON
        workdir = self.workdir / name
        workdir.mkdir(parents=True, exist_ok=True)
        ours = write_param_file(workdir / param_file, params(physics))
        ports = documented_ports(instance) if opt.documented_ports else free_ports()
        if json_port is not None:
            ports = SitlPorts(ports.serial0_tcp, ports.rc_in_udp, json_port)
        home_ned = start_ned if physics is Physics.BUILTIN else (0.0, 0.0, 0.0)
        spec = SitlInstanceSpec(
            binary=binary, instance=instance, model=builtin_model if physics is Physics.BUILTIN else JSON_MODEL,
            home=home_for_start(origin, home_ned, start_yaw_rad), defaults=(*extra_defaults, ours), ports=ports,
            speedup=opt.speedup, wipe_eeprom=opt.wipe_eeprom,
        )
        return SitlProcess(name, spec, workdir)

    @classmethod
    def from_scenario(cls, sitl_dir: str | os.PathLike[str], scenario: Scenario, *,
                      workdir: str | os.PathLike[str] | None = None,
                      options: PairOptions | None = None) -> "ArduPilotPair":
        """Homes from the scenario's origin and each vehicle's start and start yaw; the surface
        role's binary from the scenario's ``asv_vehicle`` (overriding ``options.asv_vehicle``)."""
        options = replace(options or PairOptions(), asv_vehicle=scenario.asv_vehicle)
        return cls(
            sitl_dir, origin=scenario.origin,
            auv_start_ned=scenario.auv.start_ned, auv_start_yaw_rad=scenario.auv.start_yaw_rad,
            asv_start_ned=scenario.asv.start_ned, asv_start_yaw_rad=scenario.asv.start_yaw_rad,
            workdir=workdir, options=options,
        )

    @property
    def processes(self) -> tuple[SitlProcess, SitlProcess]:
        return (self.auv, self.asv)

    def start(self) -> None:
        """Start both binaries and wait (bounded) until both accept MAVLink connections."""
        try:
            for process in self.processes:
                process.start()
            for process in self.processes:
                process.wait_ready(self.options.ready_timeout_s)
        except BaseException:
            self.stop()
            raise

    def stop(self) -> None:
        """Stop both (terminate, then kill after ``stop_timeout_s``). Idempotent."""
        for process in (self.asv, self.auv):
            process.stop(self.options.stop_timeout_s)

    def __enter__(self) -> "ArduPilotPair":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
