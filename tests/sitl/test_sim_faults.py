"""Faults on demand, each reported and handled as ArduSub / ArduRover do, seen over MAVLink."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink import mavutil

from sitl.faults import parse_fault
from stepped_sim import SYSIDS, SteppedSim

pytestmark = [pytest.mark.timeout(180), pytest.mark.flight]

SUB_GUIDED, SUB_SURFACE, SUB_MANUAL = 4, 9, 19
ROVER_GUIDED, ROVER_HOLD, ROVER_MANUAL = 15, 4, 0
CRITICAL = mavutil.mavlink.MAV_STATE_CRITICAL


def _is_hb(vehicle: str, **fields):
    return lambda m: (m.get_type() == "HEARTBEAT" and m.get_srcSystem() == SYSIDS[vehicle]
                      and all(getattr(m, k) == v for k, v in fields.items()))  # fmt: skip


def _text_after(sim: SteppedSim, vehicle: str, text: str, t0: float = 0.0) -> float | None:
    return next((t for t, s in sim.texts(vehicle) if t >= t0 and text in s), None)


def _depth(sim: SteppedSim) -> float:
    return float(sim.runner.world.auv.truth().position_ned[2])


# ---------------------------------------------------------------------------- leak


def test_leak_is_reported_and_surfaces_the_rov_when_fs_leak_enable_is_2() -> None:
    with SteppedSim("open", fast_boot=True, faults=("auv:leak@4",), params={"auv": {"FS_LEAK_ENABLE": 2}}) as sim:
        sim.keep_gcs_alive()
        sim.ready("auv", SUB_GUIDED)
        depth0 = _depth(sim)
        assert sim.run_until("auv", _is_hb("auv", custom_mode=SUB_SURFACE), 5.0) is not None
        leak_s = _text_after(sim, "auv", "Leak Detected")
        assert leak_s == pytest.approx(4.0, abs=0.1)
        sim.run(5.0)
        assert sim.heartbeat_mode("auv")[2] == CRITICAL
        assert _depth(sim) < depth0 - 1.0  # SURFACE climbs
        assert [e.what for e in sim.runner.faults.events] == ["start"]


def test_leak_with_the_default_fs_leak_enable_only_warns_every_20_s() -> None:
    with SteppedSim("open", fast_boot=True, faults=("leak@2",)) as sim:
        sim.keep_gcs_alive()
        sim.ready("auv", SUB_GUIDED)
        sim.run(45.0)
        times = [t for t, s in sim.texts("auv") if s == "Leak Detected"]
        assert len(times) == 3 and np.diff(times) == pytest.approx([20.0, 20.0], abs=0.1)
        assert sim.heartbeat_mode("auv")[:2] == (SUB_GUIDED, True)


# ---------------------------------------------------------------------------- battery


def test_battery_low_then_critical_failsafes_of_ardusub_surface_then_disarm() -> None:
    params = {"auv": {"BATT_LOW_VOLT": 14.5, "BATT_CRT_VOLT": 13.6, "BATT_FS_LOW_ACT": 3, "BATT_FS_CRT_ACT": 2, "BATT_LOW_TIMER": 2}}
    with SteppedSim("open", fast_boot=True, params=params, faults=("battery:charge=20%@3", "battery:charge=5%@10")) as sim:
        sim.keep_gcs_alive()
        sim.ready("auv", SUB_GUIDED)
        assert sim.run_until("auv", _is_hb("auv", custom_mode=SUB_SURFACE), 6.0) is not None
        low_s = _text_after(sim, "auv", "Battery 1 is low")
        assert low_s == pytest.approx(5.0, abs=0.3)  # 13.9 V < 14.5 V for BATT_LOW_TIMER 2 s (checked at 10 Hz)
        volts = float(next(s for t, s in sim.texts("auv") if "is low" in s).split()[4].rstrip("V"))
        assert 13.5 < volts < 14.5
        sim.run(8.0)
        assert _text_after(sim, "auv", "Battery 1 is critical") == pytest.approx(12.0, abs=0.3)
        assert _text_after(sim, "auv", "Disarming motors", low_s) is not None
        assert sim.heartbeat_mode("auv")[1] is False


def test_battery_low_failsafe_of_ardurover_holds_the_boat() -> None:
    params = {"asv": {"BATT_LOW_VOLT": 14.5, "BATT_FS_LOW_ACT": 2, "BATT_LOW_TIMER": 1}}
    with SteppedSim("open", fast_boot=True, params=params, faults=("asv:battery:charge=15%@3",)) as sim:
        sim.keep_gcs_alive()
        sim.ready("asv", ROVER_GUIDED)
        assert sim.run_until("asv", _is_hb("asv", custom_mode=ROVER_HOLD), 5.0) is not None
        assert _text_after(sim, "asv", "Battery 1 is low") == pytest.approx(4.0, abs=0.3)


def test_battery_drain_fault_empties_the_pack_faster_than_its_current_says() -> None:
    remaining = {}
    for faults in ((), ("battery:drain=300x",)):
        with SteppedSim("open", fast_boot=True, faults=faults) as sim:
            sim.run(20.0)
            status = sim.last("auv", "BATTERY_STATUS")
            remaining[faults] = (status.battery_remaining, status.current_consumed)
    healthy, failing = remaining[()], remaining[("battery:drain=300x",)]
    assert healthy[0] >= 99 and failing[0] < 90
    assert failing[1] == pytest.approx(healthy[1], abs=2)  # the current sensor sees nothing unusual
    assert parse_fault("battery:drain=3x").drain_factor == 3.0


# ---------------------------------------------------------------------------- DVL


def test_dvl_dropout_the_ekf_coasts_stops_aiding_and_resumes() -> None:
    with SteppedSim("open", fast_boot=True, faults=("dvl-dropout@5+20",)) as sim:
        sim.keep_gcs_alive()
        sim.ready("auv", SUB_GUIDED)
        sim.run(35.0 - sim.time_s)
        stopped = _text_after(sim, "auv", "EKF3 IMU0 stopped aiding")
        assert stopped == pytest.approx(15.0, abs=0.2)  # dead_reckon_s (10 s) after the DVL went quiet
        resumed = _text_after(sim, "auv", "EKF3 IMU0 is using external nav data", 20.0)
        assert resumed is not None and 25.0 <= resumed < 26.0
        reports = [(t, m) for t, m in sim.received["auv"] if m.get_type() == "EKF_STATUS_REPORT"]
        coasting = [m.velocity_variance for t, m in reports if 6.0 <= t <= 14.5]
        assert coasting == sorted(coasting) and coasting[-1] > 0.8  # the test ratio grows while coasting
        const_pos = [bool(m.flags & mavutil.mavlink.EKF_CONST_POS_MODE) for t, m in reports if 16 <= t <= 24]
        assert const_pos and all(const_pos)
        assert not any(m.flags & mavutil.mavlink.EKF_CONST_POS_MODE for t, m in reports if t > 27)
        assert sim.runner.world.auv.sensors().dvl is not None


def test_dvl_dropout_with_fs_ekf_action_2_disarms_on_ekf_bad() -> None:
    params = {"auv": {"FS_EKF_ACTION": 2}}
    with SteppedSim("open", fast_boot=True, params=params, faults=("dvl-dropout@5",)) as sim:
        sim.keep_gcs_alive()
        sim.ready("auv", SUB_GUIDED)
        sim.run(18.0 - sim.time_s)
        bad = _text_after(sim, "auv", "EKF bad")
        assert bad is not None and 12.0 < bad < 15.5  # test ratio over 0.8 for 2 s while coasting
        assert _text_after(sim, "auv", "Disarming motors", bad - 0.1) is not None
        assert sim.heartbeat_mode("auv")[1] is False


def test_without_bottom_lock_the_rov_drifts_where_it_believes_it_holds() -> None:
    """With estimation error on, losing bottom lock makes the belief and the truth part ways."""

    def drift(faults: tuple[str, ...]) -> float:
        with SteppedSim("open", fast_boot=True, faults=faults, estimation_error="realistic", seed=2,
                        current_ned=(0.1, 0.05, 0.0)) as sim:  # fmt: skip
            sim.keep_gcs_alive()
            sim.ready("auv", SUB_GUIDED)
            local0 = sim.last("auv", "LOCAL_POSITION_NED")
            hold = (local0.x, local0.y, local0.z)
            mask = 0b0000_1101_1111_1000
            sim.client["auv"].mav.set_position_target_local_ned_send(0, 1, 1, 1, mask, *hold, 0, 0, 0, 0, 0, 0, 0, 0)
            true0 = sim.runner.world.auv.truth().position_ned.copy()
            sim.run(40.0)
            local = sim.last("auv", "LOCAL_POSITION_NED")
            believed_move = math.dist((local.x, local.y), hold[:2])
            true_move = float(np.linalg.norm((sim.runner.world.auv.truth().position_ned - true0)[:2]))
            return true_move - believed_move

    with_lock = drift(())
    without = drift(("dvl-no-lock@3",))
    assert with_lock < 0.2  # the ROV holds its spot against the current
    assert without > 1.0  # 30 s after the EKF stopped aiding it believes it holds, and drifts


def test_the_a50_goes_silent_during_a_dvl_dropout() -> None:
    import json
    import socket

    from sitl.dvl_a50 import DvlA50Server

    server = DvlA50Server("127.0.0.1", 0, epoch_offset_s=0.0)
    with SteppedSim("open", fast_boot=True, dvl=server, faults=("dvl-dropout@3+4",)) as sim:
        host, port = server.address
        sock = socket.create_connection((host, port), timeout=5)
        sock.setblocking(False)
        buffer = b""
        arrivals: list[float] = []
        while sim.time_s < 10.0:
            sim.tick()
            try:
                buffer += sock.recv(65536)
            except BlockingIOError:
                pass
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                if json.loads(line).get("type") == "velocity":
                    arrivals.append(sim.time_s)
        sock.close()
    assert any(t < 3.0 for t in arrivals) and any(t > 7.0 for t in arrivals)
    assert not [t for t in arrivals if 3.1 < t < 6.9]


# ---------------------------------------------------------------------------- GPS


def test_gps_loss_the_boat_holds_on_its_ekf_failsafe_and_recovers() -> None:
    with SteppedSim("open", fast_boot=True, faults=("gps-loss@5+20",)) as sim:
        sim.keep_gcs_alive()
        sim.ready("asv", ROVER_GUIDED)
        sim.run(6.0 - sim.time_s)
        assert sim.last("asv", "GPS_RAW_INT").fix_type == 1
        assert sim.run_until("asv", _is_hb("asv", custom_mode=ROVER_HOLD), 12.0) is not None
        variance = _text_after(sim, "asv", "EKF variance")  # test ratios over FS_EKF_THRESH for 1 s
        assert variance is not None and 13.0 < variance < 16.5
        assert _text_after(sim, "asv", "EKF failsafe") is not None
        sim.run(30.0 - sim.time_s)
        # The last fix came at 5.0 s (5 Hz): the EKF dead-reckons for dead_reckon_s, 10 s.
        assert _text_after(sim, "asv", "EKF3 IMU0 stopped aiding") == pytest.approx(15.2, abs=0.1)
        assert sim.last("asv", "GPS_RAW_INT").fix_type >= 3
        cleared = _text_after(sim, "asv", "EKF failsafe cleared")
        assert cleared is not None and 25.0 < cleared < 28.0
        assert sim.heartbeat_mode("asv")[0] == ROVER_HOLD  # ArduRover stays in HOLD after recovery


# ---------------------------------------------------------------------------- thrusters


def test_a_dead_thruster_slows_and_turns_the_rov_without_any_report() -> None:
    result = {}
    for faults in ((), ("thruster:1@0",)):
        with SteppedSim("open", fast_boot=True, faults=faults) as sim:
            state = {"next": 0.0}

            def sticks(now_s: float, sim: SteppedSim = sim) -> None:
                if now_s >= state["next"]:
                    state["next"] = now_s + 0.1
                    sim.client["auv"].mav.heartbeat_send(6, 8, 0, 0, 0)
                    sim.client["auv"].mav.manual_control_send(1, 600, 0, 500, 0, 0)  # forward, MANUAL

            sim.on_tick.append(sticks)
            sim.set_origin("auv")
            sim.run(0.5)
            assert sim.arm("auv") == 0
            t0 = sim.time_s
            sim.run(6.0)
            states = [m for t, m in sim.received["auv"] if t > t0 + 2.0 and m.get_type() == "SIM_STATE"]
            speed = np.mean([math.hypot(m.vn, m.ve) for m in states])
            yaw_rate = abs(np.mean([m.zgyro for m in states]))
            result[faults] = (speed, yaw_rate, [s for _t, s in sim.texts("auv")])
    healthy, broken = result[()], result[("thruster:1@0",)]
    assert broken[0] < 0.92 * healthy[0]  # one of the four horizontal thrusters lost
    assert broken[1] > 5 * max(healthy[1], 0.01)  # the three good thrusters push it round
    assert broken[2] == healthy[2]  # not one STATUSTEXT more: neither firmware can see a motor fail


def test_a_dead_boat_thruster_turns_the_boat() -> None:
    with SteppedSim("open", fast_boot=True, faults=("asv:thruster:2",)) as sim:
        state = {"next": 0.0}

        def sticks(now_s: float) -> None:
            if now_s >= state["next"]:
                state["next"] = now_s + 0.1
                sim.client["asv"].mav.heartbeat_send(6, 8, 0, 0, 0)
                sim.client["asv"].mav.manual_control_send(2, 0, 0, 600, 0, 0)  # throttle, no steering

        sim.on_tick.append(sticks)
        sim.run(1.0)
        assert sim.arm("asv") == 0  # MANUAL after INITIALISING
        sim.run(5.0)
        assert math.degrees(abs(sim.last("asv", "SIM_STATE").zgyro)) > 10.0  # only the left motor pushes


# ---------------------------------------------------------------------------- EKF failsafe


def test_ekf_variance_fault_on_ardusub_warns_and_with_action_2_disarms() -> None:
    for action, disarmed in ((1, False), (2, True)):
        with SteppedSim("open", fast_boot=True, params={"auv": {"FS_EKF_ACTION": action}}, faults=("ekf-variance@3+10",)) as sim:
            sim.keep_gcs_alive()
            sim.ready("auv", SUB_GUIDED)
            sim.run(8.0 - sim.time_s)
            assert _text_after(sim, "auv", "EKF bad") == pytest.approx(5.0, abs=0.15)  # 2 s over FS_EKF_THRESH
            report = sim.last("auv", "EKF_STATUS_REPORT")
            assert report.compass_variance > 0.8 and report.velocity_variance > 0.8
            assert sim.heartbeat_mode("auv")[1] is (not disarmed)


def test_ekf_variance_fault_on_ardurover_holds_and_clears() -> None:
    with SteppedSim("open", fast_boot=True, faults=("asv:ekf-variance@3+5",)) as sim:
        sim.keep_gcs_alive()
        sim.ready("asv", ROVER_GUIDED)
        assert sim.run_until("asv", _is_hb("asv", custom_mode=ROVER_HOLD), 5.0) is not None
        assert _text_after(sim, "asv", "EKF variance") == pytest.approx(4.0, abs=0.2)
        assert _text_after(sim, "asv", "EKF failsafe") is not None
        sim.run(12.0 - sim.time_s)
        assert _text_after(sim, "asv", "EKF failsafe cleared") == pytest.approx(9.0, abs=0.3)


# ---------------------------------------------------------------------------- links


def test_link_drop_silences_both_ways_and_ardusub_gcs_failsafe_disarms() -> None:
    params = {"auv": {"FS_PILOT_INPUT": 0}}  # else the 3 s pilot-input failsafe disarms first
    with SteppedSim("open", fast_boot=True, tcp=True, params=params, faults=("auv:link-drop@5+8",)) as sim:
        sim.keep_gcs_alive()
        sim.ready("auv", SUB_GUIDED)
        sim.run(16.0 - sim.time_s)
        times = [t for t, _m in sim.received["auv"]]
        assert not [t for t in times if 5.05 < t < 12.95], "nothing may arrive while the link is dropped"
        assert [t for t in times if t > 13.0], "traffic resumes on the same TCP connection"
        assert sim.heartbeat_mode("auv")[1] is False  # FS_GCS_ENABLE 2: no GCS heartbeat for 5 s
        assert _text_after(sim, "auv", "GCS Failsafe Cleared", 13.0) is not None
        assert sim.heartbeat_mode("asv")[0] is not None and [t for t, _m in sim.received["asv"] if 6 < t < 12]


def test_link_close_disconnects_tcp_clients_and_reopens_the_same_port() -> None:
    import socket

    with SteppedSim("open", fast_boot=True, tcp=True, faults=("auv:link-close@3+4",)) as sim:
        port = sim.runner.endpoints["auv"][0].port
        sim.run(3.5)
        closed = socket.socket()
        assert closed.connect_ex(("127.0.0.1", port)) != 0, "nobody listens while the link is closed"
        closed.close()
        with pytest.raises(OSError):
            for _ in range(5):  # the old connection was closed by the simulator
                sim.client["auv"].port.send(b"\xfd")
                sim.run(0.1)
                if not sim.client["auv"].port.recv(1):
                    raise ConnectionResetError("EOF")
        sim.run(7.5 - sim.time_s)
        again = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, autoreconnect=False)
        try:
            got = None
            for _ in range(200):
                sim.tick()
                got = again.recv_match(type="HEARTBEAT", blocking=False)
                if got is not None:
                    break
            assert got is not None and got.get_srcSystem() == 1
        finally:
            again.close()
        assert [e.what for e in sim.runner.faults.events] == ["start", "end"]
