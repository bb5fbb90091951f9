"""This project's physics behind real ArduPilot SITL: JSON servo frames in, one shared ``SimWorld``.

Each bridged vehicle ("auv" = ArduSub, "asv" = ArduRover) gets its own UDP socket, the port
its binary sends servo packets to (``--sim-port-out``; ArduPilot's default is 9002 + 10 * the
instance, see ``documented_json_port``). A servo packet's PWM becomes that vehicle's motor
override (``MotorMap``), and the reply is the vehicle's state as SIM_JSON reads it
(``sensor_state``).

Lockstep with two binaries and one world. Each vehicle keeps its own clock: the timestamp
it is sent grows by exactly ``1 / frame_rate`` per answered frame, so each SITL sees a
steady physics rate of its own. A vehicle's clock maps to world time by a fixed offset set
when it joins. A new servo frame asks for the world to reach the end of that frame; it is
held (no reply, SITL waits) until every present vehicle has such a request, then the world
is stepped to the earliest requested time and the vehicles whose frame ends there are
answered. So the world never runs ahead of a binary's commands: each vehicle's PWM acts over
exactly its own frame interval, both vehicles' commands act together, and the binaries may
run at different frame rates. A vehicle is present from its first frame. Only a vehicle
that has been answered and owes its next frame can hold the others back; one that owes a
frame for ``absent_after_s`` of wall time (a crashed or paused binary) is dropped from the
barrier with its motors stopped, so it cannot freeze the other; when it speaks again it
joins afresh at the current world time. A frame_count that goes back, or a first frame
from a new address, is a restarted SITL: its clock starts again from 0.

Positions are NED metres from ``home_ned`` (default: the scenario origin; the launcher puts
a JSON binary's ``--home`` there). The world itself keeps its fixed physics step
(``SimWorld(physics_rate_hz=...)``); a world stepped in 10 ms steps under a 400 Hz binary
holds its state for four frames, so build the world at the binary's rate for the closest
coupling.
"""

from __future__ import annotations

import math
import selectors
import socket
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from coralguide.vehicles import ROV_FIRST
from sitl.ardupilot.json_physics import (
    DEFAULT_PHYSICS_PORT,
    JsonSensorState,
    ServoPacketError,
    decode_servo_packet,
    encode_sensor_json,
)
from sitl.physics.sensors import GRAVITY_M_S2
from sitl.world import SimWorld

DEFAULT_INSTANCES = {"auv": 0, "asv": 1}  # SITL -I of each binary, as the launcher starts them
DEFAULT_ABSENT_AFTER_S = 2.5
_TIME_EPS_S = 1e-9
_MAX_DATAGRAM = 2048

Triple = tuple[float, float, float]


def documented_json_port(instance: int) -> int:
    """The UDP port SITL instance ``instance`` sends servo packets to by default (9002 + 10 * I)."""
    if instance < 0:
        raise ValueError(f"instance must be >= 0, got {instance}")
    return DEFAULT_PHYSICS_PORT + 10 * instance


@dataclass(frozen=True)
class MotorMap:
    """How a servo packet drives one vehicle's motors.

    ``channels`` are 0-based servo indices (0 = SERVO1), one per motor, in the vehicle's
    motor order; output = (pwm - ``neutral_us``) / ``half_range_us``, clamped to -1..1. A
    PWM of 0 (an output SITL has not driven yet) counts as neutral.
    """

    channels: tuple[int, ...]
    neutral_us: float = 1500.0
    half_range_us: float = 400.0

    def outputs(self, pwm_us: Sequence[int]) -> tuple[float, ...]:
        """Motor outputs in -1..1 for one packet's PWM values (microseconds)."""
        out = []
        for channel in self.channels:
            pwm = pwm_us[channel]
            value = 0.0 if pwm == 0 else (pwm - self.neutral_us) / self.half_range_us
            out.append(max(-1.0, min(1.0, value)))
        return tuple(out)


# ArduSub, vectored BlueROV2: motors 1-6 on SERVO1-6, PWM = 1500 + 400 * thrust (AP_Motors6DOF).
SUB_MOTORS = MotorMap(channels=(0, 1, 2, 3, 4, 5), neutral_us=1500.0, half_range_us=400.0)
# ArduRover skid steering: SERVO1 ThrottleLeft (73), SERVO3 ThrottleRight (74), 1000..1500..2000.
BOAT_MOTORS = MotorMap(channels=(0, 2), neutral_us=1500.0, half_range_us=500.0)
DEFAULT_MOTOR_MAPS: dict[str, MotorMap] = {"auv": SUB_MOTORS, "asv": BOAT_MOTORS}


def sensor_state(vehicle: object, timestamp_s: float, *, home_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> JsonSensorState:
    """What SIM_JSON wants for ``vehicle`` (a ``SimAuv`` / ``SimAsv``) now, stamped ``timestamp_s``.

    Ground truth, not the noisy sensors: SITL adds its own sensor models and noise. The
    accelerometer reading is the specific force in body FRD, R_bn^T (a_ned - g_ned).
    """
    truth = vehicle.truth()  # type: ignore[attr-defined]
    roll, pitch, yaw = (float(a) for a in truth.attitude_rpy_rad)
    an, ae, ad = (float(a) for a in truth.accel_ned_m_s2)
    accel_body = _ned_to_frd(roll, pitch, yaw, (an, ae, ad - GRAVITY_M_S2))
    position = np.asarray(truth.position_ned, dtype=float) - np.asarray(home_ned, dtype=float)
    battery = getattr(vehicle, "battery", None)
    return JsonSensorState(
        timestamp_s=timestamp_s,
        gyro_frd_rad_s=_triple(truth.angular_rate_frd_rad_s),
        accel_body_m_s2=_triple(accel_body),
        position_ned_m=_triple(position),
        velocity_ned_m_s=_triple(truth.velocity_ned),
        attitude_rpy_rad=(roll, pitch, yaw),
        battery_voltage_v=None if battery is None else float(battery.voltage_v),
        battery_current_a=None if battery is None else float(battery.current_a),
    )


def _ned_to_frd(roll: float, pitch: float, yaw: float, v: Triple) -> Triple:
    """R_nb^T v for the ZYX (yaw, pitch, roll) Euler angles; written out because it runs for
    every frame of both binaries (scipy's Rotation costs ~30 us here)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    n, e, d = v
    x = cp * cy * n + cp * sy * e - sp * d
    y = (sr * sp * cy - cr * sy) * n + (sr * sp * sy + cr * cy) * e + sr * cp * d
    z = (cr * sp * cy + sr * sy) * n + (cr * sp * sy - sr * cy) * e + cr * cp * d
    return (x, y, z)


def _triple(values: Sequence[float]) -> Triple:
    a, b, c = values
    return (float(a), float(b), float(c))


@dataclass
class LinkCounters:
    """What one vehicle's link has seen."""

    frames: int = 0  # frames answered (each advanced this vehicle's clock by 1 / frame_rate)
    duplicates: int = 0  # resends of a frame already answered or still waiting
    resets: int = 0  # SITL restarts seen (frame_count back, or a new sender)
    rejected: int = 0  # datagrams that are not servo packets, or frame_rate 0
    joins: int = 0  # first frames and returns after an absence
    absences: int = 0  # times the link went silent for absent_after_s and left the barrier


@dataclass(frozen=True)
class LinkStatus:
    """One vehicle's link at an instant."""

    name: str
    port: int
    present: bool
    waiting: bool  # a frame is held until the other vehicle catches up
    clock_s: float  # the last timestamp sent to this binary
    frame_rate_hz: int | None
    last_frame_count: int | None
    counters: LinkCounters


@dataclass(frozen=True)
class BridgeStatus:
    """The bridge at an instant: continuous world time, and each link."""

    world_time_s: float
    links: dict[str, LinkStatus]


@dataclass
class _Pending:
    frame_count: int
    dt_s: float
    target_s: float  # world time at the end of this frame
    sender: tuple[str, int]
    frame_rate_hz: int


@dataclass
class _Link:
    name: str
    sock: socket.socket
    motors: MotorMap
    home_ned: Triple
    present: bool = False
    clock_s: float = 0.0
    offset_s: float = 0.0  # world time = clock_s + offset_s
    pending: _Pending | None = None
    sender: tuple[str, int] | None = None
    last_frame_count: int | None = None
    last_reply: bytes | None = None
    frame_rate_hz: int | None = None
    last_heard_s: float = 0.0
    counters: LinkCounters = field(default_factory=LinkCounters)


class JsonBridge:
    """UDP JSON-physics endpoints for ArduSub and ArduRover SITL over one ``SimWorld``.

    Args:
        world: the world to drive; its vehicles' motors are taken over (``set_motor_override``):
            bridged ones follow their binary, the others stay stopped.
        vehicles: which of "auv", "asv" get an endpoint.
        ports: UDP port per vehicle; None = ArduPilot's defaults for the launcher's instances
            (auv -I 0: 9002, asv -I 1: 9012); 0 = a free port (read it back with ``port``).
        host: the address to listen on.
        absent_after_s: wall seconds of silence after which a vehicle leaves the lockstep.
        motor_maps: PWM to motor outputs per vehicle (default ``SUB_MOTORS``, ``BOAT_MOTORS``).
        home_ned: per vehicle, the NED point (metres from the scenario origin) its binary's
            ``--home`` is at; positions are sent relative to it. Default: the origin.
        clock: wall clock for the absence rule (injectable for tests).

    Drive it with ``poll(timeout_s)`` from your own loop, or ``start()`` a thread; hold
    ``lock`` to read the world while the thread runs. ``close()`` stops and releases both.
    """

    def __init__(
        self,
        world: SimWorld,
        *,
        vehicles: Sequence[str] = ROV_FIRST,
        ports: Mapping[str, int] | None = None,
        host: str = "127.0.0.1",
        absent_after_s: float = DEFAULT_ABSENT_AFTER_S,
        motor_maps: Mapping[str, MotorMap] | None = None,
        home_ned: Mapping[str, Sequence[float]] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        unknown = set(vehicles) - set(ROV_FIRST)
        if unknown or not vehicles or len(set(vehicles)) != len(vehicles):
            raise ValueError(f"vehicles must be distinct names from {ROV_FIRST}, got {tuple(vehicles)}")
        if absent_after_s <= 0:
            raise ValueError(f"absent_after_s must be positive, got {absent_after_s}")
        self.world = world
        self.lock = threading.RLock()
        self.absent_after_s = float(absent_after_s)
        self.failure: BaseException | None = None  # what stopped the background thread, if anything
        self._clock = clock
        self._world_time_s = 0.0
        self._selector = selectors.DefaultSelector()
        self._links: dict[str, _Link] = {}
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._closed = False
        maps = {**DEFAULT_MOTOR_MAPS, **(motor_maps or {})}
        homes = home_ned or {}
        wanted = {name: documented_json_port(DEFAULT_INSTANCES[name]) for name in vehicles}
        if ports is not None:
            wanted = {name: int(ports.get(name, 0)) for name in vehicles}
        try:
            for name in vehicles:
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self._links[name] = _Link(name, sock, maps[name], _triple(homes.get(name, (0.0, 0.0, 0.0))))
                sock.bind((host, int(wanted[name])))
                sock.setblocking(False)
                self._selector.register(sock, selectors.EVENT_READ, self._links[name])
        except OSError as err:
            self._release()
            raise OSError(f"JSON bridge could not bind UDP {host}:{wanted[name]} for {name}: {err}") from err
        for name in ROV_FIRST:
            vehicle = world.vehicle(name)
            vehicle.set_motor_override((0.0,) * len(maps[name].channels))  # type: ignore[union-attr]

    # ------------------------------------------------------------------ public

    @property
    def ports(self) -> dict[str, int]:
        """The UDP port each bridged vehicle's binary must send to (``--sim-port-out``)."""
        return {name: int(link.sock.getsockname()[1]) for name, link in self._links.items()}

    def port(self, vehicle: str) -> int:
        """The UDP port for ``vehicle`` ("auv" or "asv")."""
        return self.ports[vehicle]

    @property
    def world_time_s(self) -> float:
        """World time the bridge has stepped to (continuous; ``world.time_s`` is whole steps)."""
        return self._world_time_s

    def status(self) -> BridgeStatus:
        """A consistent snapshot of the links and world time."""
        with self.lock:
            return BridgeStatus(self._world_time_s, {
                name: LinkStatus(
                    name=name, port=int(link.sock.getsockname()[1]) if not self._closed else 0,
                    present=link.present, waiting=link.pending is not None, clock_s=link.clock_s,
                    frame_rate_hz=link.frame_rate_hz, last_frame_count=link.last_frame_count,
                    counters=replace(link.counters),
                )
                for name, link in self._links.items()
            })

    def poll(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for datagrams, handle all that are ready, apply the
        absence rule; returns how many datagrams were handled."""
        if self._closed:
            return 0
        handled = 0
        for key, _ in self._selector.select(max(timeout_s, 0.0)):
            link: _Link = key.data
            while True:
                try:
                    data, sender = link.sock.recvfrom(_MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # e.g. ICMP port unreachable from a binary that went away
                    break
                with self.lock:
                    self._handle(link, data, sender)
                handled += 1
        with self.lock:
            self._check_absent()
        return handled

    def start(self) -> None:
        """Serve on a background thread until ``close()``."""
        if self._thread is not None:
            raise RuntimeError("JsonBridge already started")
        self._thread = threading.Thread(target=self._run, name="json-bridge", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the thread (bounded wait) and close the sockets. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        with self.lock:
            self._release()

    def __enter__(self) -> "JsonBridge":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.poll(0.05)
            except Exception as err:  # stop serving; SITL then waits and resends, visible in status
                self.failure = err
                return

    def _release(self) -> None:
        if self._closed:
            return
        self._closed = True
        for link in self._links.values():
            try:
                self._selector.unregister(link.sock)
            except (KeyError, ValueError):
                pass
            link.sock.close()
        self._selector.close()

    def _handle(self, link: _Link, data: bytes, sender: tuple[str, int]) -> None:
        try:
            packet = decode_servo_packet(data)
        except ServoPacketError:
            link.counters.rejected += 1
            return
        if packet.frame_rate_hz == 0:
            link.counters.rejected += 1
            return
        link.last_heard_s = self._clock()
        count = packet.frame_count
        last = link.last_frame_count
        if last is not None and (count < last or (sender != link.sender and count <= last)):
            self._restart(link)
            last = None
        if link.pending is not None and count == link.pending.frame_count:
            link.counters.duplicates += 1  # still held for the barrier: the reply comes when due
            link.pending.sender = sender
            link.sender = sender
            return
        if link.pending is None and last is not None and count == last and link.last_reply is not None:
            link.counters.duplicates += 1
            _send(link.sock, link.last_reply, sender)
            return
        link.sender = sender
        if not link.present:
            link.present = True
            link.offset_s = self._world_time_s - link.clock_s
            link.counters.joins += 1
        dt_s = 1.0 / packet.frame_rate_hz
        start_s = max(link.clock_s + link.offset_s, self._world_time_s)
        link.pending = _Pending(count, dt_s, start_s + dt_s, sender, packet.frame_rate_hz)
        self.world.vehicle(link.name).set_motor_override(link.motors.outputs(packet.pwm_us))  # type: ignore[union-attr]
        self._advance()

    def _restart(self, link: _Link) -> None:
        link.counters.resets += 1
        link.present = False
        link.pending = None
        link.clock_s = 0.0
        link.last_frame_count = None
        link.last_reply = None

    def _advance(self) -> None:
        present = [link for link in self._links.values() if link.present]
        if not present or any(link.pending is None for link in present):
            return
        target_s = min(link.pending.target_s for link in present)  # type: ignore[union-attr]
        if target_s > self._world_time_s:
            self.world.step(target_s - self._world_time_s)
            self._world_time_s = target_s
        for link in present:
            pending = link.pending
            assert pending is not None
            if pending.target_s <= self._world_time_s + _TIME_EPS_S:
                self._reply(link, pending)

    def _reply(self, link: _Link, pending: _Pending) -> None:
        link.clock_s += pending.dt_s
        link.offset_s = self._world_time_s - link.clock_s  # absorbs rounding: clocks never drift apart
        state = sensor_state(self.world.vehicle(link.name), link.clock_s, home_ned=link.home_ned)
        reply = encode_sensor_json(state)
        link.pending = None
        link.last_frame_count = pending.frame_count
        link.frame_rate_hz = pending.frame_rate_hz
        link.last_reply = reply
        link.counters.frames += 1
        link.last_heard_s = self._clock()  # silence is counted from the reply, not from a long wait
        _send(link.sock, reply, pending.sender)

    def _check_absent(self) -> None:
        now = self._clock()
        dropped = False
        for link in self._links.values():
            # Only a link that owes us a frame can hold the barrier; a waiting one never does.
            if link.present and link.pending is None and now - link.last_heard_s > self.absent_after_s:
                link.present = False
                link.counters.absences += 1
                self.world.vehicle(link.name).set_motor_override((0.0,) * len(link.motors.channels))  # type: ignore[union-attr]
                dropped = True
        if dropped:
            self._advance()


def _send(sock: socket.socket, data: bytes, address: tuple[str, int]) -> None:
    try:
        sock.sendto(data, address)
    except OSError:
        pass  # a binary that went away; the absence rule takes it out of the lockstep
