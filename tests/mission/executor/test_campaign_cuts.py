"""The fault campaign, cuts: one vehicle's link cut for 30 s, and the simulator killed mid-mission.

(The 5 s cut is ``test_faults.test_link_cut_for_5_s_both_hold_then_resume_and_complete``.)

- The ROV's link cut for 30 s of its time: both hold within 1 s of the detection; meanwhile the
  ROV's own failsafes act as configured (pilot input lost after FS_PILOT_TIMEOUT: disarmed), seen
  by a second station on the simulator's own port; once the link is back the executor reports the
  ROV disarmed, and on the operator's command it rearms (confirmed), resumes and completes.
- The simulator killed (SIGKILL) mid-mission: the executor does not crash, holds what it still
  reaches (nothing: says so), ends with a clear report when the operator stops it, and the run log
  is readable.
"""

from __future__ import annotations

import os
import signal
import time
from contextlib import contextmanager
import pytest

from tests.support.campaign import SPEEDUP, STALL_TOLERANT, record
from tests.support.flight_harness import OPERATOR_OPTIONS, fly_on, planned, simulator, wait_for_state
from hardware.ardusub import ArduSubAdapter
from hardware.frames import GeoPoint
from hardware.link import LinkOptions, MavlinkLink
from logs.rundata import load_mcap
from mission.events import MissionState

pytestmark = [pytest.mark.timeout(420), pytest.mark.flight, pytest.mark.wall_clock]
ORIGIN = GeoPoint(56.55, 2.25, 0.0)


@contextmanager
def _vehicles(scenario: str, sims: dict, **config):
    """``fly_on``'s vehicles: the simulator child, kept in ``sims`` for the test to reach."""
    with simulator(scenario, speedup=SPEEDUP, **config) as sim:
        sims["sim"] = sim
        yield {"asv": sim.endpoints.asv, "auv": sim.endpoints.auv}, lambda: sim.summary or {}


class _Watcher:
    """A second ground station (system 254, so the vehicle's GCS failsafe ignores it) on the
    simulator's own port: it sees what the vehicle does while the executor cannot."""

    def __init__(self, url: str) -> None:
        self.link = MavlinkLink(url, name="watcher", options=LinkOptions(gcs_system_id=254)).start()
        self.rov = ArduSubAdapter(self.link, plan_origin=ORIGIN, name="watcher")
        self.texts: list[tuple[float | None, str]] = []
        self.rov.on_statustext(lambda text: self.texts.append((self.link.clock.now_s(), text.text)))
        self.armed: list[tuple[float | None, bool]] = []
        self.link.subscribe("HEARTBEAT", callback=lambda m, _w: self.armed.append(
            (self.link.clock.now_s(), bool(m.base_mode & 128))) if m.get_srcComponent() == 1 else None, maxlen=0)

    def now_s(self) -> float | None:
        return self.link.clock.now_s()

    def first_text(self, words: str, after_s: float) -> float | None:
        return next((t for t, text in self.texts if t is not None and t >= after_s and words in text), None)

    def close(self) -> None:
        self.link.close()


def test_the_rovs_link_cut_for_30_s(tmp_path):
    data = planned("open", "asv")
    sims: dict = {}
    seen: dict = {}
    events: list = []
    gates: list = []

    def confirm(gate, _question):
        gates.append(gate)
        return True

    def during(executor, proxies, snapshots):
        executor.bus.subscribe("campaign", on_event=events.append)
        watcher = _Watcher(sims["sim"].endpoints.auv)
        try:
            assert wait_for_state(snapshots, "running", 150, after_plan_s=8.0)
            seen["cut_s"] = watcher.now_s()
            proxies["auv"].drop(1e6)
            deadline = time.monotonic() + 30.0 / SPEEDUP * 8 + 30
            while (watcher.now_s() or 0) < seen["cut_s"] + 30.0 and time.monotonic() < deadline:
                time.sleep(0.02)
            proxies["auv"].drop(0)
            seen["back_s"] = watcher.now_s()
            assert wait_for_state(snapshots, "holding", 30)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:  # the executor hears the ROV again, and sees it disarmed
                if any(e.kind == "failsafe" and e.data.get("failsafe") == "disarmed" and e.vehicle == "auv" for e in list(events)):
                    break
                time.sleep(0.05)
            executor.resume()
        finally:
            seen["texts"] = list(watcher.texts)
            seen["lost_manual_s"] = watcher.first_text("Lost manual control", seen.get("cut_s", 0.0))
            seen["disarmed_s"] = next((t for t, armed in list(watcher.armed) if t and t >= seen.get("cut_s", 1e9) and not armed), None)
            watcher.close()

    flight = fly_on(lambda: _vehicles("open", sims), data, proxied=("auv",), during=during, confirm=confirm, timeout_s=300, options=OPERATOR_OPTIONS,
                    log_path=tmp_path / "cut30.mcap")
    assert flight.result.completed, flight.result.reason
    detect = next(e for e in flight.events if e.kind == "failsafe" and e.data.get("failsafe") == "link" and e.vehicle == "auv")
    boat_hold = next(e for e in flight.events if e.kind == "hold" and e.vehicle == "asv" and e.log_time_s >= detect.log_time_s)
    took = boat_hold.vehicle_time_s - detect.vehicle_time_s
    assert boat_hold.data["ok"] and took <= 1.0, f"the boat held {took:.2f} s after the loss was detected"
    assert seen["back_s"] - seen["cut_s"] >= 29.0, "the ROV was cut off for 30 s of its time"
    assert seen["lost_manual_s"] is not None and seen["lost_manual_s"] - seen["cut_s"] <= 3.0 + 1.0, seen["texts"][-5:]
    assert seen["disarmed_s"] is not None and seen["disarmed_s"] - seen["cut_s"] <= 3.0 + 1.5
    reported = next(e for e in flight.events if e.kind == "failsafe" and e.data.get("failsafe") == "disarmed" and e.vehicle == "auv")
    assert reported.log_time_s > detect.log_time_s and "while holding" in reported.text
    assert "rearm" in gates, "the operator confirmed arming the ROV again"
    states = [s.state.value for s in flight.snapshots]
    assert "running" in states[states.index("holding"):], "it ran again after the hold"
    flight.assert_no_contact_in_flight()
    record("link cut 30 s (ROV)", f"detected {detect.vehicle_time_s - seen['cut_s']:.2f} s after the cut, boat held {took:.2f} s after "
           f"detection; ROV's own pilot-input failsafe: 'Lost manual control' {seen['lost_manual_s'] - seen['cut_s']:.1f} s, disarmed "
           f"{seen['disarmed_s'] - seen['cut_s']:.1f} s after the cut; reported by the executor when heard again; rearmed on "
           f"confirmation, resumed, {flight.result.state.value} ({flight.result.replans} replans)")


def test_the_simulator_killed_mid_mission(tmp_path):
    data = planned("open", "asv")
    sims: dict = {}
    seen: dict = {}

    def kill(executor, _proxies, snapshots):
        if not wait_for_state(snapshots, "running", 150, after_plan_s=8.0):
            executor.stop()
            raise AssertionError(f"never ran 8 s of the plan: {snapshots[-1].state.value} ({snapshots[-1].reason})")
        seen["killed_at"] = time.time()
        os.kill(sims["sim"].pid, signal.SIGKILL)
        seen["held"] = wait_for_state(snapshots, "holding", 30)
        time.sleep(1.0)
        executor.stop()

    log = tmp_path / "killed.mcap"
    flight = fly_on(lambda: _vehicles("open", sims), data, during=kill, timeout_s=200, log_path=log, options=STALL_TOLERANT)
    result = flight.result
    assert result.state is MissionState.ABORTED and "internal error" not in result.reason, result.reason
    assert seen["held"], "the executor held once both links went silent"
    lost = [t for t in result.failsafes if "link to" in t]
    assert {"asv", "auv"} <= {v for t in lost for v in ("asv", "auv") if f"link to {v}" in t}, result.failsafes
    unreachable = [e for e in flight.events if e.kind == "hold" and e.vehicle in ("asv", "auv") and "unreachable" in e.text]
    assert {e.vehicle for e in unreachable} == {"asv", "auv"}, "the report says neither vehicle could be told to hold"
    run = load_mcap(log)
    assert run.states is not None and run.states.state[-1] == "aborted"
    last_ns = max(e["_log_ns"] for e in run.events)
    assert last_ns / 1e9 >= seen["killed_at"], "the log goes on past the kill to the end of the mission"
    record("simulator killed", f"{result.state.value}: {result.reason}; failsafes {result.failsafes}; "
           f"held 'unreachable' for both; log readable ({len(run.states.state)} states, {len(run.events)} events)")
