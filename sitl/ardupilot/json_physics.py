"""ArduPilot's JSON external-physics SITL interface: the packet codec (servo packets in,
sensor JSON out, over UDP). ``sitl.ardupilot.bridge`` serves it for both vehicles.

Run a binary with ``--model JSON:127.0.0.1 --sim-port-out <port>`` and it sends a servo
packet to that UDP port every physics frame, then blocks until a sensor reply arrives
(lockstep). The physics side listens and replies to whatever address the packet came from
(ArduPilot ``libraries/SITL/SIM_JSON.cpp``, ``libraries/SITL/examples/JSON/readme.md``).

Servo packet, little-endian and packed: uint16 magic, uint16 frame_rate (Hz), uint32
frame_count, uint16 pwm[16] (magic 18458, 40 bytes) or pwm[32] (magic 29569, 72 bytes, with
SERVO_32_ENABLE=1). frame_count grows by one per answered frame, starts again from 0 when
SITL restarts, and is resent unchanged when a reply is late (about every second).

Sensor reply: one JSON object preceded and terminated by "\\n". SITL does not parse JSON: it
looks each key up by substring (``strstr``) and reads vectors with ``sscanf("[%f, %f, %f]")``
in older builds, so the reply here is compact (no space after ':'), every emitted key name is
found first where it belongs ("velocity" is written before "velocity_wind", "rc_1" before
"rc_10"), booleans are written as 1/0 (older builds read them with ``strtoull``) and
non-finite numbers are refused.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from typing import Any, Sequence

SERVO_MAGIC_16 = 18458
SERVO_MAGIC_32 = 29569
DEFAULT_PHYSICS_PORT = 9002  # what SITL sends to without --sim-port-out (+10 per instance)

_HEADER = struct.Struct("<HHI")
_PACKETS = {
    SERVO_MAGIC_16: struct.Struct("<HHI16H"),  # 40 bytes
    SERVO_MAGIC_32: struct.Struct("<HHI32H"),  # 72 bytes
}
_MAX_RC_CHANNELS = 12
_MAX_RANGEFINDERS = 6


class ServoPacketError(ValueError):
    """A datagram that is not a JSON-SITL servo packet (size or magic)."""


@dataclass(frozen=True)
class ServoPacket:
    """One servo frame from SITL: outputs in microseconds, ``pwm_us[0]`` is SERVO1."""

    frame_rate_hz: int
    frame_count: int
    pwm_us: tuple[int, ...]  # 16 or 32 values


def decode_servo_packet(data: bytes) -> ServoPacket:
    """Decode a servo packet; ``ServoPacketError`` if its size and magic do not agree."""
    if len(data) < _HEADER.size:
        raise ServoPacketError(f"servo packet too short: {len(data)} bytes")
    (magic,) = struct.unpack_from("<H", data)
    layout = _PACKETS.get(magic)
    if layout is None:
        raise ServoPacketError(f"bad servo packet magic {magic} (expected {SERVO_MAGIC_16} or {SERVO_MAGIC_32})")
    if len(data) != layout.size:
        raise ServoPacketError(f"servo packet with magic {magic} must be {layout.size} bytes, got {len(data)}")
    _, frame_rate, frame_count, *pwm = layout.unpack(data)
    return ServoPacket(frame_rate_hz=frame_rate, frame_count=frame_count, pwm_us=tuple(pwm))


def encode_servo_packet(packet: ServoPacket) -> bytes:
    """The bytes SITL would send for ``packet`` (16 outputs -> magic 18458, 32 -> 29569)."""
    magic = {16: SERVO_MAGIC_16, 32: SERVO_MAGIC_32}.get(len(packet.pwm_us))
    if magic is None:
        raise ServoPacketError(f"a servo packet carries 16 or 32 outputs, got {len(packet.pwm_us)}")
    return _PACKETS[magic].pack(magic, packet.frame_rate_hz, packet.frame_count, *packet.pwm_us)


Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class JsonSensorState:
    """One physics frame as SITL wants it.

    Frames: body FRD (x forward, y right, z down) for the IMU; NED metres from the SITL home
    (the ``--home`` location) for position; NED m/s for velocities; roll, pitch, yaw radians
    (yaw 0 = north, clockwise positive). ``quaternion_wxyz`` is ArduPilot's q1..q4 (w first,
    body to NED) and wins over ``attitude_rpy_rad`` when both are given. ``accel_body_m_s2`` is
    the specific force an accelerometer reads (about (0, 0, -9.81) at rest, level).
    ``timestamp_s`` is absolute physics time; going backwards tells SITL physics was reset.
    """

    timestamp_s: float
    gyro_frd_rad_s: Vector3
    accel_body_m_s2: Vector3
    position_ned_m: Vector3
    velocity_ned_m_s: Vector3
    attitude_rpy_rad: Vector3 | None = None
    quaternion_wxyz: tuple[float, float, float, float] | None = None
    rangefinders_m: tuple[float, ...] = ()  # rng_1..rng_6
    velocity_wind_ned_m_s: Vector3 | None = None
    # apparent wind (direction rad clockwise from the bow, 0 = head to wind; speed m/s), always
    # both: SITL looks "speed" up after "windvane" and would otherwise find it in "airspeed"
    windvane_apparent: tuple[float, float] | None = None
    airspeed_m_s: float | None = None
    rc_pwm_us: tuple[float, ...] = ()  # rc_1..rc_12
    battery_voltage_v: float | None = None
    battery_current_a: float | None = None
    no_time_sync: bool | None = None


def encode_sensor_json(state: JsonSensorState) -> bytes:
    """The datagram for ``state``: ``b"\\n{...}\\n"``, readable by SITL's substring parser."""
    if state.attitude_rpy_rad is None and state.quaternion_wxyz is None:
        raise ValueError("a sensor frame needs attitude_rpy_rad or quaternion_wxyz")
    if len(state.rangefinders_m) > _MAX_RANGEFINDERS:
        raise ValueError(f"at most {_MAX_RANGEFINDERS} rangefinders, got {len(state.rangefinders_m)}")
    if len(state.rc_pwm_us) > _MAX_RC_CHANNELS:
        raise ValueError(f"at most {_MAX_RC_CHANNELS} RC channels, got {len(state.rc_pwm_us)}")
    # Order matters to SITL's key search: a key must not appear inside an earlier key.
    out: dict[str, Any] = {
        "timestamp": _number(state.timestamp_s, "timestamp_s"),
        "imu": {
            "gyro": _vector(state.gyro_frd_rad_s, 3, "gyro_frd_rad_s"),
            "accel_body": _vector(state.accel_body_m_s2, 3, "accel_body_m_s2"),
        },
        "position": _vector(state.position_ned_m, 3, "position_ned_m"),
    }
    if state.attitude_rpy_rad is not None:
        out["attitude"] = _vector(state.attitude_rpy_rad, 3, "attitude_rpy_rad")
    if state.quaternion_wxyz is not None:
        out["quaternion"] = _vector(state.quaternion_wxyz, 4, "quaternion_wxyz")
    out["velocity"] = _vector(state.velocity_ned_m_s, 3, "velocity_ned_m_s")
    if state.velocity_wind_ned_m_s is not None:
        out["velocity_wind"] = _vector(state.velocity_wind_ned_m_s, 3, "velocity_wind_ned_m_s")
    for i, distance in enumerate(state.rangefinders_m, start=1):
        out[f"rng_{i}"] = _number(distance, f"rangefinders_m[{i - 1}]")
    if state.windvane_apparent is not None:
        direction, speed = _vector(state.windvane_apparent, 2, "windvane_apparent")
        out["windvane"] = {"direction": direction, "speed": speed}
    if state.airspeed_m_s is not None:
        out["airspeed"] = _number(state.airspeed_m_s, "airspeed_m_s")
    if state.rc_pwm_us:
        out["rc"] = {f"rc_{i}": _number(v, f"rc_pwm_us[{i - 1}]") for i, v in enumerate(state.rc_pwm_us, start=1)}
    battery = {}
    if state.battery_voltage_v is not None:
        battery["voltage"] = _number(state.battery_voltage_v, "battery_voltage_v")
    if state.battery_current_a is not None:
        battery["current"] = _number(state.battery_current_a, "battery_current_a")
    if battery:
        out["battery"] = battery
    if state.no_time_sync is not None:
        out["no_time_sync"] = 1 if state.no_time_sync else 0
    return b"\n" + json.dumps(out, separators=(",", ":"), allow_nan=False).encode("ascii") + b"\n"


def decode_sensor_json(data: bytes) -> JsonSensorState:
    """Parse a sensor reply (strict JSON); the inverse of ``encode_sensor_json``."""
    obj = json.loads(data.decode("ascii").strip())
    rng = []
    while f"rng_{len(rng) + 1}" in obj:
        rng.append(float(obj[f"rng_{len(rng) + 1}"]))
    rc_table = obj.get("rc", {})
    rc = []
    while f"rc_{len(rc) + 1}" in rc_table:
        rc.append(float(rc_table[f"rc_{len(rc) + 1}"]))
    windvane = obj.get("windvane")
    battery = obj.get("battery", {})
    return JsonSensorState(
        timestamp_s=float(obj["timestamp"]),
        gyro_frd_rad_s=_tuple(obj["imu"]["gyro"]),
        accel_body_m_s2=_tuple(obj["imu"]["accel_body"]),
        position_ned_m=_tuple(obj["position"]),
        velocity_ned_m_s=_tuple(obj["velocity"]),
        attitude_rpy_rad=_tuple(obj["attitude"]) if "attitude" in obj else None,
        quaternion_wxyz=_tuple(obj["quaternion"]) if "quaternion" in obj else None,  # type: ignore[arg-type]
        rangefinders_m=tuple(rng),
        velocity_wind_ned_m_s=_tuple(obj["velocity_wind"]) if "velocity_wind" in obj else None,
        windvane_apparent=None if windvane is None else (float(windvane["direction"]), float(windvane["speed"])),
        airspeed_m_s=_optional(obj.get("airspeed")),
        rc_pwm_us=tuple(rc),
        battery_voltage_v=_optional(battery.get("voltage")),
        battery_current_a=_optional(battery.get("current")),
        no_time_sync=None if "no_time_sync" not in obj else bool(obj["no_time_sync"]),
    )


def _number(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _vector(values: Sequence[float], size: int, name: str) -> list[float]:
    if len(values) != size:
        raise ValueError(f"{name} must have {size} values, got {len(values)}")
    return [_number(v, name) for v in values]


def _tuple(values: Sequence[float]) -> Any:
    return tuple(float(v) for v in values)


def _optional(value: Any) -> float | None:
    return None if value is None else float(value)
