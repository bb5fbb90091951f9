"""The state/event stream: JSON dicts as the run log documents them, a bus that never blocks."""

import json
import threading
import time

import numpy as np

from mission.events import EventBus, Kinematics, MissionEvent, MissionSnapshot, MissionState, TetherSnapshot, VehicleSnapshot

CONTRACT_KEYS = {"log_time_s", "vehicle_time_s", "plan_id", "plan_time_s", "plan_duration_s", "clock_rate", "state", "reason",
                 "waypoint_index", "waypoint_count", "skew_s", "replans", "vehicles", "tether"}
VEHICLE_KEYS = {"estimate", "autopilot", "setpoint", "plan", "deviation_ned_m", "progress_s", "link", "mode", "armed", "battery_pct",
                "battery_v", "gps_fix", "dvl_lock", "depth_m", "ekf_ok", "check"}


def snapshot(i=0):
    k = Kinematics(np.array([1.0, 2.0, 3.0]), np.zeros(3), 0.5)
    v = VehicleSnapshot(estimate=k, autopilot=k, setpoint=k, plan=k, deviation_ned_m=np.zeros(3), progress_s=1.0, mode="GUIDED", armed=True)
    tether = TetherSnapshot(7.0, 9.0, 7 / 9, 2.0, 0.5, np.zeros((4, 3)))
    return MissionSnapshot(float(i), 10.0, 0, 1.0, 40.0, 1.0, MissionState.RUNNING, "", 1, 20, 0.1, 0, {"asv": v, "auv": v}, tether)


def test_snapshot_dict_has_the_documented_keys_and_is_json():
    d = json.loads(json.dumps(snapshot().to_dict()))
    assert set(d) == CONTRACT_KEYS and set(d["vehicles"]["asv"]) == VEHICLE_KEYS
    assert d["state"] == "running" and d["vehicles"]["auv"]["estimate"]["position_ned"] == [1.0, 2.0, 3.0]
    assert len(d["tether"]["points_ned"]) == 4


def test_event_dict():
    d = json.loads(json.dumps(MissionEvent(1.0, "failsafe", "link lost", "critical", "auv", 12.0, {"action": "hold"}).to_dict()))
    assert d == {"log_time_s": 1.0, "vehicle_time_s": 12.0, "kind": "failsafe", "level": "critical", "vehicle": "auv",
                 "text": "link lost", "data": {"action": "hold"}}


def test_a_slow_subscriber_drops_its_oldest_and_never_blocks_the_publisher():
    bus = EventBus()
    release = threading.Event()
    seen, fast_seen = [], []
    slow = bus.subscribe("slow", on_snapshot=lambda s: (release.wait(5), seen.append(s.log_time_s)), maxlen=10)
    bus.subscribe("fast", on_snapshot=lambda s: fast_seen.append(s.log_time_s))
    started = time.monotonic()
    for i in range(500):
        bus.publish_snapshot(snapshot(i))
    assert time.monotonic() - started < 1.0, "publishing waited on a subscriber"
    release.set()
    bus.close()
    assert slow.dropped >= 480 and seen[-1] == 499.0
    assert fast_seen == [float(i) for i in range(500)]


def test_a_failing_subscriber_is_counted_and_the_others_go_on():
    bus = EventBus()
    got = []
    bad = bus.subscribe("bad", on_event=lambda e: 1 / 0)
    bus.subscribe("good", on_event=lambda e: got.append(e.text))
    bus.publish_event(MissionEvent(0.0, "info", "hello"))
    bus.close()
    assert got == ["hello"] and bad.failures == 1
