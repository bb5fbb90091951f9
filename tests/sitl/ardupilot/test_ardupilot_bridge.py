"""JsonBridge: a fake ArduPilot sends servo packets over UDP, the shared SimWorld answers in lockstep."""

from __future__ import annotations

import math
import socket
import time
from typing import Sequence

import numpy as np
import pytest

from coralguide.scenario import load_scenario
from sitl.ardupilot.bridge import (
    BOAT_MOTORS,
    SUB_MOTORS,
    JsonBridge,
    MotorMap,
    documented_json_port,
    sensor_state,
)
from sitl.ardupilot.json_physics import JsonSensorState, ServoPacket, decode_sensor_json, encode_servo_packet
from sitl.interface import Truth
from sitl.physics.rov import vectored_mix
from sitl.physics.sensors import GRAVITY_M_S2
from sitl.world import SimWorld

pytestmark = pytest.mark.timeout(30)

FREE = {"auv": 0, "asv": 0}  # free ports: tests never use ArduPilot's fixed 9002 / 9012


class FakeSitl:
    """What an ArduPilot SITL binary does on the JSON interface: send servos, read the reply."""

    def __init__(self, port: int, frame_rate_hz: int) -> None:
        self.port = port
        self.frame_rate_hz = frame_rate_hz
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))

    def send(self, frame_count: int, pwm_us: Sequence[int] = (1500,) * 16, frame_rate_hz: int | None = None) -> None:
        pwm = tuple(pwm_us) + (0,) * (16 - len(pwm_us))
        rate = self.frame_rate_hz if frame_rate_hz is None else frame_rate_hz
        self.sock.sendto(encode_servo_packet(ServoPacket(rate, frame_count, pwm)), ("127.0.0.1", self.port))

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, ("127.0.0.1", self.port))

    def recv_raw(self, timeout_s: float = 1.0) -> bytes | None:
        self.sock.settimeout(timeout_s)
        try:
            return self.sock.recv(4096)
        except (socket.timeout, BlockingIOError):
            return None

    def recv(self, timeout_s: float = 1.0) -> JsonSensorState | None:
        data = self.recv_raw(timeout_s)
        return None if data is None else decode_sensor_json(data)

    def close(self) -> None:
        self.sock.close()


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def _frame(bridge: JsonBridge, sitl: FakeSitl, count: int, pwm: Sequence[int] = (1500,) * 16) -> JsonSensorState | None:
    """Send one frame, let the bridge handle it, return the reply if one came."""
    sitl.send(count, pwm)
    bridge.poll(1.0)
    return sitl.recv(0.05)


def _sub_pwm(forward: float = 0.0, yaw: float = 0.0) -> list[int]:
    return [round(1500 + 400 * o) for o in vectored_mix(forward, 0.0, 0.0, yaw)] + [1500] * 10


@pytest.fixture
def world() -> SimWorld:
    return SimWorld(load_scenario("bop"), seed=3, physics_rate_hz=400.0)


# ----------------------------------------------------------------------------- pure parts


def test_documented_ports_follow_the_instance() -> None:
    assert documented_json_port(0) == 9002 and documented_json_port(1) == 9012
    with pytest.raises(ValueError):
        documented_json_port(-1)


def test_pwm_becomes_motor_outputs() -> None:
    pwm = [1900, 1100, 1500, 0, 2100, 1300] + [1500] * 10
    assert SUB_MOTORS.outputs(pwm) == pytest.approx((1.0, -1.0, 0.0, 0.0, 1.0, -0.5))
    boat = [2000, 1234, 1250] + [1500] * 13
    assert BOAT_MOTORS.outputs(boat) == pytest.approx((1.0, -0.5))  # SERVO1 left, SERVO3 right
    assert MotorMap(channels=(15,), half_range_us=500.0).outputs([0] * 15 + [1750]) == pytest.approx((0.5,))


class _StubVehicle:
    def __init__(self, truth: Truth) -> None:
        self._truth = truth

    def truth(self) -> Truth:
        return self._truth


def test_sensor_state_is_truth_in_sitl_frames() -> None:
    truth = Truth(
        time_s=1.0, position_ned=np.array([3.0, -2.0, 5.0]), velocity_ned=np.array([0.4, 0.1, -0.2]),
        attitude_rpy_rad=np.array([0.0, 0.0, math.pi / 2]), angular_rate_frd_rad_s=np.array([0.0, 0.0, 0.3]),
        accel_ned_m_s2=np.array([1.0, 0.0, 0.0]),
    )
    state = sensor_state(_StubVehicle(truth), 12.5, home_ned=(1.0, 1.0, 0.0))
    assert state.timestamp_s == 12.5
    assert state.position_ned_m == pytest.approx((2.0, -3.0, 5.0))
    assert state.velocity_ned_m_s == pytest.approx((0.4, 0.1, -0.2))
    assert state.attitude_rpy_rad == pytest.approx((0.0, 0.0, math.pi / 2))
    assert state.gyro_frd_rad_s == pytest.approx((0.0, 0.0, 0.3))
    # heading east: a northward acceleration is to the left of the bow; gravity reads up
    assert state.accel_body_m_s2 == pytest.approx((0.0, -1.0, -GRAVITY_M_S2), abs=1e-12)
    assert state.battery_voltage_v is None


def test_sensor_state_of_a_world_vehicle_at_rest(world: SimWorld) -> None:
    state = sensor_state(world.auv, 0.0)
    assert state.position_ned_m == pytest.approx(world.scenario.auv.start_ned)
    assert state.attitude_rpy_rad[2] == pytest.approx(world.scenario.auv.start_yaw_rad)
    assert state.accel_body_m_s2 == pytest.approx((0.0, 0.0, -GRAVITY_M_S2), abs=1e-9)
    assert 13.0 < state.battery_voltage_v < 17.0  # type: ignore[operator]


def test_bad_arguments_are_refused(world: SimWorld) -> None:
    with pytest.raises(ValueError):
        JsonBridge(world, vehicles=("rov",), ports=FREE)
    with pytest.raises(ValueError):
        JsonBridge(world, vehicles=("auv", "auv"), ports=FREE)
    with pytest.raises(ValueError):
        JsonBridge(world, ports=FREE, absent_after_s=0.0)


# ----------------------------------------------------------------------------- one vehicle


def test_forward_thrust_moves_the_sub_and_time_follows_the_frames(world: SimWorld) -> None:
    start = np.array(world.scenario.auv.start_ned)
    yaw = world.scenario.auv.start_yaw_rad
    with JsonBridge(world, vehicles=("auv",), ports=FREE) as bridge:
        assert bridge.port("auv") > 0
        sitl = FakeSitl(bridge.port("auv"), 400)
        try:
            stamps = []
            last = None
            for k in range(400):  # one second at 400 Hz, half forward thrust
                last = _frame(bridge, sitl, k, _sub_pwm(forward=0.5))
                assert last is not None, f"no reply to frame {k}"
                stamps.append(last.timestamp_s)
        finally:
            sitl.close()
        assert stamps == pytest.approx([(k + 1) / 400 for k in range(400)], abs=1e-9)
        assert bridge.world_time_s == pytest.approx(1.0)
        assert world.time_s == pytest.approx(1.0)
        moved = np.array(last.position_ned_m) - start  # type: ignore[union-attr]
        along = moved[0] * math.cos(yaw) + moved[1] * math.sin(yaw)
        across = -moved[0] * math.sin(yaw) + moved[1] * math.cos(yaw)
        assert along > 0.05 and abs(across) < 0.3 * along
        assert np.array(last.position_ned_m) == pytest.approx(world.auv.truth().position_ned)  # type: ignore[union-attr]
        assert world.auv.motor_outputs == pytest.approx(SUB_MOTORS.outputs(_sub_pwm(forward=0.5)), abs=1e-3)
        assert world.asv.motor_outputs == (0.0, 0.0)  # not bridged: its motors stay stopped
        assert bridge.status().links["auv"].counters.frames == 400


def test_a_resent_frame_gets_the_same_reply_and_a_restart_restarts_the_clock(world: SimWorld) -> None:
    with JsonBridge(world, vehicles=("auv",), ports=FREE) as bridge:
        sitl = FakeSitl(bridge.port("auv"), 400)
        try:
            sitl.send(0)
            bridge.poll(1.0)
            first = sitl.recv_raw()
            sitl.send(0)  # SITL resends when a reply is late
            bridge.poll(1.0)
            assert sitl.recv_raw() == first
            assert bridge.world_time_s == pytest.approx(0.0025)
            for k in (1, 2):
                assert _frame(bridge, sitl, k) is not None
            assert bridge.world_time_s == pytest.approx(0.0075)
            restarted = _frame(bridge, sitl, 0)  # SITL restarted: frame_count from 0 again
            assert restarted is not None and restarted.timestamp_s == pytest.approx(0.0025)
            assert bridge.world_time_s == pytest.approx(0.01)  # the world itself never goes back
            counters = bridge.status().links["auv"].counters
            assert (counters.duplicates, counters.resets, counters.frames) == (1, 1, 4)
        finally:
            sitl.close()


def test_malformed_datagrams_are_ignored(world: SimWorld) -> None:
    with JsonBridge(world, vehicles=("asv",), ports=FREE) as bridge:
        sitl = FakeSitl(bridge.port("asv"), 50)
        try:
            sitl.send_raw(b"not a servo packet")
            sitl.send(0, frame_rate_hz=0)
            bridge.poll(0.5)
            bridge.poll(0.05)
            assert sitl.recv_raw(0.1) is None
            assert bridge.status().links["asv"].counters.rejected == 2
            assert bridge.world_time_s == 0.0
            assert _frame(bridge, sitl, 0) is not None  # still serving
        finally:
            sitl.close()


# ----------------------------------------------------------------------------- two vehicles


def test_two_binaries_step_one_world_in_lockstep(world: SimWorld) -> None:
    clock = FakeClock()
    with JsonBridge(world, ports=FREE, absent_after_s=2.5, clock=clock) as bridge:
        sub, boat = FakeSitl(bridge.port("auv"), 400), FakeSitl(bridge.port("asv"), 50)
        try:
            # the sub alone: it is the only vehicle present, so it is answered at once
            assert _frame(bridge, sub, 0).timestamp_s == pytest.approx(0.0025)  # type: ignore[union-attr]
            # the boat joins at world time 0.0025; its 20 ms frame ends at 0.0225
            boat.send(0, [1700, 1500, 1700] + [1500] * 13)
            bridge.poll(1.0)
            assert boat.recv(0.05) is None
            for k in range(1, 8):  # sub frames ending at 0.005 .. 0.02 come back one by one
                assert _frame(bridge, sub, k).timestamp_s == pytest.approx((k + 1) / 400)  # type: ignore[union-attr]
                assert boat.recv(0.0) is None
            # the sub frame ending at 0.0225 releases both
            sub_reply = _frame(bridge, sub, 8)
            boat_reply = boat.recv(1.0)
            assert sub_reply is not None and sub_reply.timestamp_s == pytest.approx(9 / 400)
            assert boat_reply is not None and boat_reply.timestamp_s == pytest.approx(0.02)
            assert bridge.world_time_s == pytest.approx(0.0225)
            assert world.asv.motor_outputs == pytest.approx((0.4, 0.4))
            # the boat is computing: the sub's next frame waits for it
            assert _frame(bridge, sub, 9) is None
            assert bridge.world_time_s == pytest.approx(0.0225)
            assert bridge.status().links["auv"].waiting
            boat.send(1, [1700, 1500, 1700] + [1500] * 13)
            bridge.poll(1.0)
            assert sub.recv(1.0).timestamp_s == pytest.approx(10 / 400)  # type: ignore[union-attr]
            assert bridge.world_time_s == pytest.approx(0.025)
            for k in range(10, 17):
                assert _frame(bridge, sub, k) is not None
            assert boat.recv(1.0).timestamp_s == pytest.approx(0.04)  # type: ignore[union-attr]
            assert bridge.world_time_s == pytest.approx(0.0425)

            # the boat goes silent: after absent_after_s the sub runs on alone, boat motors stopped
            assert _frame(bridge, sub, 17) is None
            clock.now_s += 3.0
            bridge.poll(0.0)
            assert sub.recv(1.0).timestamp_s == pytest.approx(18 / 400)  # type: ignore[union-attr]
            links = bridge.status().links
            assert not links["asv"].present and links["asv"].counters.absences == 1
            assert world.asv.motor_outputs == (0.0, 0.0)
            for k in range(18, 30):
                assert _frame(bridge, sub, k) is not None
            world_before = bridge.world_time_s
            # it comes back: it joins at the current world time, its own clock goes on from 0.04
            boat.send(2, [1700, 1500, 1700] + [1500] * 13)
            bridge.poll(1.0)
            k = 30
            while (reply := boat.recv(0.0)) is None:
                assert _frame(bridge, sub, k) is not None
                k += 1
                assert k < 60
            assert reply.timestamp_s == pytest.approx(0.06)
            assert bridge.world_time_s == pytest.approx(world_before + 0.02)
            assert bridge.status().links["asv"].counters.joins == 2
        finally:
            sub.close()
            boat.close()


def test_the_bridge_thread_drives_the_boat_and_stops(world: SimWorld) -> None:
    scenario = world.scenario
    bridge = JsonBridge(world, vehicles=("asv",), ports=FREE)
    bridge.start()
    boat = FakeSitl(bridge.port("asv"), 50)
    try:
        yaw0 = scenario.asv.start_yaw_rad
        reply = None
        deadline = time.monotonic() + 10.0
        for k in range(150):  # 3 s: port thruster harder than starboard -> forward and turning right
            boat.send(k, [1800, 1500, 1650] + [1500] * 13)
            reply = boat.recv(1.0)
            assert reply is not None, f"no reply to frame {k}"
            assert time.monotonic() < deadline
        assert reply.timestamp_s == pytest.approx(3.0)
        moved = np.array(reply.position_ned_m) - np.array(scenario.asv.start_ned)
        assert moved[0] * math.cos(yaw0) + moved[1] * math.sin(yaw0) > 0.2
        turned = math.remainder(reply.attitude_rpy_rad[2] - yaw0, math.tau)  # type: ignore[index]
        assert turned > 0.05  # clockwise seen from above
    finally:
        boat.close()
        started = time.monotonic()
        bridge.close()
        assert time.monotonic() - started < 2.5
    assert bridge.failure is None
    assert bridge.poll(0.0) == 0  # closed: nothing more is served


def test_the_accelerometer_reading_matches_scipy_at_any_attitude() -> None:
    from scipy.spatial.transform import Rotation

    rpy = np.array([0.3, -0.5, 2.0])
    accel = np.array([0.7, -1.2, 0.4])
    truth = Truth(time_s=0.0, position_ned=np.zeros(3), velocity_ned=np.zeros(3), attitude_rpy_rad=rpy,
                  angular_rate_frd_rad_s=np.zeros(3), accel_ned_m_s2=accel)
    expected = Rotation.from_euler("ZYX", rpy[::-1]).inv().apply(accel - np.array([0.0, 0.0, GRAVITY_M_S2]))
    assert sensor_state(_StubVehicle(truth), 0.0).accel_body_m_s2 == pytest.approx(tuple(expected), abs=1e-12)
