"""Parsing the Water Linked DVL A50 TCP JSON messages, from the documentation's own examples."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dvl_peers import load_transcript
from hardware.dvl_a50_protocol import (
    CommandResponse,
    DeadReckoningReport,
    ProtocolError,
    UnknownMessage,
    VelocityReport,
    encode_command,
    parse_config,
    parse_message,
    validate_config_parameters,
)

TRANSCRIPT = load_transcript()
DEVICE_LINES = [r["line"] for r in TRANSCRIPT if r["direction"] == "device"]


def documented(kind: str, fmt: str | None = None) -> str:
    for line in DEVICE_LINES:
        data = json.loads(line)
        if data.get("type") == kind and (fmt is None or data.get("format") == fmt):
            return line
    raise LookupError(kind)


def test_every_documented_device_line_parses_into_its_typed_message() -> None:
    kinds = {"velocity": VelocityReport, "position_local": DeadReckoningReport, "response": CommandResponse}
    assert len(DEVICE_LINES) >= 20
    for line in DEVICE_LINES:
        message = parse_message(line)
        assert isinstance(message, kinds[json.loads(line)["type"]]), line[:80]


def test_documented_velocity_report_values_units_and_frames() -> None:
    report = parse_message(documented("velocity", "json_v3.2"), received_s=12.5)
    assert isinstance(report, VelocityReport)
    assert report.velocity_frd_m_s == pytest.approx((-3.713480691658333e-05, 5.703703573090024e-05, 2.4990416932269e-05))
    assert report.fom_m_s == pytest.approx(0.00016016385052353144)
    assert report.altitude_m == pytest.approx(0.4949815273284912) and report.altitude_valid
    assert report.velocity_valid and not report.high_temperature
    assert report.time_since_last_ms == pytest.approx(106.3935775756836)
    assert report.time_of_validity_us == 1638191471563017
    assert report.time_of_transmission_us == 1638191471752336
    assert report.tracking_mode == "bottom" and report.format == "json_v3.2"
    assert [t.id for t in report.transducers] == [0, 1, 2, 3]
    assert report.transducers[0].distance_m == pytest.approx(0.5568000078201294)
    assert report.transducers[2].rssi_dbm == pytest.approx(-27.180519104003906)
    assert all(t.beam_valid for t in report.transducers)
    cov = report.covariance_matrix()
    assert cov.shape == (3, 3) and cov[0, 1] == pytest.approx(-3.3937477272871774e-09)
    # the fom is derived from the covariance: about the root of its largest eigenvalue
    assert math.sqrt(max(abs(e) for e in __import__("numpy").linalg.eigvalsh(cov))) == pytest.approx(report.fom_m_s, rel=0.05)
    assert report.received_s == 12.5 and dict(report.extra) == {}


def test_json_v3_3_velocity_report_without_tracking_mode_is_bottom_tracking() -> None:
    report = parse_message(documented("velocity", "json_v3.3"))
    assert isinstance(report, VelocityReport)
    assert report.tracking_mode == "bottom" and report.format == "json_v3.3"


def test_documented_dead_reckoning_report_values() -> None:
    report = parse_message(documented("position_local"))
    assert isinstance(report, DeadReckoningReport)
    assert report.ts_s == pytest.approx(49056.809)
    assert report.position_frd_m == pytest.approx((12.43563613697886467, 64.617631152402609587, 1.767641898933798075))
    assert report.std_m == pytest.approx(0.001959984190762043)
    assert report.roll_deg == pytest.approx(0.6173566579818726)
    assert report.attitude_rad[2] == pytest.approx(math.radians(0.6173566579818726))
    assert report.valid


def test_documented_get_config_response_becomes_a_config() -> None:
    line = next(l for l in DEVICE_LINES if '"response_to":"get_config"' in l)
    response = parse_message(line)
    assert isinstance(response, CommandResponse) and response.success and response.error_message == ""
    config = parse_config(response.result)
    assert config.speed_of_sound_m_s == 1475.0
    assert config.mounting_rotation_offset_deg == 20.0
    assert config.acoustic_enabled and not config.dark_mode_enabled and config.periodic_cycling_enabled
    assert config.range_mode == "auto"


def test_documented_failure_response_keeps_its_error_message() -> None:
    line = next(l for l in DEVICE_LINES if '"success":false' in l)
    response = parse_message(line)
    assert isinstance(response, CommandResponse) and not response.success
    assert response.error_message == "Manual time not allowed when NTP is synchronized"


def test_water_tracking_and_unknown_fields() -> None:
    data = json.loads(documented("velocity", "json_v3.2"))
    data.update(type="velocity_water", tracking_mode="water", altitude=-1.0, new_field=[1, 2])
    report = parse_message(json.dumps(data))
    assert isinstance(report, VelocityReport)
    assert report.tracking_mode == "water" and not report.altitude_valid
    assert report.extra == {"new_field": [1, 2]}


def test_the_tables_list_form_of_transducers_is_accepted() -> None:
    data = json.loads(documented("velocity", "json_v3.2"))
    data["transducers"] = [[0, 0.1, 0.5, -30.0, -90.0, True]]
    report = parse_message(json.dumps(data))
    assert report.transducers[0].velocity_m_s == 0.1 and report.transducers[0].beam_valid


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("vx", None, "'vx' is missing"),
        ("vy", "0.1", "'vy' must be a finite number"),
        ("fom", True, "'fom' must be a finite number"),
        ("velocity_valid", 1, "'velocity_valid' must be true or false"),
        ("covariance", [[1, 2], [3, 4]], "'covariance' must be a 3x3"),
        ("status", 0.5, "'status' must be an integer"),
        ("tracking_mode", "sideways", "'tracking_mode' must be 'bottom' or 'water'"),
    ],
)
def test_a_bad_velocity_field_is_named(field: str, value: object, expected: str) -> None:
    data = json.loads(documented("velocity", "json_v3.2"))
    if value is None:
        del data[field]
    else:
        data[field] = value
    with pytest.raises(ProtocolError, match=expected):
        parse_message(json.dumps(data))


def test_nan_and_infinity_are_not_json() -> None:
    line = documented("position_local").replace('"x":12.43563613697886467', '"x":NaN')
    with pytest.raises(ProtocolError, match="not JSON"):
        parse_message(line)


def test_non_objects_and_unknown_types() -> None:
    for line in ("[1, 2]", "42", '"velocity"', "", "{", b"\xff\xfe"):
        with pytest.raises(ProtocolError):
            parse_message(line)
    message = parse_message('{"type": "heartbeat", "n": 1}')
    assert isinstance(message, UnknownMessage) and message.type == "heartbeat" and message.fields["n"] == 1


def test_commands_are_encoded_as_the_documented_lines() -> None:
    documented_commands = {r["line"] for r in TRANSCRIPT if r["direction"] == "host"}
    for line in documented_commands:
        data = json.loads(line)
        encoded = encode_command(data["command"], data.get("parameters"))
        assert encoded.endswith(b"\n") and json.loads(encoded) == data
    assert encode_command("reset_dead_reckoning") == b'{"command":"reset_dead_reckoning"}\n'
    with pytest.raises(ValueError, match="unknown DVL command 'reboot'"):
        encode_command("reboot")


def test_config_parameters_are_checked_with_their_ranges() -> None:
    validate_config_parameters({"speed_of_sound": 1480, "range_mode": "wt", "acoustic_enabled": False})
    with pytest.raises(ValueError, match="speed_of_sound must be a number from 1000 to 2000"):
        validate_config_parameters({"speed_of_sound": 500})
    with pytest.raises(ValueError, match="unknown DVL parameter 'gain'; known: speed_of_sound"):
        validate_config_parameters({"gain": 1})
    with pytest.raises(ValueError, match="dark_mode_enabled must be true or false"):
        validate_config_parameters({"dark_mode_enabled": "yes"})


_json_scalars = st.none() | st.booleans() | st.integers(-(2**53), 2**53) | st.floats(allow_nan=False) | st.text(max_size=8)
_json = st.recursive(_json_scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4), max_leaves=20)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_arbitrary_bytes_parse_or_raise_protocol_error(data: bytes) -> None:
    try:
        parse_message(data)
    except ProtocolError:
        pass


@settings(max_examples=300, deadline=None)
@given(
    base=st.sampled_from(DEVICE_LINES),
    changes=st.dictionaries(st.sampled_from(sorted({k for l in DEVICE_LINES for k in json.loads(l)})), _json, max_size=4),
    drop=st.lists(st.sampled_from(sorted({k for l in DEVICE_LINES for k in json.loads(l)})), max_size=3),
)
def test_mutated_documented_messages_parse_or_raise_protocol_error(base: str, changes: dict, drop: list) -> None:
    data = json.loads(base)
    data.update(changes)
    for key in drop:
        data.pop(key, None)
    try:
        message = parse_message(json.dumps(data))
    except ProtocolError:
        return
    if isinstance(message, VelocityReport):
        assert all(math.isfinite(v) for v in message.velocity_frd_m_s)
        assert isinstance(message.velocity_valid, bool)
