"""DvlA50Client over real loopback TCP: against the simulator's A50 emulation, and against a
replay of the documented protocol (so a drift between the two is caught)."""

from __future__ import annotations

import json
import socket
import time
from typing import Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dvl_peers import EmulatedDvl, ReplayDvl, load_transcript, wait_until
from hardware.dvl_a50 import (
    DvlA50Client,
    DvlCommandError,
    DvlConnectionError,
    DvlTimeoutError,
)
from hardware.dvl_a50_protocol import DeadReckoningReport, VelocityReport
from sitl.interface import DvlReading

WAIT_S = 15.0  # generous: two shared cores


@pytest.fixture
def emulated() -> Iterator[EmulatedDvl]:
    dvl = EmulatedDvl()
    yield dvl
    dvl.close()


@pytest.fixture
def replay() -> Iterator[ReplayDvl]:
    peer = ReplayDvl()
    yield peer
    peer.close()


def client_for(port: int, **options) -> DvlA50Client:
    options.setdefault("reconnect_min_s", 0.05)
    options.setdefault("reconnect_max_s", 0.2)
    return DvlA50Client("127.0.0.1", port, **options).start()


# ---------------------------------------------------------------- against the emulation


def test_reports_from_the_emulation_arrive_typed(emulated: EmulatedDvl) -> None:
    with client_for(emulated.port) as dvl:
        q = dvl.queue(maxlen=500)
        assert dvl.wait_connected(WAIT_S)
        assert wait_until(lambda: dvl.counters.velocity_reports >= 5 and dvl.counters.dead_reckoning_reports >= 2, WAIT_S)
        messages = q.drain()
        velocity = [m for m in messages if isinstance(m, VelocityReport)]
        dead_reckoning = [m for m in messages if isinstance(m, DeadReckoningReport)]
        assert velocity and dead_reckoning
        v = velocity[-1]
        assert v.velocity_valid and v.velocity_frd_m_s == pytest.approx((0.3, -0.1, 0.05))
        assert v.altitude_m == pytest.approx(1.0) and len(v.transducers) == 4
        assert v.time_of_validity_us is not None and v.time_of_validity_us <= v.time_of_transmission_us
        assert v.received_s is not None
        # dead reckoning integrates the forward velocity: x grows
        assert dead_reckoning[-1].position_frd_m[0] > 0.0
        assert dvl.counters.parse_errors == 0 and dvl.counters.invalid_velocity_reports == 0
        assert dvl.counters.reports == dvl.counters.velocity_reports + dvl.counters.dead_reckoning_reports


def test_lost_bottom_lock_is_counted_as_invalid(emulated: EmulatedDvl) -> None:
    emulated.reading = DvlReading(np.zeros(3), -1.0, False, 2.7)
    with client_for(emulated.port) as dvl:
        assert wait_until(lambda: dvl.counters.invalid_velocity_reports >= 2, WAIT_S)
        report = dvl.latest_velocity
        assert report is not None and not report.velocity_valid and not report.altitude_valid


def test_commands_against_the_emulation(emulated: EmulatedDvl) -> None:
    with client_for(emulated.port) as dvl:
        assert dvl.wait_connected(WAIT_S)
        config = dvl.get_config(timeout_s=WAIT_S)
        assert config.speed_of_sound_m_s == 1475.0 and config.range_mode == "auto"
        dvl.set_config(speed_of_sound=1480.0, timeout_s=WAIT_S)
        assert dvl.get_config(timeout_s=WAIT_S).speed_of_sound_m_s == 1480.0
        dvl.calibrate_gyro(timeout_s=WAIT_S)
        with pytest.raises(DvlCommandError, match="trigger_ping needs acoustic_enabled"):
            dvl.trigger_ping(timeout_s=WAIT_S)
        with pytest.raises(ValueError, match="speed_of_sound must be a number from 1000 to 2000"):
            dvl.set_config(speed_of_sound=99)
        # reset: the dead-reckoning position goes back to (about) zero
        assert wait_until(lambda: dvl.latest_dead_reckoning is not None and dvl.latest_dead_reckoning.position_frd_m[0] > 0.5, WAIT_S)
        dvl.reset_dead_reckoning(timeout_s=WAIT_S)
        q = dvl.queue(kinds=("dead_reckoning",))
        # 0.3 m/s forward: at most one 5 Hz report period (0.06 m) integrated since the reset
        assert wait_until(lambda: any(m.position_frd_m[0] < 0.1 for m in q.drain()), WAIT_S)


def test_triggered_pings_each_give_one_report(emulated: EmulatedDvl) -> None:
    with client_for(emulated.port) as dvl:
        assert dvl.wait_connected(WAIT_S)
        dvl.set_config(acoustic_enabled=False, timeout_s=WAIT_S)
        time.sleep(0.2)
        before = dvl.counters.velocity_reports
        for _ in range(3):
            dvl.trigger_ping(timeout_s=WAIT_S)
        assert wait_until(lambda: dvl.counters.velocity_reports >= before + 3, WAIT_S)
        time.sleep(0.3)
        assert dvl.counters.velocity_reports == before + 3


def test_reconnects_after_the_dvl_restarts(emulated: EmulatedDvl) -> None:
    with client_for(emulated.port) as dvl:
        assert dvl.wait_connected(WAIT_S)
        emulated.stop_serving()
        assert wait_until(lambda: not dvl.connected, WAIT_S)
        with pytest.raises(DvlConnectionError, match="not connected"):
            dvl.get_config(timeout_s=1.0)
        emulated.start_serving()
        assert wait_until(lambda: dvl.connected, WAIT_S)
        before = dvl.counters.velocity_reports
        assert wait_until(lambda: dvl.counters.velocity_reports > before, WAIT_S)
        assert dvl.get_config(timeout_s=WAIT_S).speed_of_sound_m_s == 1475.0
        counters = dvl.counters
        assert counters.connects == 2 and counters.reconnects == 1 and counters.disconnects == 1


# ---------------------------------------------------------------- against the documented protocol


def test_the_documented_transcript_is_understood(replay: ReplayDvl) -> None:
    with client_for(replay.port) as dvl:
        assert dvl.wait_connected(WAIT_S)
        assert wait_until(lambda: dvl.counters.reports >= len(replay.reports), WAIT_S)
        assert dvl.counters.parse_errors == 0 and dvl.counters.unknown_messages == 0
        config = dvl.get_config(timeout_s=WAIT_S)
        assert config.mounting_rotation_offset_deg == 20.0
        dvl.reset_dead_reckoning(timeout_s=WAIT_S)
        dvl.calibrate_gyro(timeout_s=WAIT_S)
        dvl.trigger_ping(timeout_s=WAIT_S)
        dvl.set_config(speed_of_sound=1480, timeout_s=WAIT_S)
        assert dvl.command("get_version_info", timeout_s=WAIT_S).result["product_name"] == "DVL A50"
        documented = {json.dumps(json.loads(r["line"]), sort_keys=True)
                      for r in load_transcript() if r["direction"] == "host"}
        for sent in replay.commands_received:
            assert json.dumps(sent, sort_keys=True) in documented, sent
        assert dvl.counters.unmatched_responses == 0 and dvl.counters.late_responses == 0


def test_a_command_wait_is_bounded_and_a_late_answer_is_not_taken_for_the_next(replay: ReplayDvl) -> None:
    with client_for(replay.port) as dvl:
        assert dvl.wait_connected(WAIT_S)
        assert wait_until(lambda: replay.has_client, WAIT_S)
        replay.answer = False
        started = time.monotonic()
        with pytest.raises(DvlTimeoutError, match="no response to get_config within 0.3 s"):
            dvl.get_config(timeout_s=0.3)
        assert time.monotonic() - started < 5.0
        # the late answer arrives now; the next get_config must get its own answer
        replay.answer = True
        assert replay.send_raw((replay.responses["get_config"] + "\n").encode())
        assert wait_until(lambda: dvl.counters.late_responses == 1, WAIT_S)
        assert dvl.get_config(timeout_s=WAIT_S).speed_of_sound_m_s == 1475.0
        assert dvl.counters.late_responses == 1


def test_pending_commands_fail_when_the_connection_drops(replay: ReplayDvl) -> None:
    with client_for(replay.port) as dvl:
        assert dvl.wait_connected(WAIT_S) and wait_until(lambda: replay.has_client, WAIT_S)
        replay.answer = False
        pending = dvl.request("calibrate_gyro")
        replay.drop_client()
        with pytest.raises(DvlConnectionError, match="calibrate_gyro: connection to the DVL"):
            pending.wait(WAIT_S)
        assert wait_until(lambda: dvl.counters.reconnects >= 1, WAIT_S)


def test_a_silent_dvl_is_reconnected() -> None:
    peer = ReplayDvl(send_reports=False)
    try:
        with client_for(peer.port, silence_timeout_s=0.3) as dvl:
            assert wait_until(lambda: dvl.counters.silence_timeouts >= 1 and peer.connections >= 2, WAIT_S)
            assert "nothing received for 0.3 s" in dvl.counters.last_error or dvl.counters.silence_timeouts >= 1
    finally:
        peer.close()


def test_an_unreachable_dvl_is_retried_without_blocking() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound but not listening: connections are refused
        with client_for(port, connect_timeout_s=0.5) as dvl:
            assert not dvl.wait_connected(0.3)
            assert wait_until(lambda: "failed" in dvl.counters.last_error, WAIT_S)
            with pytest.raises(DvlConnectionError):
                dvl.request("get_config")
    assert not dvl.connected


def test_callbacks_and_their_errors(replay: ReplayDvl) -> None:
    seen: list[str] = []

    def bad(_message) -> None:
        raise RuntimeError("subscriber bug")

    with client_for(replay.port) as dvl:
        unsubscribe = dvl.subscribe(lambda m: seen.append(type(m).__name__), kinds=("velocity", "dead_reckoning", "response"))
        dvl.subscribe(bad)
        assert dvl.wait_connected(WAIT_S)
        dvl.get_config(timeout_s=WAIT_S)
        assert wait_until(lambda: {"VelocityReport", "DeadReckoningReport", "CommandResponse"} <= set(seen), WAIT_S)
        assert dvl.counters.callback_errors >= 1 and dvl.counters.parse_errors == 0
        unsubscribe()
        count = len(seen)
        time.sleep(0.3)
        assert len(seen) == count
        with pytest.raises(ValueError, match="unknown message kinds"):
            dvl.subscribe(print, kinds=("telemetry",))


def test_a_full_queue_drops_the_oldest(replay: ReplayDvl) -> None:
    with client_for(replay.port) as dvl:
        q = dvl.queue(maxlen=2)
        assert wait_until(lambda: q.dropped >= 3, WAIT_S)
        assert len(q) == 2
        q.close()


# ---------------------------------------------------------------- the emulation against the documentation


def _shape(value):
    """A JSON value's structure: types of scalars (ints and floats apart), keys of objects."""
    if isinstance(value, dict):
        return {k: _shape(v) for k, v in sorted(value.items())}
    if isinstance(value, list):
        shapes = [_shape(v) for v in value]
        return ["list", shapes[0] if shapes else None, len(value) if value and isinstance(value[0], list) else None]
    return type(value).__name__


def _documented(kind_or_command: str, fmt: str | None = None) -> dict:
    for r in load_transcript():
        data = json.loads(r["line"])
        if r["direction"] == "device" and kind_or_command in (data.get("type"), data.get("response_to")):
            if fmt is None or data.get("format") == fmt:
                return data
    raise LookupError(kind_or_command)


@pytest.mark.parametrize("protocol_format", ["json_v3.1", "json_v3.2"])
def test_the_emulation_speaks_the_documented_message_shapes(protocol_format: str) -> None:
    """Same fields, same JSON types (int vs float), same nesting as the documentation's
    examples: a change to either side that breaks the other fails here."""
    emulated = EmulatedDvl(protocol_format=protocol_format)
    try:
        with client_for(emulated.port) as dvl:
            raw: dict[str, dict] = {}

            def keep(message) -> None:
                kind = getattr(message, "type", None) or getattr(message, "response_to", None)
                raw.setdefault(kind, message)

            dvl.subscribe(keep, kinds=("velocity", "dead_reckoning", "response"))
            assert wait_until(lambda: {"velocity", "position_local"} <= set(raw), WAIT_S)
            for command in ("get_config", "reset_dead_reckoning", "calibrate_gyro"):
                dvl.command(command, timeout_s=WAIT_S)
            dvl.set_config(speed_of_sound=1480, timeout_s=WAIT_S)
    finally:
        emulated.close()
    # re-serialise what was received in the documented fields' terms
    velocity = _documented("velocity", "json_v3.2")
    if protocol_format == "json_v3.1":
        velocity.pop("tracking_mode")
    expected_velocity = _shape(velocity)
    report = raw["velocity"]
    got_velocity = _shape(_velocity_as_json(report))
    assert got_velocity == expected_velocity
    dr: DeadReckoningReport = raw["position_local"]
    assert not dr.extra
    x, y, z = dr.position_frd_m
    got_dr = {"ts": dr.ts_s, "x": x, "y": y, "z": z, "std": dr.std_m, "roll": dr.roll_deg, "pitch": dr.pitch_deg,
              "yaw": dr.yaw_deg, "type": dr.type, "status": dr.status, "format": dr.format}
    assert _shape(got_dr) == _shape(_documented("position_local"))
    assert dr.format == protocol_format
    for command in ("get_config", "reset_dead_reckoning", "calibrate_gyro", "set_config"):
        documented = _documented(command)
        response = raw[command]
        assert response.success and response.error_message == documented["error_message"] == ""
        assert _shape(response.result) == _shape(documented["result"]), command


def _velocity_as_json(report: VelocityReport) -> dict:
    """A report back in its wire form, from the typed fields (so the comparison covers the
    parser's mapping too)."""
    out = {
        "time": report.time_since_last_ms,
        "vx": report.velocity_frd_m_s[0], "vy": report.velocity_frd_m_s[1], "vz": report.velocity_frd_m_s[2],
        "fom": report.fom_m_s,
        "covariance": [list(r) for r in report.covariance_m2_s2],
        "altitude": report.altitude_m,
        "transducers": [
            {"id": t.id, "velocity": t.velocity_m_s, "distance": t.distance_m, "rssi": t.rssi_dbm, "nsd": t.nsd_dbm,
             "beam_valid": t.beam_valid}
            for t in report.transducers
        ],
        "velocity_valid": report.velocity_valid,
        "status": report.status,
        "format": report.format,
        "type": report.type,
        "time_of_validity": report.time_of_validity_us,
        "time_of_transmission": report.time_of_transmission_us,
    }
    if report.format == "json_v3.2":
        out["tracking_mode"] = report.tracking_mode
    assert not report.extra, f"fields the documentation does not have: {sorted(report.extra)}"
    return out


# ---------------------------------------------------------------- malformed input never stops the reader


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(garbage=st.lists(st.binary(min_size=1, max_size=300), min_size=1, max_size=5))
def test_malformed_lines_are_counted_and_the_reader_goes_on(replay: ReplayDvl, garbage: list[bytes]) -> None:
    replay.send_reports = False
    with client_for(replay.port) as dvl:
        assert dvl.wait_connected(WAIT_S) and wait_until(lambda: replay.has_client, WAIT_S)
        for chunk in garbage:
            assert replay.send_raw(chunk.replace(b"\n", b" ") + b"\n")
        good = replay.reports[0]
        assert replay.send_raw((good + "\n").encode())
        assert wait_until(lambda: dvl.counters.reports >= 1, WAIT_S)
        assert dvl.counters.parse_errors + dvl.counters.unknown_messages + dvl.counters.responses <= len(garbage)
        assert dvl.connected
    replay.drop_client()
    assert wait_until(lambda: not replay.has_client, WAIT_S)


def test_an_oversized_line_is_skipped(replay: ReplayDvl) -> None:
    replay.send_reports = False
    with client_for(replay.port, max_line_bytes=1024) as dvl:
        assert dvl.wait_connected(WAIT_S) and wait_until(lambda: replay.has_client, WAIT_S)
        replay.send_raw(b"{" + b"x" * 5000)
        replay.send_raw(b"y" * 3000 + b"}\n" + (replay.reports[1] + "\n").encode())
        assert wait_until(lambda: dvl.counters.dead_reckoning_reports == 1, WAIT_S)
        assert dvl.counters.parse_errors == 1
