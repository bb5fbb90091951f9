"""The simulated Water Linked DVL A50 over real TCP loopback, driven by sim time."""

from __future__ import annotations

import json
import math
import socket
import struct
import time
from typing import Callable, Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.dvl_a50 import DvlA50Server, DvlConfig, velocity_report_rate_hz
from sitl.interface import DvlReading

EPOCH_S = 1_700_000_000.0
VELOCITY_KEYS_V31 = {
    "time", "vx", "vy", "vz", "fom", "covariance", "altitude", "transducers", "velocity_valid",
    "status", "format", "type", "time_of_validity", "time_of_transmission",
}
TRANSDUCER_KEYS = {"id", "velocity", "distance", "rssi", "nsd", "beam_valid"}
DR_KEYS = {"ts", "x", "y", "z", "std", "roll", "pitch", "yaw", "type", "status", "format"}
RESPONSE_KEYS = {"response_to", "success", "error_message", "result", "format", "type"}


def reading(velocity=(0.3, -0.1, 0.05), altitude_m=1.0, valid=True, fom_m_s=0.002) -> DvlReading:
    return DvlReading(np.array(velocity, dtype=float), altitude_m, valid, fom_m_s)


class LineClient:
    """A plain TCP client that collects the newline-delimited JSON messages it receives."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=2.0)
        self.sock.setblocking(False)
        self._buf = b""
        self.messages: list[dict] = []

    def drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(1 << 20)
            except BlockingIOError:
                return
            if not data:
                return
            self._buf += data
            *lines, self._buf = self._buf.split(b"\n")
            self.messages.extend(json.loads(line) for line in lines if line)

    def send(self, text: str | bytes) -> None:
        self.sock.sendall(text.encode() if isinstance(text, str) else text)

    def of_type(self, kind: str) -> list[dict]:
        return [m for m in self.messages if m.get("type") == kind]

    def close(self) -> None:
        self.sock.close()


class Sim:
    """Steps a server in sim time and keeps its clients drained."""

    def __init__(self, server: DvlA50Server) -> None:
        self.server = server
        self.now_s = 0.0
        self.clients: list[LineClient] = []

    def connect(self) -> LineClient:
        client = LineClient(self.server.port)
        self.clients.append(client)
        return client

    def run(self, duration_s: float, dt_s: float = 0.01,
            source: Callable[[float], tuple[DvlReading | None, tuple[float, float, float]]] | None = None) -> None:
        steps = int(round(duration_s / dt_s))
        for _ in range(steps):
            rd, att = source(self.now_s) if source else (reading(), (0.0, 0.0, 0.0))
            self.server.update(self.now_s, rd, att)
            for client in self.clients:
                client.drain()
            self.now_s += dt_s

    def settle(self) -> None:
        """Let loopback deliver what was sent: drain until 50 ms pass quietly (at most 1 s)."""
        deadline = time.monotonic() + 1.0
        quiet_since = time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - quiet_since < 0.05:
            time.sleep(0.005)
            counts = [len(c.messages) for c in self.clients]
            for client in self.clients:
                client.drain()
            if [len(c.messages) for c in self.clients] != counts:
                quiet_since = time.monotonic()

    def command(self, client: LineClient, message: dict | str, max_steps: int = 50) -> dict:
        """Send a command and step the server until its response arrives."""
        before = len(client.of_type("response"))
        client.send((json.dumps(message) if isinstance(message, dict) else message) + "\n")
        deadline = time.monotonic() + 2.0
        while len(client.of_type("response")) == before and time.monotonic() < deadline:
            self.run(0.01)
            time.sleep(0.001)
        responses = client.of_type("response")
        assert len(responses) > before, f"no response to {message!r}"
        return responses[before]


@pytest.fixture
def server() -> Iterator[DvlA50Server]:
    srv = DvlA50Server(epoch_offset_s=EPOCH_S)
    yield srv
    srv.close()


@pytest.fixture
def sim(server: DvlA50Server) -> Iterator[Sim]:
    s = Sim(server)
    yield s
    for client in s.clients:
        client.close()


def test_velocity_report_has_the_documented_fields_types_and_values(sim: Sim) -> None:
    client = sim.connect()
    sim.run(1.0)
    reports = client.of_type("velocity")
    assert reports, "no velocity report in 1 s"
    report = reports[-1]
    assert set(report) == VELOCITY_KEYS_V31
    assert report["format"] == "json_v3.1"
    assert report["velocity_valid"] is True and report["status"] == 0
    for key in ("time", "vx", "vy", "vz", "fom", "altitude"):
        assert isinstance(report[key], float), key
    assert (report["vx"], report["vy"], report["vz"]) == pytest.approx((0.3, -0.1, 0.05))
    assert report["altitude"] == pytest.approx(1.0)
    cov = np.array(report["covariance"])
    assert cov.shape == (3, 3) and np.allclose(cov, cov.T)
    assert report["fom"] == pytest.approx(math.sqrt(np.linalg.eigvalsh(cov).max()))
    assert [t["id"] for t in report["transducers"]] == [0, 1, 2, 3]
    for t in report["transducers"]:
        assert set(t) == TRANSDUCER_KEYS and t["beam_valid"] is True
        assert t["distance"] > 1.0  # slant range is longer than the vertical altitude
    # the four beam velocities reconstruct the body velocity (least squares over the beams)
    assert sum(t["velocity"] for t in report["transducers"]) / 4 == pytest.approx(0.05 * math.cos(math.radians(22.5)))
    assert isinstance(report["time_of_validity"], int) and isinstance(report["time_of_transmission"], int)
    assert 0 < report["time_of_transmission"] - report["time_of_validity"] < 50_000
    # Unix time = injected epoch + sim time, whatever the wall clock says
    assert EPOCH_S * 1e6 <= report["time_of_transmission"] <= (EPOCH_S + 1.0) * 1e6


def test_dead_reckoning_report_has_the_documented_fields(sim: Sim) -> None:
    client = sim.connect()
    sim.run(1.0)
    reports = client.of_type("position_local")
    assert reports
    report = reports[-1]
    assert set(report) == DR_KEYS
    assert report["format"] == "json_v3.1" and report["status"] == 0
    for key in ("ts", "x", "y", "z", "std", "roll", "pitch", "yaw"):
        assert isinstance(report[key], float), key
    assert EPOCH_S <= report["ts"] <= EPOCH_S + 1.0


@pytest.mark.parametrize(
    ("altitude_m", "rate_hz", "dt_s"),
    [(0.3, 15.0, 0.01), (2.0, 10.0, 0.01), (10.0, 5.5, 0.01), (40.0, 3.0, 0.01), (2.0, 10.0, 0.04)],
)
def test_report_rates_follow_altitude_in_sim_time(sim: Sim, altitude_m: float, rate_hz: float, dt_s: float) -> None:
    client = sim.connect()
    sim.run(10.0, dt_s, lambda t: (reading(altitude_m=altitude_m), (0.0, 0.0, 0.0)))
    sim.settle()
    velocity = client.of_type("velocity")
    dead_reckoning = client.of_type("position_local")
    assert len(velocity) == pytest.approx(10 * rate_hz, rel=0.06)
    assert len(dead_reckoning) == pytest.approx(50, abs=2)
    gaps_ms = [r["time"] for r in velocity[1:]]
    assert np.mean(gaps_ms) == pytest.approx(1000.0 / rate_hz, rel=0.06)


@given(st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)))
def test_report_rate_is_always_within_the_documented_2_to_15_hz(altitude_m: float | None) -> None:
    assert 2.0 <= velocity_report_rate_hz(altitude_m) <= 15.0


def test_dead_reckoning_integrates_velocity_in_the_frame_at_reset(sim: Sim) -> None:
    client = sim.connect()
    speed_m_s, turn_rad_s, yaw0 = 0.5, 0.2, 1.0  # forward at 0.5 m/s, turning right

    def source(t: float):
        return reading(velocity=(speed_m_s, 0.0, 0.0)), (0.0, 0.0, yaw0 + turn_rad_s * t)

    sim.run(5.0, 0.005, source)
    last = client.of_type("position_local")[-1]
    t = last["ts"] - EPOCH_S
    # closed form: x forward and y right in the vehicle frame at the start
    expected_x = speed_m_s / turn_rad_s * math.sin(turn_rad_s * t)
    expected_y = speed_m_s / turn_rad_s * (1.0 - math.cos(turn_rad_s * t))
    assert (last["x"], last["y"], last["z"]) == pytest.approx((expected_x, expected_y, 0.0), abs=0.01)
    assert last["yaw"] == pytest.approx(math.degrees(turn_rad_s * t), abs=0.2)
    assert last["std"] > 0.0


def test_reset_zeroes_dead_reckoning_after_about_50_ms(sim: Sim, server: DvlA50Server) -> None:
    client = sim.connect()
    moving = lambda t: (reading(velocity=(1.0, 0.0, 0.0)), (0.0, 0.0, 0.3))  # noqa: E731
    sim.run(2.0, 0.01, moving)
    assert server.dead_reckoning_position_m[0] == pytest.approx(2.0, abs=0.05)
    response = sim.command(client, {"command": "reset_dead_reckoning"})
    assert set(response) == RESPONSE_KEYS
    assert response == {"response_to": "reset_dead_reckoning", "success": True, "error_message": "",
                        "result": None, "format": "json_v3.1", "type": "response"}
    assert server.dead_reckoning_position_m[0] > 1.9  # not yet zeroed
    still = lambda t: (reading(velocity=(0.0, 0.0, 0.0)), (0.0, 0.0, 0.3))  # noqa: E731
    sim.run(0.1, 0.01, still)
    assert server.dead_reckoning_position_m == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    sim.run(0.5, 0.01, still)
    assert client.of_type("position_local")[-1]["x"] == pytest.approx(0.0, abs=1e-9)
    # and integrates again from zero, in the new frame (heading 0.3 rad is its x axis)
    sim.run(1.0, 0.01, moving)
    assert server.dead_reckoning_position_m[0] == pytest.approx(1.0, abs=0.05)
    assert server.dead_reckoning_position_m[1] == pytest.approx(0.0, abs=1e-6)


def test_get_config_returns_the_documented_defaults(sim: Sim) -> None:
    client = sim.connect()
    response = sim.command(client, {"command": "get_config"})
    assert response["success"] is True and response["response_to"] == "get_config"
    assert response["result"] == {
        "speed_of_sound": 1475.0, "acoustic_enabled": True, "dark_mode_enabled": False,
        "mounting_rotation_offset": 0.0, "range_mode": "auto", "periodic_cycling_enabled": True,
    }


def test_set_config_changes_what_get_config_returns(sim: Sim) -> None:
    client = sim.connect()
    parameters = {"speed_of_sound": 1480, "mounting_rotation_offset": 20.5, "dark_mode_enabled": True,
                  "range_mode": "1<=3", "periodic_cycling_enabled": False}
    response = sim.command(client, {"command": "set_config", "parameters": parameters})
    assert response["success"] is True and response["result"] is None and response["error_message"] == ""
    result = sim.command(client, {"command": "get_config"})["result"]
    assert result["speed_of_sound"] == 1480.0 and result["mounting_rotation_offset"] == 20.5
    assert result["dark_mode_enabled"] is True and result["periodic_cycling_enabled"] is False
    assert result["range_mode"] == "1<=3" and result["acoustic_enabled"] is True


@pytest.mark.parametrize(
    "parameters",
    [
        {"speed_of_sound": 999}, {"speed_of_sound": 2000.5}, {"speed_of_sound": "1500"}, {"speed_of_sound": True},
        {"mounting_rotation_offset": -1}, {"mounting_rotation_offset": 360.1},
        {"acoustic_enabled": "yes"}, {"dark_mode_enabled": 1},
        {"range_mode": "=5"}, {"range_mode": "3<=1"}, {"range_mode": "wt"}, {"range_mode": 2},
        {"gain": 3}, {"speed_of_sound": 1500, "range_mode": "fast"},
    ],
)
def test_set_config_refuses_bad_values_and_changes_nothing(sim: Sim, parameters: dict) -> None:
    client = sim.connect()
    response = sim.command(client, {"command": "set_config", "parameters": parameters})
    assert response["response_to"] == "set_config"
    assert response["success"] is False and response["error_message"]
    assert sim.command(client, {"command": "get_config"})["result"]["speed_of_sound"] == 1475.0
    assert sim.server.config == DvlConfig()


def test_set_config_without_parameters_is_refused(sim: Sim) -> None:
    client = sim.connect()
    response = sim.command(client, {"command": "set_config", "parameters": [1480]})
    assert response["success"] is False and "parameters" in response["error_message"]


def test_mounting_rotation_offset_reports_in_the_vehicle_frame(sim: Sim) -> None:
    client = sim.connect()
    sim.command(client, {"command": "set_config", "parameters": {"mounting_rotation_offset": 90}})
    # DVL mounted 90 deg clockwise: moving vehicle-forward is -y in the DVL body frame
    sim.run(0.5, 0.01, lambda t: (reading(velocity=(0.0, -1.0, 0.0)), (0.0, 0.0, 0.0)))
    last = client.of_type("velocity")[-1]
    assert (last["vx"], last["vy"], last["vz"]) == pytest.approx((1.0, 0.0, 0.0), abs=1e-9)


def test_speed_of_sound_setting_scales_measurements(sim: Sim) -> None:
    client = sim.connect()
    sim.command(client, {"command": "set_config", "parameters": {"speed_of_sound": 1475 * 1.1}})
    sim.run(0.5, 0.01, lambda t: (reading(velocity=(1.0, 0.0, 0.0), altitude_m=2.0), (0.0, 0.0, 0.0)))
    last = client.of_type("velocity")[-1]
    assert last["vx"] == pytest.approx(1.1) and last["altitude"] == pytest.approx(2.2)


@pytest.mark.parametrize(
    "line",
    [b"not json", b"[1, 2]", b'{"cmd": "get_config"}', b'{"command": 7}', b"\xff\xfe{", b'{"command": "fly"}'],
)
def test_malformed_lines_get_an_error_response_and_the_server_keeps_serving(sim: Sim, line: bytes) -> None:
    client = sim.connect()
    sim.run(0.3)
    response = sim.command(client, line.decode("latin-1"))
    assert set(response) == RESPONSE_KEYS
    assert response["success"] is False and response["error_message"] and response["type"] == "response"
    before = len(client.of_type("velocity"))
    assert sim.command(client, {"command": "get_config"})["success"] is True
    sim.run(0.5)
    assert len(client.of_type("velocity")) > before


def test_invalid_utf8_line_is_answered(sim: Sim) -> None:
    client = sim.connect()
    client.send(b"\xff\xfe\x00\n")
    sim.run(0.2)
    sim.settle()
    errors = [r for r in client.of_type("response") if not r["success"]]
    assert errors and "JSON" in errors[0]["error_message"]


def test_responses_go_to_the_requester_and_reports_to_everyone(sim: Sim) -> None:
    first, second = sim.connect(), sim.connect()
    sim.command(first, {"command": "get_config"})
    sim.run(0.5)
    assert first.of_type("response") and not second.of_type("response")
    assert first.of_type("velocity") and second.of_type("velocity")
    assert sim.server.client_count == 2


def test_clients_disconnecting_mid_stream_do_not_disturb_the_others(sim: Sim, server: DvlA50Server) -> None:
    stays, leaves, resets = sim.connect(), sim.connect(), sim.connect()
    sim.run(0.5)
    leaves.send(b'{"command": "get_')  # half a command, then gone
    leaves.close()
    # an abortive close (RST) while reports are flowing
    resets.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    resets.close()
    sim.clients = [stays]
    count_before = len(stays.of_type("velocity"))
    sim.run(1.0)
    sim.settle()
    assert server.client_count == 1
    assert len(stays.of_type("velocity")) >= count_before + 9
    late = sim.connect()
    sim.run(0.5)
    assert late.of_type("velocity") and server.client_count == 2


def test_lost_bottom_lock_reports_invalid_velocity_as_the_device_does(sim: Sim, server: DvlA50Server) -> None:
    client = sim.connect()
    sim.run(1.0, 0.01, lambda t: (reading(velocity=(1.0, 0.0, 0.0)), (0.0, 0.0, 0.0)))
    x_with_lock = server.dead_reckoning_position_m[0]
    sim.run(2.0, 0.01, lambda t: (reading(velocity=(1.0, 0.0, 0.0), valid=False), (0.0, 0.0, 0.0)))
    last = client.of_type("velocity")[-1]
    assert last["velocity_valid"] is False
    assert (last["vx"], last["vy"], last["vz"]) == (0.0, 0.0, 0.0)
    assert last["altitude"] == -1.0 and last["fom"] > 1.0
    for t in last["transducers"]:
        assert t["beam_valid"] is False and t["distance"] == -1.0 and t["velocity"] == 0.0
    # while searching it reports at the low end of the 2-15 Hz band
    since_lost = [r for r in client.of_type("velocity") if not r["velocity_valid"]]
    assert 4 <= len(since_lost) <= 6
    dr = client.of_type("position_local")[-1]
    assert dr["status"] == 1
    assert server.dead_reckoning_position_m[0] == pytest.approx(x_with_lock)


def test_no_lock_beyond_range_or_outside_the_fixed_range_mode(sim: Sim) -> None:
    client = sim.connect()
    sim.run(0.5, 0.01, lambda t: (reading(altitude_m=60.0), (0.0, 0.0, 0.0)))
    assert client.of_type("velocity")[-1]["velocity_valid"] is False
    sim.command(client, {"command": "set_config", "parameters": {"range_mode": "=0"}})
    sim.run(0.5, 0.01, lambda t: (reading(altitude_m=2.0), (0.0, 0.0, 0.0)))
    assert client.of_type("velocity")[-1]["velocity_valid"] is False
    sim.run(0.5, 0.01, lambda t: (reading(altitude_m=0.4), (0.0, 0.0, 0.0)))
    assert client.of_type("velocity")[-1]["velocity_valid"] is True


def test_no_reading_means_no_lock(sim: Sim) -> None:
    client = sim.connect()
    sim.run(1.0, 0.01, lambda t: (None, (0.0, 0.0, 0.0)))
    assert client.of_type("velocity") and not any(r["velocity_valid"] for r in client.of_type("velocity"))


def test_trigger_ping_needs_acoustics_off_and_queues_up_to_15(sim: Sim) -> None:
    client = sim.connect()
    refused = sim.command(client, {"command": "trigger_ping"})
    assert refused["success"] is False and "acoustic_enabled" in refused["error_message"]
    sim.command(client, {"command": "set_config", "parameters": {"acoustic_enabled": False}})
    sim.run(0.3)
    quiet_from = len(client.of_type("velocity"))
    sim.run(1.0)
    assert len(client.of_type("velocity")) == quiet_from  # silent without triggers
    for _ in range(15):
        client.send('{"command": "trigger_ping"}\n')
    client.send('{"command": "trigger_ping"}\n')
    sim.settle()
    sim.run(0.01)  # the server reads all 16 in one step
    answers = [r["success"] for r in client.of_type("response") if r["response_to"] == "trigger_ping"][1:]
    assert answers == [True] * 15 + [False]
    sim.run(1.0)
    assert len(client.of_type("velocity")) == quiet_from + 15
    assert client.of_type("velocity")[-1]["velocity_valid"] is True


def test_calibrate_gyro_and_unknown_commands(sim: Sim) -> None:
    client = sim.connect()
    assert sim.command(client, {"command": "calibrate_gyro"})["success"] is True
    unknown = sim.command(client, {"command": "self_destruct"})
    assert unknown["success"] is False and unknown["response_to"] == "self_destruct"


def test_json_v32_adds_tracking_mode_and_water_tracking() -> None:
    with DvlA50Server(epoch_offset_s=EPOCH_S, protocol_format="json_v3.2") as server:
        sim = Sim(server)
        client = sim.connect()
        sim.run(0.5)
        assert client.of_type("velocity")[-1]["tracking_mode"] == "bottom"
        assert client.of_type("velocity")[-1]["format"] == "json_v3.2"
        assert sim.command(client, {"command": "set_config", "parameters": {"range_mode": "wt"}})["success"]
        sim.run(5.0)
        water = client.of_type("velocity_water")
        assert len(water) == pytest.approx(10, abs=1)  # 2 Hz
        assert water[-1]["tracking_mode"] == "water" and water[-1]["velocity_valid"] is True
        client.close()


def test_bad_constructor_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="protocol_format"):
        DvlA50Server(epoch_offset_s=0.0, protocol_format="json_v9")
    with pytest.raises(ValueError, match="speed_of_sound"):
        DvlA50Server(epoch_offset_s=0.0, config=DvlConfig(speed_of_sound=10.0))


def test_close_releases_the_port() -> None:
    server = DvlA50Server(epoch_offset_s=0.0)
    port = server.port
    server.close()
    server.close()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=0.5)
    with pytest.raises(RuntimeError):
        server.update(0.0, None, (0.0, 0.0, 0.0))


@settings(max_examples=25, deadline=None)
@given(st.floats(min_value=900.0, max_value=2100.0, allow_nan=False))
def test_speed_of_sound_is_accepted_exactly_within_1000_to_2000(value: float) -> None:
    with DvlA50Server(epoch_offset_s=0.0) as server:
        sim = Sim(server)
        client = sim.connect()
        response = sim.command(client, {"command": "set_config", "parameters": {"speed_of_sound": value}})
        assert response["success"] is (1000.0 <= value <= 2000.0)
        client.close()
