"""ArduPilot JSON SITL interface: packet layout, sensor JSON as SITL reads it, UDP loopback."""

from __future__ import annotations

import dataclasses
import json
import re
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.ardupilot.json_physics import (
    SERVO_MAGIC_16,
    SERVO_MAGIC_32,
    JsonSensorState,
    ServoPacket,
    ServoPacketError,
    decode_sensor_json,
    decode_servo_packet,
    encode_sensor_json,
    encode_servo_packet,
)

# ----------------------------------------------------------------------------- servo packets


def test_16_channel_packet_matches_the_documented_layout() -> None:
    # uint16 magic 18458, uint16 frame_rate, uint32 frame_count, uint16 pwm[16], little-endian
    data = bytes.fromhex("1a48" "9001" "07000000") + b"".join(struct.pack("<H", 1000 + i) for i in range(16))
    assert len(data) == 40
    packet = decode_servo_packet(data)
    assert packet == ServoPacket(frame_rate_hz=400, frame_count=7, pwm_us=tuple(range(1000, 1016)))
    assert encode_servo_packet(packet) == data


def test_32_channel_packet_matches_the_documented_layout() -> None:
    data = struct.pack("<HHI32H", 29569, 50, 123456, *([1500] * 31 + [2000]))
    assert len(data) == 72 and data[:2] == bytes.fromhex("8173")
    packet = decode_servo_packet(data)
    assert packet.frame_rate_hz == 50 and packet.frame_count == 123456
    assert len(packet.pwm_us) == 32 and packet.pwm_us[-1] == 2000


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"\x1a",
        struct.pack("<HHI16H", SERVO_MAGIC_16, 400, 1, *[1500] * 16)[:-1],  # 39 bytes
        struct.pack("<HHI16H", SERVO_MAGIC_16, 400, 1, *[1500] * 16) + b"\x00",  # 41 bytes
        struct.pack("<HHI16H", SERVO_MAGIC_32, 400, 1, *[1500] * 16),  # 32-channel magic, 40 bytes
        struct.pack("<HHI32H", SERVO_MAGIC_16, 400, 1, *[1500] * 32),  # 16-channel magic, 72 bytes
        struct.pack("<HHI16H", 12345, 400, 1, *[1500] * 16),  # unknown magic
        struct.pack(">HHI16H", SERVO_MAGIC_16, 400, 1, *[1500] * 16),  # big-endian
    ],
)
def test_wrong_sizes_and_magics_are_rejected(data: bytes) -> None:
    with pytest.raises(ServoPacketError):
        decode_servo_packet(data)


def test_encoding_refuses_other_channel_counts() -> None:
    with pytest.raises(ServoPacketError):
        encode_servo_packet(ServoPacket(400, 0, (1500,) * 8))


@given(
    channels=st.sampled_from([16, 32]),
    frame_rate=st.integers(0, 0xFFFF),
    frame_count=st.integers(0, 0xFFFFFFFF),
    data=st.data(),
)
def test_servo_packets_round_trip(channels: int, frame_rate: int, frame_count: int, data: st.DataObject) -> None:
    pwm = tuple(data.draw(st.lists(st.integers(0, 0xFFFF), min_size=channels, max_size=channels)))
    raw = encode_servo_packet(ServoPacket(frame_rate, frame_count, pwm))
    assert len(raw) == (40 if channels == 16 else 72)
    assert struct.unpack_from("<H", raw)[0] == (SERVO_MAGIC_16 if channels == 16 else SERVO_MAGIC_32)
    assert decode_servo_packet(raw) == ServoPacket(frame_rate, frame_count, pwm)


# ----------------------------------------------------------------------------- sensor JSON
# A port of SITL's parser (SIM_JSON.cpp parse_sensors): section and key found with strstr,
# the value read from key + strlen(key) + 2. Vectors with the old sscanf("[%f, %f, %f]")
# (no whitespace allowed before '[') or the newer parse_array (skips to the next number).

_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_KEYTABLE = [  # (section, key, kind) in SITL's order
    ("", "timestamp", "scalar"), ("imu", "gyro", 3), ("imu", "accel_body", 3), ("", "position", 3),
    ("", "attitude", 3), ("", "quaternion", 4), ("", "velocity", 3),
    *[("", f"rng_{i}", "scalar") for i in range(1, 7)],
    ("", "velocity_wind", 3), ("windvane", "direction", "scalar"), ("windvane", "speed", "scalar"),
    ("", "airspeed", "scalar"), ("", "no_time_sync", "bool"),
    *[("rc", f"rc_{i}", "scalar") for i in range(1, 13)],
    ("battery", "voltage", "scalar"), ("battery", "current", "scalar"),
]


def _strtod(text: str) -> float:
    match = re.match(r"\s*(" + _FLOAT + ")", text)
    return float(match.group(1)) if match else 0.0


def _legacy_vector(text: str, n: int) -> tuple[float, ...] | None:
    match = re.match(r"\[" + r",\s*".join([r"\s*(" + _FLOAT + ")"] * n), text)
    return tuple(float(g) for g in match.groups()) if match else None


def _new_vector(text: str, n: int) -> tuple[float, ...] | None:
    values, p = [], 0
    for i in range(n):
        while p < len(text) and text[p] != "-" and not text[p].isdigit():
            p += 1
        if p >= len(text):
            return None
        values.append(_strtod(text[p:]))
        while p < len(text) and text[p] not in ",]":
            p += 1
        if i < n - 1:
            if p >= len(text) or text[p] != ",":
                return None
            p += 1
    return tuple(values)


def sitl_parse(datagram: bytes, legacy: bool) -> dict[str, object]:
    """What SITL's minimal parser reads from one reply; raises if a present key fails to parse."""
    line = [part for part in datagram.split(b"\n") if part][-1].decode()
    found: dict[str, object] = {}
    for section, key, kind in _KEYTABLE:
        p = line.find(section)
        if p < 0:
            continue
        p += len(section) + 1
        q = line.find(key, p)
        if q < 0:
            continue
        value_text = line[q + len(key) + 2:]
        if kind == "scalar":
            found[key] = _strtod(value_text)
        elif kind == "bool":
            found[key] = int(_strtod(value_text)) != 0 if legacy else (
                value_text[:4].lower() == "true" or (value_text[:5].lower() != "false" and _strtod(value_text) != 0))
        else:
            vector = (_legacy_vector if legacy else _new_vector)(value_text, kind)  # type: ignore[arg-type]
            if vector is None:
                raise ValueError(f"SITL would fail to parse {key}")
            found[key] = vector
    return found


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite)


@st.composite
def sensor_states(draw: st.DrawFn) -> JsonSensorState:
    use_quaternion = draw(st.booleans())
    return JsonSensorState(
        timestamp_s=draw(st.floats(min_value=0.0, max_value=1e7)),
        gyro_frd_rad_s=draw(vec3),
        accel_body_m_s2=draw(vec3),
        position_ned_m=draw(vec3),
        velocity_ned_m_s=draw(vec3),
        attitude_rpy_rad=draw(st.none() | vec3) if use_quaternion else draw(vec3),
        quaternion_wxyz=draw(st.tuples(finite, finite, finite, finite)) if use_quaternion else None,
        rangefinders_m=tuple(draw(st.lists(finite, max_size=6))),
        velocity_wind_ned_m_s=draw(st.none() | vec3),
        windvane_apparent=draw(st.none() | st.tuples(finite, finite)),
        airspeed_m_s=draw(st.none() | finite),
        rc_pwm_us=tuple(draw(st.lists(st.integers(800, 2200).map(float), max_size=12))),
        battery_voltage_v=draw(st.none() | finite),
        battery_current_a=draw(st.none() | finite),
        no_time_sync=draw(st.none() | st.booleans()),
    )


def _expected_sitl_view(state: JsonSensorState) -> dict[str, object]:
    expected: dict[str, object] = {
        "timestamp": state.timestamp_s, "gyro": state.gyro_frd_rad_s, "accel_body": state.accel_body_m_s2,
        "position": state.position_ned_m, "velocity": state.velocity_ned_m_s,
    }
    optional = {
        "attitude": state.attitude_rpy_rad, "quaternion": state.quaternion_wxyz,
        "velocity_wind": state.velocity_wind_ned_m_s, "airspeed": state.airspeed_m_s,
        "voltage": state.battery_voltage_v, "current": state.battery_current_a, "no_time_sync": state.no_time_sync,
    }
    expected.update({k: v for k, v in optional.items() if v is not None})
    if state.windvane_apparent is not None:
        expected["direction"], expected["speed"] = state.windvane_apparent
    expected.update({f"rng_{i}": d for i, d in enumerate(state.rangefinders_m, start=1)})
    expected.update({f"rc_{i}": v for i, v in enumerate(state.rc_pwm_us, start=1)})
    return expected


@settings(max_examples=300)
@given(sensor_states())
def test_sitl_minimal_parsers_read_back_every_field(state: JsonSensorState) -> None:
    datagram = encode_sensor_json(state)
    assert datagram.startswith(b"\n") and datagram.endswith(b"\n")
    for legacy in (True, False):
        assert sitl_parse(datagram, legacy) == _expected_sitl_view(state)


@given(sensor_states())
def test_sensor_json_round_trips(state: JsonSensorState) -> None:
    assert decode_sensor_json(encode_sensor_json(state)) == state


def test_the_readme_example_frame_is_produced_byte_for_byte() -> None:
    state = JsonSensorState(2500, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), attitude_rpy_rad=(0, 0, 0))
    expected = ('{"timestamp":2500.0,"imu":{"gyro":[0.0,0.0,0.0],"accel_body":[0.0,0.0,0.0]},'
                '"position":[0.0,0.0,0.0],"attitude":[0.0,0.0,0.0],"velocity":[0.0,0.0,0.0]}')
    assert encode_sensor_json(state) == b"\n" + expected.encode() + b"\n"


def test_spaced_json_would_break_old_sitl_which_is_why_replies_are_compact() -> None:
    state = JsonSensorState(1.0, (0.1, 0.2, 0.3), (0, 0, -9.8), (1, 2, 3), (0, 0, 0), attitude_rpy_rad=(0, 0, 1))
    spaced = ("\n" + json.dumps(json.loads(encode_sensor_json(state))) + "\n").encode()
    with pytest.raises(ValueError, match="fail to parse"):
        sitl_parse(spaced, legacy=True)
    assert sitl_parse(encode_sensor_json(state), legacy=True)["gyro"] == (0.1, 0.2, 0.3)


def test_booleans_are_written_as_numbers_for_old_sitl() -> None:
    base = JsonSensorState(1.0, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), attitude_rpy_rad=(0, 0, 0))
    assert b'"no_time_sync":1' in encode_sensor_json(dataclasses.replace(base, no_time_sync=True))
    assert b'"no_time_sync":0' in encode_sensor_json(dataclasses.replace(base, no_time_sync=False))


@pytest.mark.parametrize(
    "change",
    [
        {"attitude_rpy_rad": None},
        {"timestamp_s": float("nan")},
        {"position_ned_m": (0.0, float("inf"), 0.0)},
        {"velocity_ned_m_s": (0.0, 0.0)},
        {"quaternion_wxyz": (1.0, 0.0, 0.0)},
        {"rangefinders_m": (1.0,) * 7},
        {"rc_pwm_us": (1500.0,) * 13},
        {"windvane_apparent": (0.1,)},
    ],
)
def test_frames_sitl_cannot_use_are_refused(change: dict) -> None:
    base = JsonSensorState(1.0, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), attitude_rpy_rad=(0, 0, 0))
    with pytest.raises(ValueError):
        encode_sensor_json(dataclasses.replace(base, **change))


# ----------------------------------------------------------------------------- UDP loopback
