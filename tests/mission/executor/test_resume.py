"""What ``--resume`` reads from a run log: the plan being flown, where it stood, the connections,
the vehicles' clocks and the ROV's registration; and what it refuses."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.support.flight_harness import planned
from logs.recorder import RunRecorder
from mission.executor.resume import ResumeError, ResumePoint

PLAN = planned("open", "asv")
OFFSET = np.array([1.5, -2.0, 0.25])  # plan = ROV EKF + OFFSET
T0_NS = 1_765_780_000 * 10**9


def _write(path, *, states=60, last_state="running", replanned=True):
    rec = RunRecorder.open(path, metadata={"asv": "tcp:127.0.0.1:5770", "auv": "tcp:127.0.0.1:5760", "gcs_system_id": 255})
    rec.write_plan(PLAN.raw, T0_NS, plan_id=0)
    if replanned:
        rec.write_plan(PLAN.raw, T0_NS + 1, plan_id=1)
    mav = mavlink2.MAVLink(None, 1, 1)
    for i in range(states):
        ns = T0_NS + 10**9 + i * 100_000_000
        local = np.array([0.1 * i, 0.0, 2.0])
        msg = mavlink2.MAVLink_local_position_ned_message(100_000 + 100 * i, *local, 1.0, 0.0, 0.0)
        raw = msg.pack(mav)
        rec.write_mavlink("auv", "rx", raw, ns, msg=msg)
        plan_p = (local + OFFSET).tolist()
        state = last_state if i == states - 1 else "running"
        rec.write_state({"log_time_s": (ns + 1000) / 1e9, "vehicle_time_s": 100.0 + 0.1 * i, "plan_id": 1 if replanned else 0,
                         "plan_time_s": 0.1 * i, "state": state, "reason": "",
                         "vehicles": {"auv": {"autopilot": {"position_ned": plan_p}, "estimate": {"position_ned": plan_p}},
                                      "asv": {"autopilot": None, "estimate": {"position_ned": [0.0, 0.1 * i, 0.0]}}}},
                        ns + 1000)
    rec.close()


def test_the_log_gives_plan_state_connections_clocks_and_the_rovs_registration(tmp_path):
    log = tmp_path / "run.mcap"
    _write(log)
    point = ResumePoint.from_log(log)
    assert point.plan_id == 1 and point.state == "running" and point.plan_time_s == pytest.approx(5.9)
    assert point.endpoints == {"asv": "tcp:127.0.0.1:5770", "auv": "tcp:127.0.0.1:5760"} and point.gcs_system_id == 255
    assert np.allclose(point.rov_frame.offset_ned, OFFSET) and point.rov_frame.how == "log"
    assert point.vehicle_time_s["auv"] == pytest.approx(100.0 + 5.9)
    assert np.allclose(point.estimates["asv"], [0.0, 5.9, 0.0])
    assert len(point.plan.t_s) == len(PLAN.t_s)


def test_a_log_cut_short_by_a_kill_is_still_resumed_from(tmp_path):
    log = tmp_path / "run.mcap"
    _write(log)
    data = log.read_bytes()
    log.write_bytes(data[: int(len(data) * 0.8)])  # the summary and the last chunk's end are gone
    point = ResumePoint.from_log(log)
    assert point.state == "running" and np.allclose(point.rov_frame.offset_ned, OFFSET)


def test_a_completed_mission_or_a_log_without_state_is_refused_with_the_reason(tmp_path):
    done = tmp_path / "done.mcap"
    _write(done, last_state="done")
    with pytest.raises(ResumeError, match="completed: there is nothing to resume"):
        ResumePoint.from_log(done)
    empty = tmp_path / "empty.mcap"
    _write(empty, states=0)
    with pytest.raises(ResumeError, match="executor never started"):
        ResumePoint.from_log(empty)
