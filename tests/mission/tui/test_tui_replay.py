"""A recorded run played back in the console: the log's mission topics in time order, at a
speed, paused, stepped; the same screens as live, with no command that could move anything."""

from __future__ import annotations

import asyncio
import time

import pytest

from logs.recorder import RunRecorder
from mission.tui.app import ConsoleApp
from mission.tui.model import ConsoleModel
from mission.tui.replay import ReplayControl, load_run_log
from tests.support.tui_pilot import screen_text, wait_for, wait_for_text
from tests.support.tui_samples import mission_events, plan_dict, sample_plan, snapshot

pytestmark = pytest.mark.timeout(120)


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    """A run log written through the recorder: the sample mission's events, then one snapshot a
    plan second to 30 s, then a hold and the end; written out of time order on purpose."""
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    plan = sample_plan()
    with RunRecorder.open(path, metadata={"scenario": "sample"}) as rec:
        rec.write_plan(plan_dict(), int(snapshot(plan, 0.0)["log_time_s"] * 1e9) - 20 * 10**9, plan_id=0)
        for t in range(0, 31):
            s = snapshot(plan, float(t))
            rec.write_state(s, int(s["log_time_s"] * 1e9))
        for e in mission_events():  # events after the snapshots in the file, before them in time
            rec.write_event(e, int(e["log_time_s"] * 1e9))
        end = snapshot(plan, 30.0, state="done", reason="mission complete, both disarmed")
        end["log_time_s"] += 2.0
        rec.write_state(end, int(end["log_time_s"] * 1e9))
    return path


def test_the_log_reads_in_time_order_with_its_plan(run_log):
    recording = load_run_log(run_log)
    times = [t for t, _topic, _data in recording.items]
    assert times == sorted(times) and len(recording.items) == 1 + 32 + len(mission_events())
    assert recording.plan is not None and float(recording.plan.t_s[-1]) == 40.0
    assert recording.duration_s == pytest.approx(10.0 + 10.0 + 32.0)  # plan at -10 s, snapshots from +10 s to +42 s


def test_advancing_feeds_the_model_what_was_recorded_up_to_then(run_log):
    recording = load_run_log(run_log)
    model = ConsoleModel(recording.plan, quiet_alarm_s=None)
    control = ReplayControl(recording, model)
    first_state = recording.start_s
    control.advance_to(10.0 + 4.0)  # the plan at -10 s, preflight from 0: 4 s in, the arm gate is open
    view = model.view()
    assert view.state == "ready" and view.prompt is not None and view.prompt.gate == "arm" and len(view.checklist) == 15
    control.advance_to(10.0 + 10.0 + 12.0)
    view = model.view()
    assert view.state == "running" and view.snapshot["plan_time_s"] == 12.0
    assert control.advance_to(control.position_s) == 0  # nothing fed twice
    control.advance_to(recording.duration_s)
    assert model.view().state == "done" and control.finished
    assert control.recording.start_s == first_state


def test_the_player_follows_its_speed_and_pauses(run_log):
    recording = load_run_log(run_log)
    clock = Clock()
    model = ConsoleModel(recording.plan, quiet_alarm_s=None)
    control = ReplayControl(recording, model, speed=4.0, wall_clock=clock, max_sleep_s=0.01)
    control.start()
    try:
        clock.t += 2.5  # 10 recording seconds at x4
        wait = time.monotonic() + 10
        while control.position_s < 10.0 and time.monotonic() < wait:
            time.sleep(0.01)
        assert 10.0 <= control.position_s < 11.0
        control.toggle_pause()
        time.sleep(0.05)
        held = control.position_s
        clock.t += 5.0
        time.sleep(0.1)
        assert control.position_s == held and "paused" in control.describe()
        control.toggle_pause()
        control.faster()
        assert control.speed == 8.0
    finally:
        control.stop()


def test_the_console_replays_a_run_with_no_command_keys(run_log):
    recording = load_run_log(run_log)
    model = ConsoleModel(recording.plan, quiet_alarm_s=None)
    control = ReplayControl(recording, model, speed=4.0, max_sleep_s=0.02)
    app = ConsoleApp(model, control, mode="replay")
    control.on_change = app.nudge

    async def drive() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            control.start()
            await wait_for_text(pilot, app, "RUNNING", 30)
            assert "replay" in screen_text(app)
            for key in ("p", "a", "s", "h", "x", "b"):
                assert app.check_action({"p": "preflight", "a": "arm", "s": "start", "h": "hold", "x": "abort", "b": "back"}[key], ()) is False
                await pilot.press(key)
            await pilot.press("space")
            assert control.paused
            await wait_for_text(pilot, app, "replay paused", 10)
            await pilot.press("space")
            await pilot.press("plus", "plus")  # x16 for the rest
            assert control.speed == 16.0
            await wait_for(pilot, lambda: control.finished, 60, "the replay to end")
            await wait_for_text(pilot, app, "DONE", 10)
            await pilot.press("q")
    try:
        asyncio.run(drive())
    finally:
        control.stop()


def test_a_replay_speed_must_be_positive(run_log):
    with pytest.raises(ValueError, match="--speed"):
        ReplayControl(load_run_log(run_log), ConsoleModel(), speed=0.0)
