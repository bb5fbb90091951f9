"""Start-up as the firmware does it (EKF start, alignment, GPS fix, origin), in simulated seconds."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from stepped_sim import SteppedSim

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight]

ACCEPTED, FAILED = mavutil.mavlink.MAV_RESULT_ACCEPTED, mavutil.mavlink.MAV_RESULT_FAILED
SUB_GUIDED, ROVER_GUIDED, ROVER_LOITER = 4, 15, 5
DISARM = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def _texts_since(sim: SteppedSim, vehicle: str, t0: float) -> list[str]:
    return [text for t, text in sim.texts(vehicle) if t >= t0]


def test_rov_arms_while_its_ekf_starts_as_ardusub_does_by_default() -> None:
    """ArduSub's default ARMING_CHECK (RC, voltage, battery) skips the AHRS check: real ArduSub
    4.7 SITL arms 3 s after boot, before EKF3 has started (differential step sub.boot.arm_too_early)."""
    with SteppedSim("open", fast_boot=False) as sim:
        sim.keep_gcs_alive()
        sim.run(1.0)
        assert sim.arm("auv") == ACCEPTED
        assert "Arming motors" in _texts_since(sim, "auv", 0.0)
        assert sim.first_text_time("auv", "EKF3 IMU0 initialised") is None


def test_rov_boots_like_ardusub_and_takes_guided_once_its_ekf_uses_the_dvl() -> None:
    # every arming check on (ARMING_CHECK 1), so that the AHRS's start-up stages show
    with SteppedSim("open", fast_boot=False, params={"auv": {"ARMING_CHECK": 1}}) as sim:
        sim.keep_gcs_alive()
        sim.run(0.5)
        sim.set_origin("auv")
        sim.run(1.0)
        t0 = sim.time_s
        assert sim.arm("auv") == FAILED
        assert "Arm: AHRS: EKF3 not started" in _texts_since(sim, "auv", t0)
        sim.run(4.0 - sim.time_s)
        t0 = sim.time_s
        assert sim.arm("auv") == FAILED  # started, not yet aligned
        assert "Arm: AHRS: EKF3 core 0 unhealthy" in _texts_since(sim, "auv", t0)
        sim.run(12.0 - sim.time_s)
        t0 = sim.time_s
        assert sim.set_mode("auv", SUB_GUIDED) == FAILED
        assert "Mode change failed: GUIDED requires position" in _texts_since(sim, "auv", t0)
        assert sim.run_until("auv", lambda m: m.get_type() == "STATUSTEXT" and "is using external nav data" in m.text, 15.0)
        stages = ["EKF3 IMU0 initialised", "AHRS: EKF3 active", "EKF3 IMU0 tilt alignment complete",
                  "EKF3 IMU0 MAG0 initial yaw alignment complete", "EKF3 IMU0 is using external nav data"]
        times = [sim.first_text_time("auv", s) for s in stages]
        assert None not in times and times == sorted(times), times
        assert times[0] == pytest.approx(3.0, abs=0.1) and times[3] == pytest.approx(9.0, abs=0.1)
        assert times[4] == pytest.approx(19.0, abs=0.2)  # 10 s of DVL data after the alignment
        assert sim.first_text_time("auv", "EKF3 IMU1 is using external nav data") is not None  # both EKF lanes
        assert sim.set_mode("auv", SUB_GUIDED) == ACCEPTED
        assert sim.arm("auv") == ACCEPTED
        report = sim.run_until("auv", lambda m: m.get_type() == "EKF_STATUS_REPORT", 2.0)
        assert report.flags & mavutil.mavlink.EKF_POS_HORIZ_ABS and not report.flags & mavutil.mavlink.EKF_CONST_POS_MODE


def test_boat_waits_for_its_gps_fix_then_for_its_ekf_to_use_gps() -> None:
    with SteppedSim("open", fast_boot=False) as sim:
        sim.keep_gcs_alive()
        early = sim.run_until("asv", lambda m: m.get_type() == "GPS_RAW_INT", 5.0)
        assert early.fix_type == 1 and early.lat == 0  # no fix yet
        sim.run(5.0 - sim.time_s)
        t0 = sim.time_s
        assert sim.arm("asv") == FAILED
        assert "Arm: GPS 1: Bad fix" in _texts_since(sim, "asv", t0)
        fix = sim.run_until("asv", lambda m: m.get_type() == "GPS_RAW_INT" and m.fix_type >= 3, 10.0)
        assert fix is not None and sim.time_s == pytest.approx(10.0, abs=1.1)
        sim.run(15.0 - sim.time_s)
        t0 = sim.time_s
        assert sim.arm("asv") == FAILED
        assert "Arm: AHRS: waiting for home" in _texts_since(sim, "asv", t0)
        # disarmed, Rover's Mode::enter skips the position check: GUIDED is taken (real ArduRover
        # 4.7 SITL takes it 7 s after boot), LOITER is not (it needs a location to stop at)
        assert sim.set_mode("asv", ROVER_LOITER) == FAILED
        assert sim.set_mode("asv", ROVER_GUIDED) == ACCEPTED
        origin = sim.run_until("asv", lambda m: m.get_type() == "GPS_GLOBAL_ORIGIN", 20.0)
        assert origin is not None
        assert sim.first_text_time("asv", "GPS 1: detected as u-blox") == pytest.approx(1.0, abs=0.1)
        assert sim.first_text_time("asv", "EKF3 IMU0 is using GPS") == pytest.approx(30.0, abs=0.2)
        assert sim.set_mode("asv", ROVER_GUIDED) == ACCEPTED
        assert sim.arm("asv") == ACCEPTED


def test_fast_boot_makes_both_vehicles_ready_within_a_second() -> None:
    with SteppedSim("open", fast_boot=True) as sim:
        sim.keep_gcs_alive()
        sim.set_origin("auv")
        ready: dict[str, float] = {}
        while sim.time_s < 3.0 and len(ready) < 2:
            sim.run(0.1)
            for vehicle, mode in (("auv", SUB_GUIDED), ("asv", ROVER_GUIDED)):
                if vehicle not in ready and sim.set_mode(vehicle, mode) == ACCEPTED and sim.arm(vehicle) == ACCEPTED:
                    ready[vehicle] = sim.time_s
        assert set(ready) == {"auv", "asv"} and max(ready.values()) <= 1.5, ready
        assert sim.command("auv", DISARM, 0).result == ACCEPTED
