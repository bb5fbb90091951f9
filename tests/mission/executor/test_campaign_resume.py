"""The fault campaign: the executor killed with SIGKILL mid-mission, then ``coralguide run --resume``.

``coralguide run`` flies a plan on the simulator as a process of its own and is killed mid-plan.
Two watchers on the simulator's ports (a second station, system 254, so the vehicles' GCS failsafe
does not count it) see the vehicles' own failsafes put both in a safe state within their timeouts:
the ROV's pilot-input failsafe disarms it (FS_PILOT_TIMEOUT 3 s), the boat's GCS failsafe holds it
(FS_GCS_ENABLE 1, FS_ACTION 2: FS_GCS_TIMEOUT 5 s + FS_TIMEOUT 1.5 s; it had stopped already, as
ArduRover drops a GUIDED target after 3 s). The log is readable up to the last second.
``coralguide run --resume run.mcap`` then reattaches (the connections are the log's),
re-registers the ROV from the log, replans from where both are and finishes: both vehicles end at
their goals by the simulator's truth.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import orjson
import pytest

from tests.support.campaign import SPEEDUP, record
from coralguide.planfile import save_plan
from tests.support.flight_harness import planned, simulator
from hardware.ardurover import ArduRoverAdapter
from hardware.frames import GeoPoint
from hardware.link import LinkOptions, MavlinkLink
from logs.analysis import analyze
from logs.reader import LogReader
from logs.rundata import load_mcap
from logs.topics import STATE_TOPIC

pytestmark = [pytest.mark.timeout(420), pytest.mark.flight, pytest.mark.wall_clock]
ORIGIN = GeoPoint(56.55, 2.25, 0.0)
BOAT_FAILSAFE = {"FS_GCS_ENABLE": 1, "FS_ACTION": 2}
ROVER_HOLD = 4


def _run(*args: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "coralguide.cli", "run", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def _running_for(log, plan_s: float) -> bool:
    """True once the (growing) run log has a /mission/state running at ``plan_s`` or later."""
    if not log.exists():
        return False
    try:
        with LogReader(log) as reader:
            for message in reader.messages([STATE_TOPIC]):
                state = orjson.loads(message.data)
                if state.get("state") == "running" and (state.get("plan_time_s") or 0) >= plan_s:
                    return True
    except Exception:  # noqa: BLE001 - a file being written may end anywhere
        return False
    return False


class _Watcher:
    """What a vehicle does, on its own clock, seen from a second station."""

    def __init__(self, url: str, name: str) -> None:
        self.link = MavlinkLink(url, name=name, options=LinkOptions(gcs_system_id=254)).start()
        self.beats: list[tuple[float | None, int, bool]] = []  # (vehicle s, custom mode, armed)
        self.texts: list[tuple[float | None, str]] = []
        self.link.subscribe("HEARTBEAT", callback=self._beat, maxlen=0)
        ArduRoverAdapter(self.link, plan_origin=ORIGIN, name=name).on_statustext(lambda t: self.texts.append((self.link.clock.now_s(), t.text)))

    def _beat(self, msg, _wall) -> None:
        if msg.get_srcComponent() == 1:
            self.beats.append((self.link.clock.now_s(), int(msg.custom_mode), bool(msg.base_mode & 128)))

    def first(self, after_s: float, *, armed: bool | None = None, mode: int | None = None) -> float | None:
        for t, m, a in list(self.beats):
            if t is not None and t >= after_s and (armed is None or a == armed) and (mode is None or m == mode):
                return t
        return None


def test_executor_killed_mid_mission_then_resumed_from_its_log(tmp_path):
    data = planned("open", "asv")
    plan_path = tmp_path / "open.plan.json"
    save_plan(data.raw, plan_path)
    log, resumed_log = tmp_path / "run.mcap", tmp_path / "resumed.mcap"
    with simulator("open", speedup=SPEEDUP, params={"asv": BOAT_FAILSAFE}, max_wall_s=400) as sim:
        urls = {"asv": sim.endpoints.asv, "auv": sim.endpoints.auv}
        watchers = {v: _Watcher(urls[v], f"watch-{v}") for v in urls}
        try:
            proc = _run(str(plan_path), "--asv", urls["asv"], "--auv", urls["auv"], "--yes", "--log", str(log), "--on-done", "hold")
            deadline = time.monotonic() + 150
            while not _running_for(log, 8.0) and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.3)
            if proc.poll() is not None or not _running_for(log, 8.0):
                proc.kill()
                out, err = proc.communicate(timeout=30)
                raise AssertionError(f"the mission never ran 8 s of its plan: {out[-1500:]} {err[-1500:]}")
            killed_unix = time.time()
            killed = {v: w.link.clock.now_s() for v, w in watchers.items()}
            os.kill(proc.pid, signal.SIGKILL)
            proc.communicate(timeout=30)
            deadline = time.monotonic() + 10.0 / SPEEDUP * 10 + 20
            while time.monotonic() < deadline and not (watchers["auv"].first(killed["auv"], armed=False)
                                                        and watchers["asv"].first(killed["asv"], mode=ROVER_HOLD)):
                time.sleep(0.05)
            rov_safe = watchers["auv"].first(killed["auv"], armed=False)
            boat_safe = watchers["asv"].first(killed["asv"], mode=ROVER_HOLD)
            lost_manual = next((t for t, text in watchers["auv"].texts if t and t >= killed["auv"] and "Lost manual control" in text), None)
            resumed = _run("--resume", str(log), "--yes", "--log", str(resumed_log), "--on-done", "hold")
            out, err = resumed.communicate(timeout=300)
        finally:
            for w in watchers.values():
                w.link.close()
    texts = [(round(t - killed["auv"], 2), text) for t, text in watchers["auv"].texts if t and t >= killed["auv"] - 1]
    assert rov_safe is not None and rov_safe - killed["auv"] <= 3.0 + 1.5, f"ROV disarmed {rov_safe} (killed at {killed['auv']}): {texts}"
    assert lost_manual is not None, "the ROV said why"
    assert boat_safe is not None and boat_safe - killed["asv"] <= 5.0 + 1.5 + 1.5, f"boat in HOLD {boat_safe} (killed at {killed['asv']})"
    # the killed run's log: readable, up to the last second
    run = load_mcap(log)
    last_unix = max(run.states.log_ns) / 1e9
    assert last_unix >= killed_unix - 1.0, f"the log stops {killed_unix - last_unix:.2f} s before the kill"
    assert run.states.state[-1] == "running"
    # the resumed run
    assert resumed.returncode == 0, (out[-2000:], err[-2000:])
    assert "ROV re-registered from the log" in out and "replanned from where they are" in out and "mission done" in out, out
    after = load_mcap(resumed_log)
    assert after.metadata["coralguide"]["resumed_from"] == str(log)
    analysis = analyze(after).summary
    ends = {}
    for vehicle in ("asv", "auv"):
        truth = after.truth[vehicle]
        goal = data.position[vehicle][-1]
        ends[vehicle] = float(np.linalg.norm(truth.position_ned[-1][:2] - goal[:2]))
        assert ends[vehicle] <= 1.0, f"{vehicle} ended {ends[vehicle]:.2f} m from its goal"
    replan_start = after.plans[min(after.plans)]
    record("executor SIGKILL, then --resume", f"ROV disarmed {rov_safe - killed['auv']:.1f} s after the kill ('Lost manual control'), boat "
           f"in HOLD {boat_safe - killed['asv']:.1f} s after; log readable to {killed_unix - last_unix:.2f} s before the kill; resumed: "
           f"replanned {replan_start.t_s[-1]:.1f} s from where they were, done, ends "
           + ", ".join(f"{v} {d:.2f} m from its goal" for v, d in ends.items())
           + f" (truth mean |dev| of the rest: " + ", ".join(f"{v} {analysis['sources']['truth']['deviation'][v]['mean_abs_mm']} mm" for v in ends) + ")")
