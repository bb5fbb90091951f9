"""Roll and pitch: the BlueROV2 under thrust and its restoring moment, the boat in waves, seen
over MAVLink (ATTITUDE, the IMU, SIM_STATE) and by the DVL."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink import mavutil

from sitl.physics.body import ned_to_frd
from stepped_sim import SYSIDS, SteppedSim

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight]

SUB_MANUAL, SUB_STABILIZE = 19, 0
G = 9.80665


def _sticks(sim: SteppedSim, x: int, y: int) -> None:
    """MANUAL_CONTROL to the ROV every 0.1 s of simulated time (and GCS heartbeats)."""
    state = {"next": 0.0}

    def hook(now_s: float) -> None:
        if now_s >= state["next"]:
            state["next"] = now_s + 0.1
            conn = sim.client["auv"]
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            conn.mav.manual_control_send(SYSIDS["auv"], x, y, 500, 0, 0)

    sim.on_tick.append(hook)


def _attitudes(sim: SteppedSim, vehicle: str, since_s: float) -> np.ndarray:
    return np.array([(m.roll, m.pitch) for t, m in sim.received[vehicle] if t >= since_s and m.get_type() == "ATTITUDE"])


def test_rov_pitches_nose_up_under_surge_and_the_imu_feels_the_tilt() -> None:
    with SteppedSim("open", fast_boot=True) as sim:
        _sticks(sim, 1000, 0)  # full forward (ArduSub's pilot gain halves it)
        sim.set_origin("auv")
        sim.run(0.5)
        assert sim.arm("auv") == 0  # ArduSub boots in MANUAL
        sim.run(4.0)
        att = sim.last("auv", "ATTITUDE")
        state = sim.last("auv", "SIM_STATE")
        imu = sim.last("auv", "SCALED_IMU2")
        assert math.degrees(att.pitch) > 1.5, "forward thrust below the centre of gravity pitches the nose up"
        assert att.pitch == pytest.approx(state.pitch, abs=0.02)  # the autopilot reports the hull's attitude
        # At a steady cruise the accelerometer's x reads gravity tipped by the pitch (mG).
        assert imu.xacc / 1000.0 * G == pytest.approx(G * math.sin(att.pitch), abs=0.15)
        dvl = sim.runner.world.auv.sensors().dvl
        assert dvl is not None and dvl.valid
        # The DVL measures in the tilted body axes: with the nose up, part of the forward speed
        # shows as "down" (here nearly cancelled by the slow rise of the buoyant hull).
        expected = ned_to_frd(state.roll, state.pitch, state.yaw, state.vn, state.ve, state.vd)
        level = ned_to_frd(0.0, 0.0, state.yaw, state.vn, state.ve, state.vd)
        assert dvl.velocity_frd == pytest.approx(expected, abs=0.03)
        assert abs(expected[2] - level[2]) > 0.05  # the tilt is visible, not a rounding


def test_rov_rolls_under_sway_in_manual_and_is_levelled_in_stabilize() -> None:
    rolls = {}
    for mode in (SUB_MANUAL, SUB_STABILIZE):
        with SteppedSim("open", fast_boot=True) as sim:
            _sticks(sim, 0, 1000)  # full right
            sim.set_origin("auv")
            sim.run(0.5)
            sim.set_mode("auv", mode)
            assert sim.arm("auv") == 0
            t0 = sim.time_s + 2.0
            sim.run(5.0)
            rolls[mode] = float(np.abs(_attitudes(sim, "auv", t0)[:, 0]).mean())
    assert math.degrees(rolls[SUB_MANUAL]) > 3.0
    assert rolls[SUB_STABILIZE] < 0.5 * rolls[SUB_MANUAL]  # motors 5 and 6 level the hull


def test_the_boat_rolls_pitches_and_heaves_with_the_sea_state() -> None:
    spread = {}
    for sea_state in (0, 3):
        with SteppedSim("open", fast_boot=True, sea_state=sea_state, seed=7) as sim:
            sim.run(30.0)
            att = _attitudes(sim, "asv", 5.0)
            alts = np.array([m.alt for t, m in sim.received["asv"] if t >= 5.0 and m.get_type() == "SIM_STATE"])
            gyro = np.array([(m.xgyro, m.ygyro) for t, m in sim.received["asv"] if t >= 5.0 and m.get_type() == "SCALED_IMU2"])
            spread[sea_state] = (np.degrees(att.std(axis=0)), alts.std(), np.abs(gyro).mean())
    calm, rough = spread[0], spread[3]
    assert calm[0].max() < 0.05 and calm[1] < 0.01  # flat water: level, no heave
    assert rough[0].max() > 1.0 and rough[0].min() > 0.2  # both roll and pitch move, degrees
    assert 0.1 < rough[1] < 0.5  # heave standard deviation near Hs / 4 = 0.22 m for sea state 3
    assert rough[2] > 5 * max(calm[2], 1.0)  # the gyros see the rocking (mrad/s)
