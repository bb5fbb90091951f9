"""Start the user's real ArduPilot SITL binaries for the pair: ArduSub (BlueROV2) and ArduRover (BlueBoat).

Give it a folder holding ``ardusub`` and ``ardurover``: the folder itself, its ``bin/`` (as
waf builds them under ``build/sitl``) or its ``build/sitl/bin/`` (an ArduPilot checkout).
Each binary runs in its own working folder (its ``eeprom.bin`` and logs stay apart), with
its output captured to a log file there, a parameter file written there and loaded with
``--defaults``, and its MAVLink on serial0 TCP. The physics is either the binary's own
(``vectored`` for ArduSub, ``motorboat`` for ArduRover) or this project's ``SimWorld``
with the tether and current, through ArduPilot's JSON interface (``sitl.ardupilot_bridge``).
``start_ardupilot`` does all of it; ``ArduPilotPair`` is the binaries alone.

Facts used (ArduPilot ``libraries/AP_HAL_SITL/SITL_cmdline.cpp``, reference section 4.1):
serial0 is TCP ``base_port``, serial1/serial2 ``base_port + 2/3``; ``-I n`` adds ``10 * n`` to
every port still at its compiled-in default when ``-I`` is parsed (5760, RC in UDP 5501, JSON
physics UDP 9002), so explicit ``--base-port``, ``--rc-in-port``, ``--sim-port-out`` are given
after ``-I`` and always win. Free ports are picked by default so that runs never collide;
``documented_ports(instance)`` gives the classic 5760 + 10 * instance layout. Serial0 is
``tcp:0`` without ``:wait`` so the boot does not block until a GCS connects. Unknown names
in a defaults file are ignored by ArduPilot, so both the pre-4.7 and 4.7 parameter names are
written (SYSID_THISMAV and MAV_SYSID, SYSID_MYGCS and MAV_GCS_SYSID).
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import IO, Callable, Mapping, Sequence

import pymap3d

from coralguide.scenario import Origin, Scenario
from sitl.ardupilot_bridge import JsonBridge, documented_json_port
from sitl.physics.current import CurrentModel
from sitl.world import SimWorld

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

# Sensor calibration values sim_vehicle.py loads from Tools/autotest/default_params (sub.parm,
# rover.parm): without them the simulated IMU counts as uncalibrated and arming is refused.
_SITL_INS_CALIBRATION: dict[str, float] = {
    **{f"INS_ACC{n}OFFS_{axis}": 0.001 for n in ("", "2") for axis in "XYZ"},
    **{f"INS_ACC{n}SCAL_{axis}": 1.001 for n in ("", "2") for axis in "XYZ"},
}
# sub.parm's compass offsets: they cancel SITL's default simulated offsets (SIM_MAG1_OFS 5, 13, -18)
_SITL_COMPASS = {f"COMPASS_OFS{n}_{axis}": v for n in ("", "2", "3") for axis, v in zip("XYZ", (5, 13, -18))}


class SitlLaunchError(RuntimeError):
    """A binary that could not be found, started or reached, with what to check."""


class Physics(Enum):
    """Which physics drives the binaries: their own built-in models, or this project's
    ``SimWorld`` (tether, current, obstacles) through the JSON interface."""

    BUILTIN = "builtin"
    JSON = "coralguide"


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


def home_for_start(origin: Origin, start_ned: Sequence[float], start_yaw_rad: float) -> SitlHome:
    """The SITL home for a vehicle starting at ``start_ned`` (metres from the scenario origin).

    The home is on the surface above the start (altitude = origin altitude): a built-in
    model starts the vehicle at its home (a sub then dives from there); ArduSub's simulated
    pressure sensor expects a home at sea level (origin altitude 0), reference section 8.
    """
    lat, lon, _ = pymap3d.ned2geodetic(start_ned[0], start_ned[1], 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return SitlHome(float(lat), float(lon), origin.alt_m, math.degrees(start_yaw_rad) % 360.0)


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
class BlueRov2Params:
    """The BlueROV2 parameter set for ArduSub. ``frame_config`` 1 = vectored (BlueROV2),
    2 = vectored 6DOF (Heavy). ``fs_pilot_input``: 0 off, 1 warn, 2 disarm (the firmware
    default; SITL's own RC input at 50 Hz keeps it quiet). ``fs_gcs_enable`` None keeps the
    firmware default (2, disarm 5 s after the last GCS heartbeat). ``extra`` wins."""

    sysid: int = 1
    gcs_sysid: int = 255
    frame_config: int = 1
    fs_pilot_input: int = 2
    fs_gcs_enable: int | None = None
    extra: Mapping[str, float] = field(default_factory=dict)

    def values(self) -> dict[str, float]:
        values: dict[str, float] = {
            **_SITL_INS_CALIBRATION,
            **_SITL_COMPASS,
            "BATT_MONITOR": 4,
            "FRAME_CONFIG": self.frame_config,
            **_sysid_params(self.sysid, self.gcs_sysid),
            "FS_PILOT_INPUT": self.fs_pilot_input,
        }
        if self.fs_gcs_enable is not None:
            values["FS_GCS_ENABLE"] = self.fs_gcs_enable
        values.update(self.extra)
        return values


@dataclass(frozen=True)
class BlueBoatParams:
    """The BlueBoat parameter set for ArduRover (FRAME_CLASS 2 = boat: heartbeat SURFACE_BOAT).

    ``skid_steering`` None means: port/starboard thrusters on SERVO1/SERVO3 (ThrottleLeft 73,
    ThrottleRight 74, 1000..1500..2000 us) with JSON physics, as the real BlueBoat; but
    ArduRover's default rudder-and-throttle outputs with the built-in ``motorboat`` model,
    whose physics reads servo 1 as a rudder and servo 3 as throttle. Speeds as ArduPilot's
    BlueBoat model uses them (SITL_Models Gazebo/docs/BlueBoat.md). ``extra`` wins.
    """

    sysid: int = 2
    gcs_sysid: int = 255
    cruise_speed_m_s: float = 2.0
    cruise_throttle_pct: float = 50.0
    wp_speed_m_s: float = 2.0
    skid_steering: bool | None = None
    extra: Mapping[str, float] = field(default_factory=dict)

    def values(self, physics: Physics = Physics.JSON) -> dict[str, float]:
        skid = self.skid_steering if self.skid_steering is not None else physics is Physics.JSON
        values: dict[str, float] = {
            **_SITL_INS_CALIBRATION,
            **_SITL_COMPASS,
            "BATT_MONITOR": 4,
            "FRAME_CLASS": 2,
            **_sysid_params(self.sysid, self.gcs_sysid),
            "CRUISE_SPEED": self.cruise_speed_m_s,
            "CRUISE_THROTTLE": self.cruise_throttle_pct,
            "WP_SPEED": self.wp_speed_m_s,
            "SERVO1_MIN": 1000, "SERVO1_TRIM": 1500, "SERVO1_MAX": 2000,
            "SERVO3_MIN": 1000, "SERVO3_TRIM": 1500, "SERVO3_MAX": 2000,
            "RC1_MIN": 1000, "RC1_MAX": 2000, "RC1_TRIM": 1500,
            "RC3_MIN": 1000, "RC3_MAX": 2000, "RC3_TRIM": 1500,
        }
        if skid:
            values["SERVO1_FUNCTION"] = 73  # throttle left (port thruster)
            values["SERVO3_FUNCTION"] = 74  # throttle right (starboard thruster)
        values.update(self.extra)
        return values


def _sysid_params(sysid: int, gcs_sysid: int) -> dict[str, float]:
    for name, value in (("sysid", sysid), ("gcs_sysid", gcs_sysid)):
        if not 1 <= value <= 255:
            raise ValueError(f"{name} must be 1..255, got {value}")
    # pre-4.7 and 4.7 names; the binary ignores the ones it does not know
    return {"SYSID_THISMAV": sysid, "MAV_SYSID": sysid, "SYSID_MYGCS": gcs_sysid, "MAV_GCS_SYSID": gcs_sysid}


def write_param_file(path: str | os.PathLike[str], values: Mapping[str, float]) -> Path:
    """Write ``NAME VALUE`` lines (ArduPilot's defaults-file format) and return the path."""
    out = Path(path)
    lines = []
    for name, value in values.items():
        if not name or " " in name or len(name) > 16:
            raise ValueError(f"not an ArduPilot parameter name: {name!r}")
        if not math.isfinite(float(value)):
            raise ValueError(f"{name} must be finite, got {value}")
        text = str(int(value)) if float(value).is_integer() else repr(float(value))
        lines.append(f"{name} {text}\n")
    out.write_text("".join(lines), encoding="ascii")
    return out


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
    ready_timeout_s: float = 60.0
    stop_timeout_s: float = 5.0


class ArduPilotPair:
    """ArduSub (instance 0, the AUV) and ArduRover (instance 1, the ASV) as a context manager.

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
        origin: Origin,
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
            lambda physics: opt.sub_params.values(), opt.extra_defaults_auv, "bluerov2.parm", SUB_MODEL,
        )
        self.asv = self._process(
            "asv", self.binaries.ardurover, ASV_INSTANCE, opt.asv_json_port, origin, asv_start_ned, asv_start_yaw_rad,
            opt.boat_params.values, opt.extra_defaults_asv, "blueboat.parm", BOAT_MODEL,
        )

    def _process(self, name: str, binary: Path, instance: int, json_port: int | None, origin: Origin,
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
        """Homes from the scenario's origin and each vehicle's start and start yaw."""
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


class ArduPilotSession:
    """Both binaries running, with this project's world and JSON bridge behind them when
    the physics is ``Physics.JSON``. Made by ``start_ardupilot``; stop with ``stop()`` or
    use it as a context manager."""

    def __init__(self, pair: ArduPilotPair, physics: Physics, bridge: JsonBridge | None = None,
                 world: SimWorld | None = None) -> None:
        self.pair = pair
        self.physics = physics
        self.bridge = bridge  # None with built-in physics
        self.world = world  # None with built-in physics

    @property
    def auv_url(self) -> str:
        """MAVLink connection string of the ArduSub (BlueROV2) binary."""
        return self.pair.auv.mavlink_url

    @property
    def asv_url(self) -> str:
        """MAVLink connection string of the ArduRover (BlueBoat) binary."""
        return self.pair.asv.mavlink_url

    def describe(self) -> str:
        """Human-readable lines: physics, and per vehicle its binary, instance, system id,
        MAVLink URL, JSON port (if any) and log file."""
        opt = self.pair.options
        lines = [f"ArduPilot SITL, physics: {self.physics.value}, speedup {opt.speedup:g}, folder {self.pair.workdir}"]
        for process, sysid, kind in (
            (self.pair.auv, opt.sub_params.sysid, "BlueROV2"),
            (self.pair.asv, opt.boat_params.sysid, "BlueBoat"),
        ):
            spec = process.spec
            json_part = f", JSON physics UDP {spec.ports.sim_out_udp}" if spec.uses_json else f", model {spec.model}"
            lines.append(
                f"  {process.name} ({kind}, {spec.binary.name} -I {spec.instance}, sysid {sysid}): "
                f"{process.mavlink_url}{json_part}, log {process.log_path}"
            )
        return "\n".join(lines)

    def check(self) -> None:
        """Raise ``SitlLaunchError`` if a binary has exited or the bridge thread failed."""
        for process in self.pair.processes:
            code = process.returncode
            if code is not None:
                raise SitlLaunchError(
                    f"{process.spec.binary.name} ({process.name}) exited with code {code}; "
                    f"see its log {process.log_path}:\n{process.log_tail()}"
                )
        failure = None if self.bridge is None else self.bridge.failure
        if failure is not None:
            raise SitlLaunchError(f"the JSON physics bridge stopped: {failure!r}")

    def serve(self, duration_s: float | None = None, poll_s: float = 0.5) -> None:
        """Block while both run: return after ``duration_s`` (None: until interrupted), raise
        ``SitlLaunchError`` as soon as a binary exits or the bridge fails."""
        deadline = None if duration_s is None else time.monotonic() + duration_s
        while deadline is None or time.monotonic() < deadline:
            self.check()
            time.sleep(poll_s if deadline is None else max(0.0, min(poll_s, deadline - time.monotonic())))
        self.check()

    def stop(self) -> None:
        """Stop both binaries, then the bridge. Idempotent."""
        try:
            self.pair.stop()
        finally:
            if self.bridge is not None:
                self.bridge.close()

    def __enter__(self) -> "ArduPilotSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def start_ardupilot(
    sitl_dir: str | os.PathLike[str],
    scenario: Scenario,
    *,
    physics: Physics = Physics.BUILTIN,
    current: tuple[float, float, float] | CurrentModel | None = None,
    seed: int = 0,
    physics_rate_hz: float = 400.0,
    workdir: str | os.PathLike[str] | None = None,
    options: PairOptions | None = None,
) -> ArduPilotSession:
    """Start ArduSub and ArduRover SITL for ``scenario`` and return the running session.

    With ``Physics.JSON`` the ``SimWorld`` (``current``: NED m/s or a ``CurrentModel``;
    ``seed``; ``physics_rate_hz``, 400 = ArduSub's loop rate) and its ``JsonBridge`` start
    first, on ArduPilot's documented JSON ports 9002/9012 when ``options.documented_ports``
    and on free ports otherwise, and the binaries are pointed at them. ``current``, ``seed``
    and ``physics_rate_hz`` are unused with ``Physics.BUILTIN``. Blocks until both binaries accept MAVLink (``options.ready_timeout_s``); on any
    failure everything started is stopped and ``SitlLaunchError`` (or ``OSError`` for a
    JSON port in use) is raised.
    """
    opt = options or PairOptions()
    if physics is Physics.BUILTIN:
        pair = ArduPilotPair.from_scenario(sitl_dir, scenario, workdir=workdir,
                                           options=replace(opt, auv_json_port=None, asv_json_port=None))
        pair.start()
        return ArduPilotSession(pair, physics)
    find_binaries(sitl_dir)  # fail on a wrong folder before binding anything
    world = SimWorld(scenario, current=current, seed=seed, physics_rate_hz=physics_rate_hz)
    ports = ({"auv": documented_json_port(AUV_INSTANCE), "asv": documented_json_port(ASV_INSTANCE)}
             if opt.documented_ports else {"auv": 0, "asv": 0})
    bridge = JsonBridge(world, ports=ports)
    try:
        bridge.start()
        pair = ArduPilotPair.from_scenario(sitl_dir, scenario, workdir=workdir, options=replace(
            opt, auv_json_port=bridge.port("auv"), asv_json_port=bridge.port("asv")))
        session = ArduPilotSession(pair, physics, bridge, world)
        pair.start()
    except BaseException:
        bridge.close()
        raise
    return session
