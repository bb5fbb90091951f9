"""A simulated Water Linked DVL A50: its TCP JSON API (json_v3.1 / json_v3.2) on a real socket.

The server is poll-driven: a simulator loop calls ``update(now_s, reading, attitude_rpy_rad)``
with SIM time, and everything happens inside that call (accepting clients, answering
commands, dead reckoning, sending reports). No threads, no wall clock: it keeps pace with a
simulator running at any speedup. Unix timestamps in the reports are ``epoch_offset_s +
now_s``.

Protocol facts (waterlinked/docs ``docs/dvl/dvl-json-protocol.md``, ``range-mode.md``,
``axes.md``, ``dead-reckoning.md``):

- newline-delimited JSON on TCP (the device listens on 16171; here port 0 picks a free one);
  reports go to every connected client, a command's response only to the client that sent it;
- velocity-and-transducer report ``type`` "velocity" ("velocity_water" in water-track mode) at
  2-15 Hz depending on altitude (range-mode table), dead-reckoning report ``type``
  "position_local" at about 5 Hz;
- velocities and dead reckoning are in the vehicle frame: the DVL body frame (x forward = LED
  side, y right, z down) rotated anti-clockwise about z by ``mounting_rotation_offset``
  (the clockwise angle from vehicle forward to DVL forward);
- without bottom lock the device reports ``velocity_valid`` false, velocities 0, altitude -1,
  a large fom, and each transducer with velocity 0, distance -1, ``beam_valid`` false (the
  deprecated ``wrx`` example in the protocol document, the ``wru`` rule "distance -1 and
  velocity 0" and a captured json_v2 report agree on this; ``invalid_velocity_m_s`` changes
  the velocity sentinel for clients that expect another value);
- ``reset_dead_reckoning`` zeroes position and angles about 50 ms after it is received.
"""

from __future__ import annotations

import json
import math
import re
import selectors
import socket
from dataclasses import asdict, dataclass, replace
from typing import Any, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from sitl.interface import DvlReading
from sitl.tcp import accept_pending

DEVICE_PORT = 16171  # the real device's TCP port
FORMATS = ("json_v3.1", "json_v3.2")

MIN_ALTITUDE_M = 0.05
MAX_ALTITUDE_M = 50.0  # A50 bottom-track range upper bound
# A50/A125 range modes: (lower altitude m, upper altitude m, report rate Hz), range-mode.md.
# Where the table gives a span of rates (5-6, 7-8, 2-4 Hz) the middle is used.
RANGE_MODES: tuple[tuple[float, float, float], ...] = (
    (0.05, 0.6, 15.0),
    (0.3, 3.0, 10.0),
    (1.5, 14.0, 5.5),
    (7.7, 36.0, 7.5),
    (15.0, MAX_ALTITUDE_M, 3.0),
)
SEARCHING_RATE_HZ = 2.5  # reports while searching for bottom lock (lowest documented band)
WATER_TRACK_RATE_HZ = 2.0  # water-tracking.md
DEAD_RECKONING_RATE_HZ = 5.0
RESET_DELAY_S = 0.05
TRIGGER_QUEUE_MAX = 15

INVALID_ALTITUDE_M = -1.0
INVALID_DISTANCE_M = -1.0
INVALID_FOM_M_S = 2.7  # the device reports fom ~2.7 m/s without lock
INVALID_RSSI_DBM = -120.0
NOISE_DENSITY_DBM = -95.0
LOST_LOCK_STD_GROWTH_M_S = 0.5  # dead-reckoning std growth while velocity is unavailable

# Beam geometry used for the transducer entries: four beams tilted 22.5 deg from the DVL z
# axis, at azimuths 45, 135, 225, 315 deg from x (a Janus "X"). The exact A50 azimuths are
# not in the stored docs; clients should not rely on which id points where.
BEAM_TILT_RAD = math.radians(22.5)
BEAM_AZIMUTHS_RAD = tuple(math.radians(a) for a in (45.0, 135.0, 225.0, 315.0))

_MAX_LINE_BYTES = 65536
_MAX_OUTBOUND_BYTES = 1 << 20  # a client this far behind is dropped
_RANGE_FIXED = re.compile(r"^=([0-4])$")
_RANGE_SPAN = re.compile(r"^([0-4])<=([0-4])$")


@dataclass(frozen=True)
class DvlConfig:
    """The device configuration, as ``get_config`` returns it (units as in the protocol)."""

    speed_of_sound: float = 1475.0  # m/s, 1000-2000
    mounting_rotation_offset: float = 0.0  # degrees, 0-360, clockwise from vehicle forward to DVL forward
    acoustic_enabled: bool = True
    dark_mode_enabled: bool = False
    range_mode: str = "auto"  # "auto", "=a", "a<=b" (a, b in 0..4), "wt" (json_v3.2 only)
    periodic_cycling_enabled: bool = True


def velocity_report_rate_hz(altitude_m: float | None, range_mode: str = "auto") -> float:
    """Velocity-report rate for a given altitude: the rate of the range mode in use,
    ``SEARCHING_RATE_HZ`` when no allowed mode covers the altitude (no bottom lock)."""
    if range_mode == "wt":
        return WATER_TRACK_RATE_HZ
    mode = _lock_mode(altitude_m, range_mode)
    return SEARCHING_RATE_HZ if mode is None else RANGE_MODES[mode][2]


def _allowed_modes(range_mode: str) -> range:
    fixed = _RANGE_FIXED.match(range_mode)
    if fixed:
        a = int(fixed.group(1))
        return range(a, a + 1)
    span = _RANGE_SPAN.match(range_mode)
    if span:
        return range(int(span.group(1)), int(span.group(2)) + 1)
    return range(len(RANGE_MODES))


def _lock_mode(altitude_m: float | None, range_mode: str) -> int | None:
    if altitude_m is None or not math.isfinite(altitude_m):
        return None
    for index in _allowed_modes(range_mode):
        lower, upper, _ = RANGE_MODES[index]
        if lower <= altitude_m <= upper:
            return index
    return None


def _yaw_rotation(angle_deg: float) -> Rotation:
    return Rotation.from_euler("z", angle_deg, degrees=True)


class _Client:
    def __init__(self, sock: socket.socket, address: tuple[str, int]) -> None:
        self.sock = sock
        self.address = address
        self.inbuf = bytearray()
        self.outbuf = bytearray()


class DvlA50Server:
    """Water Linked DVL A50 TCP JSON API over a real TCP socket, driven by sim time.

    ``update(now_s, reading, attitude_rpy_rad)`` is the only clock: call it every simulator
    step with the sim time in seconds, the DVL reading (velocity in the DVL body frame FRD,
    altitude along the DVL z axis, bottom lock) or None when the vehicle has no reading, and
    the vehicle attitude (roll, pitch, yaw in radians, NED). ``epoch_offset_s`` is added to
    sim time for the Unix timestamps of the reports. ``water_speed_of_sound_m_s`` is the true
    speed of sound: a configured ``speed_of_sound`` that differs scales measured velocities
    and distances by configured/true, as on the real device.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        epoch_offset_s: float,
        protocol_format: str = "json_v3.1",
        config: DvlConfig | None = None,
        water_speed_of_sound_m_s: float = 1475.0,
        invalid_velocity_m_s: float = 0.0,
        max_clients: int = 8,
    ) -> None:
        if protocol_format not in FORMATS:
            raise ValueError(f"protocol_format must be one of {FORMATS}, got {protocol_format!r}")
        self._format = protocol_format
        self._epoch_offset_s = float(epoch_offset_s)
        self._config = config or DvlConfig()
        error = _validate_config(asdict(self._config), protocol_format)
        if error:
            raise ValueError(f"invalid DVL config: {error}")
        self._water_sound_m_s = float(water_speed_of_sound_m_s)
        self._invalid_velocity_m_s = float(invalid_velocity_m_s)
        self._max_clients = max_clients
        self._selector = selectors.DefaultSelector()
        self._listener = socket.create_server((host, port), backlog=max_clients)
        self._listener.setblocking(False)
        self._selector.register(self._listener, selectors.EVENT_READ, None)
        self._clients: dict[socket.socket, _Client] = {}
        self._closed = False
        # sim-time state
        self._last_now_s: float | None = None
        self._next_velocity_s: float | None = None
        self._last_velocity_report_s: float | None = None
        self._next_dr_s: float | None = None
        self._trigger_queue = 0
        self._reset_due_s: float | None = None
        # dead reckoning, in the vehicle frame at the start of the run (x forward, z down)
        self._dr_position_m = np.zeros(3)
        self._dr_std_m = 0.0
        self._dr_reference: Rotation | None = None
        self._dr_lock_ok = True
        self._reports_sent = {"velocity": 0, "position_local": 0}

    # ------------------------------------------------------------------ public API

    @property
    def port(self) -> int:
        """The TCP port the server listens on (127.0.0.1 unless another host was given)."""
        return int(self._listener.getsockname()[1])

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._listener.getsockname()[:2]
        return str(host), int(port)

    @property
    def config(self) -> DvlConfig:
        return self._config

    @property
    def client_count(self) -> int:
        return len(self._clients)

    @property
    def dead_reckoning_position_m(self) -> tuple[float, float, float]:
        """Current dead-reckoned position (x, y, z metres in the dead-reckoning frame)."""
        x, y, z = self._dr_position_m
        return float(x), float(y), float(z)

    def update(self, now_s: float, reading: DvlReading | None, attitude_rpy_rad: Sequence[float]) -> None:
        """Advance to sim time ``now_s``: serve clients, dead-reckon, send the reports due."""
        if self._closed:
            raise RuntimeError("DvlA50Server is closed")
        attitude = Rotation.from_euler("ZYX", [attitude_rpy_rad[2], attitude_rpy_rad[1], attitude_rpy_rad[0]])
        if self._dr_reference is None:
            self._dr_reference = attitude
        self._service_io(now_s)
        measurement = self._measure(reading, pinging=self._config.acoustic_enabled)
        self._integrate(now_s, measurement, attitude)
        if self._reset_due_s is not None and now_s >= self._reset_due_s:
            self._reset_dead_reckoning(attitude)
        self._maybe_send_velocity(now_s, measurement, reading)
        self._maybe_send_dead_reckoning(now_s, attitude)
        self._flush_all()
        self._last_now_s = now_s

    def close(self) -> None:
        """Close every client and the listening socket. Idempotent."""
        if self._closed:
            return
        self._closed = True
        for client in list(self._clients.values()):
            self._drop(client)
        self._selector.unregister(self._listener)
        self._listener.close()
        self._selector.close()

    def __enter__(self) -> "DvlA50Server":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ measurement model

    def _measure(self, reading: DvlReading | None, *, pinging: bool) -> "_Measurement | None":
        """What the DVL measures now, in its own units and vehicle frame; None without lock
        or when it is not pinging."""
        cfg = self._config
        if reading is None or not pinging or not reading.valid:
            return None
        scale = cfg.speed_of_sound / self._water_sound_m_s
        velocity_body = np.asarray(reading.velocity_frd, dtype=float) * scale
        if not np.all(np.isfinite(velocity_body)):
            return None
        altitude_m = float(reading.altitude_m) * scale
        if cfg.range_mode == "wt":
            mode_ok = True
        else:
            mode_ok = _lock_mode(altitude_m, cfg.range_mode) is not None
        if not mode_ok:
            return None
        velocity_vehicle = _yaw_rotation(cfg.mounting_rotation_offset).apply(velocity_body)
        fom = max(float(reading.fom_m_s), 1e-6) if math.isfinite(reading.fom_m_s) else INVALID_FOM_M_S
        return _Measurement(velocity_body, velocity_vehicle, altitude_m, fom)

    def _integrate(self, now_s: float, m: "_Measurement | None", attitude: Rotation) -> None:
        if self._last_now_s is None:
            return
        dt = now_s - self._last_now_s
        if dt <= 0.0:
            return
        if m is None:
            self._dr_std_m += LOST_LOCK_STD_GROWTH_M_S * dt
            self._dr_lock_ok = False
            return
        assert self._dr_reference is not None
        relative = self._dr_reference.inv() * attitude
        self._dr_position_m = self._dr_position_m + relative.apply(m.velocity_vehicle) * dt
        self._dr_std_m += m.fom_m_s * dt
        self._dr_lock_ok = True

    def _reset_dead_reckoning(self, attitude: Rotation) -> None:
        self._dr_position_m = np.zeros(3)
        self._dr_std_m = 0.0
        self._dr_reference = attitude
        self._reset_due_s = None

    # ------------------------------------------------------------------ reports

    def _maybe_send_velocity(self, now_s: float, m: "_Measurement | None", reading: DvlReading | None) -> None:
        cfg = self._config
        if not cfg.acoustic_enabled:
            if self._trigger_queue == 0:
                return
            # externally triggered ping: measure as if acoustics were on, one ping per step
            self._trigger_queue -= 1
            m = self._measure(reading, pinging=True)
            self._send_velocity(now_s, m)
            return
        rate_hz = velocity_report_rate_hz(None if m is None else m.altitude_m, cfg.range_mode)
        period = 1.0 / rate_hz
        if self._next_velocity_s is None:
            self._next_velocity_s = now_s
        if now_s + 1e-9 < self._next_velocity_s:
            return
        self._send_velocity(now_s, m)
        # keep the average rate when stepped finely, never burst when stepped coarsely
        self._next_velocity_s = max(self._next_velocity_s + period, now_s + 0.5 * period)

    def _send_velocity(self, now_s: float, m: "_Measurement | None") -> None:
        cfg = self._config
        water = cfg.range_mode == "wt"
        if self._last_velocity_report_s is None:  # the device was pinging before anyone listened
            since_ms = 1000.0 / velocity_report_rate_hz(None if m is None else m.altitude_m, cfg.range_mode)
        else:
            since_ms = (now_s - self._last_velocity_report_s) * 1000.0
        self._last_velocity_report_s = now_s
        transmission_s = self._epoch_offset_s + now_s
        if m is None:
            vx = vy = vz = self._invalid_velocity_m_s
            fom = INVALID_FOM_M_S
            altitude = INVALID_ALTITUDE_M
            covariance = np.diag([fom**2, fom**2, fom**2])
            transducers = [
                {"id": i, "velocity": 0.0, "distance": INVALID_DISTANCE_M, "rssi": INVALID_RSSI_DBM,
                 "nsd": NOISE_DENSITY_DBM, "beam_valid": False}
                for i in range(4)
            ]
            validity_s = transmission_s - 0.01
            valid = False
        else:
            vx, vy, vz = (float(v) for v in m.velocity_vehicle)
            fom = m.fom_m_s
            # fom is the square root of the largest eigenvalue of the covariance, as in the
            # protocol document's example report
            covariance = np.diag([fom**2, fom**2, (0.5 * fom) ** 2])
            altitude = INVALID_ALTITUDE_M if water else m.altitude_m
            transducers = []
            slant_m = m.altitude_m / math.cos(BEAM_TILT_RAD)
            for i, azimuth in enumerate(BEAM_AZIMUTHS_RAD):
                beam = np.array([
                    math.sin(BEAM_TILT_RAD) * math.cos(azimuth),
                    math.sin(BEAM_TILT_RAD) * math.sin(azimuth),
                    math.cos(BEAM_TILT_RAD),
                ])
                transducers.append({
                    "id": i,
                    "velocity": float(beam @ m.velocity_body),
                    "distance": INVALID_DISTANCE_M if water else slant_m,
                    "rssi": _rssi_dbm(slant_m),
                    "nsd": NOISE_DENSITY_DBM,
                    "beam_valid": True,
                })
            # centre of ping: the two-way acoustic travel time before transmission, plus processing
            validity_s = transmission_s - 2.0 * slant_m / cfg.speed_of_sound - 0.005
            valid = True
        report: dict[str, Any] = {
            "time": since_ms,
            "vx": vx,
            "vy": vy,
            "vz": vz,
            "fom": fom,
            "covariance": covariance.tolist(),
            "altitude": altitude,
            "transducers": transducers,
            "velocity_valid": valid,
            "status": 0,
        }
        if self._format == "json_v3.2":
            report["tracking_mode"] = "water" if water else "bottom"
        report["format"] = self._format
        report["type"] = "velocity_water" if water else "velocity"
        report["time_of_validity"] = int(round(validity_s * 1e6))
        report["time_of_transmission"] = int(round(transmission_s * 1e6))
        self._broadcast(report)
        self._reports_sent["velocity"] += 1

    def _maybe_send_dead_reckoning(self, now_s: float, attitude: Rotation) -> None:
        if self._next_dr_s is None:
            self._next_dr_s = now_s
        if now_s + 1e-9 < self._next_dr_s:
            return
        period = 1.0 / DEAD_RECKONING_RATE_HZ
        self._next_dr_s = max(self._next_dr_s + period, now_s + 0.5 * period)
        assert self._dr_reference is not None
        yaw, pitch, roll = (self._dr_reference.inv() * attitude).as_euler("ZYX", degrees=True)
        x, y, z = (float(v) for v in self._dr_position_m)
        report = {
            "ts": self._epoch_offset_s + now_s,
            "x": x,
            "y": y,
            "z": z,
            "std": self._dr_std_m,
            "roll": float(roll),
            "pitch": float(pitch),
            "yaw": float(yaw),
            "type": "position_local",
            "status": 0 if self._dr_lock_ok else 1,
            "format": self._format,
        }
        self._broadcast(report)
        self._reports_sent["position_local"] += 1

    # ------------------------------------------------------------------ commands

    def _handle_line(self, client: _Client, line: bytes, now_s: float) -> None:
        try:
            message = json.loads(line.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            self._respond(client, "", False, f"malformed request: not JSON ({err})")
            return
        if not isinstance(message, dict) or not isinstance(message.get("command"), str):
            self._respond(client, "", False, 'malformed request: expected {"command": "<name>", ...}')
            return
        command = message["command"]
        if command == "reset_dead_reckoning":
            self._reset_due_s = now_s + RESET_DELAY_S
            self._respond(client, command, True)
        elif command == "calibrate_gyro":
            self._respond(client, command, True)
        elif command == "trigger_ping":
            if self._config.acoustic_enabled:
                self._respond(client, command, False, "trigger_ping needs acoustic_enabled set to false")
            elif self._trigger_queue >= TRIGGER_QUEUE_MAX:
                self._respond(client, command, False, f"trigger queue full ({TRIGGER_QUEUE_MAX} pings)")
            else:
                self._trigger_queue += 1
                self._respond(client, command, True)
        elif command == "get_config":
            self._respond(client, command, True, result=_config_result(self._config))
        elif command == "set_config":
            parameters = message.get("parameters")
            if not isinstance(parameters, dict):
                self._respond(client, command, False, 'set_config needs "parameters": {name: value, ...}')
                return
            error = _validate_config(parameters, self._format)
            if error:
                self._respond(client, command, False, error)
                return
            values = {k: (float(v) if k in ("speed_of_sound", "mounting_rotation_offset") else v)
                      for k, v in parameters.items()}
            self._config = replace(self._config, **values)
            self._respond(client, command, True)
        else:
            self._respond(client, command, False, f"unknown command {command!r}")

    def _respond(self, client: _Client, command: str, success: bool, error_message: str = "",
                 result: Any = None) -> None:
        response = {
            "response_to": command,
            "success": success,
            "error_message": "" if success else (error_message or "failed"),
            "result": result,
            "format": self._format,
            "type": "response",
        }
        self._queue(client, response)

    # ------------------------------------------------------------------ sockets

    def _service_io(self, now_s: float) -> None:
        for key, _ in self._selector.select(timeout=0):
            if key.data is None:
                self._accept()
            else:
                self._read(key.data, now_s)

    def _accept(self) -> None:
        for sock, address in accept_pending(self._listener, self._max_clients - len(self._clients)):
            client = _Client(sock, address)
            self._clients[sock] = client
            self._selector.register(sock, selectors.EVENT_READ, client)

    def _read(self, client: _Client, now_s: float) -> None:
        try:
            data = client.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(client)
            return
        if not data:
            self._drop(client)
            return
        client.inbuf.extend(data)
        while True:
            newline = client.inbuf.find(b"\n")
            if newline < 0:
                break
            line = bytes(client.inbuf[:newline]).strip()
            del client.inbuf[: newline + 1]
            if line:
                self._handle_line(client, line, now_s)
        if len(client.inbuf) > _MAX_LINE_BYTES:
            client.inbuf.clear()
            self._respond(client, "", False, f"malformed request: line longer than {_MAX_LINE_BYTES} bytes")

    def _broadcast(self, message: dict[str, Any]) -> None:
        data = _encode(message)
        for client in list(self._clients.values()):
            self._queue_bytes(client, data)

    def _queue(self, client: _Client, message: dict[str, Any]) -> None:
        self._queue_bytes(client, _encode(message))

    def _queue_bytes(self, client: _Client, data: bytes) -> None:
        if client.sock not in self._clients:
            return
        client.outbuf.extend(data)
        if len(client.outbuf) > _MAX_OUTBOUND_BYTES:
            self._drop(client)

    def _flush_all(self) -> None:
        for client in list(self._clients.values()):
            if not client.outbuf:
                continue
            try:
                sent = client.sock.send(client.outbuf)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self._drop(client)
                continue
            del client.outbuf[:sent]

    def _drop(self, client: _Client) -> None:
        if self._clients.pop(client.sock, None) is None:
            return
        try:
            self._selector.unregister(client.sock)
        except (KeyError, ValueError):
            pass
        client.sock.close()


@dataclass(frozen=True)
class _Measurement:
    velocity_body: np.ndarray  # DVL body frame FRD, m/s
    velocity_vehicle: np.ndarray  # vehicle frame, m/s
    altitude_m: float
    fom_m_s: float


def _rssi_dbm(slant_m: float) -> float:
    return -30.0 - 40.0 * math.log10(max(slant_m, 0.05) / 0.5)


def _encode(message: dict[str, Any]) -> bytes:
    return (json.dumps(message, allow_nan=False) + "\n").encode("utf-8")


def _config_result(cfg: DvlConfig) -> dict[str, Any]:
    return {
        "speed_of_sound": float(cfg.speed_of_sound),
        "acoustic_enabled": cfg.acoustic_enabled,
        "dark_mode_enabled": cfg.dark_mode_enabled,
        "mounting_rotation_offset": float(cfg.mounting_rotation_offset),
        "range_mode": cfg.range_mode,
        "periodic_cycling_enabled": cfg.periodic_cycling_enabled,
    }


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _validate_config(parameters: dict[str, Any], protocol_format: str) -> str:
    """Empty string when every parameter is known and in range, else what is wrong."""
    known = {f for f in DvlConfig.__dataclass_fields__}
    for name, value in parameters.items():
        if name not in known:
            return f"unknown parameter {name!r}; known: {', '.join(sorted(known))}"
        if name == "speed_of_sound":
            if not _is_number(value) or not 1000.0 <= value <= 2000.0:
                return f"speed_of_sound must be a number from 1000 to 2000 m/s, got {value!r}"
        elif name == "mounting_rotation_offset":
            if not _is_number(value) or not 0.0 <= value <= 360.0:
                return f"mounting_rotation_offset must be a number from 0 to 360 degrees, got {value!r}"
        elif name == "range_mode":
            if not isinstance(value, str):
                return f"range_mode must be a string, got {value!r}"
            span = _RANGE_SPAN.match(value)
            if value == "wt":
                if protocol_format != "json_v3.2":
                    return "range_mode 'wt' (water tracking) needs json_v3.2 (software 2.7.1)"
            elif not (value == "auto" or _RANGE_FIXED.match(value) or (span and span.group(1) <= span.group(2))):
                return f"range_mode must be 'auto', '=a', 'a<=b' (a <= b in 0..4) or 'wt', got {value!r}"
        elif not isinstance(value, bool):
            return f"{name} must be true or false, got {value!r}"
    return ""
