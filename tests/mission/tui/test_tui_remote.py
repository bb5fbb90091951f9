"""The console in its own process: the socket between the flight and the console carries the
bus, the gate and the commands both ways; the console process starts, draws and ends."""

from __future__ import annotations

import socket
import time

import pytest

from mission.events import EventBus, MissionEvent
from mission.tui.gate import OperatorGate
from mission.tui.model import ConsoleModel
from mission.tui.remote import ConsoleHost, RemoteControl, spawn_console
from tests.support.tui_samples import sample_plan

pytestmark = pytest.mark.timeout(120)


class RecordingControl:
    """The flight side's control, recording what the console asked (the real one is
    ``LiveControl``, exercised against the simulator in test_tui_live)."""

    def __init__(self) -> None:
        self.gate = OperatorGate(poll_s=0.05)
        self.started = False
        self.finished = False
        self.calls: list[tuple] = []

    def preflight(self) -> bool:
        self.started = True
        self.calls.append(("preflight",))
        return True

    def __getattr__(self, name):
        if name in ("arm", "accept_registration", "start", "pause", "resume", "hold", "return_to_start", "interrupt", "release"):
            return lambda: self.calls.append((name,))
        raise AttributeError(name)

    def abort(self, *, disarm: bool) -> None:
        self.calls.append(("abort", disarm))

    def stop(self, timeout_s: float = 30.0) -> bool:
        self.calls.append(("stop",))
        self.finished = True
        return True


def _until(predicate, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


@pytest.fixture
def bridge():
    ours, theirs = socket.socketpair()
    bus, control, model = EventBus(), RecordingControl(), ConsoleModel()
    host = ConsoleHost(ours, control, bus, {}, sample_plan(), snapshot_hz=5.0)
    remote = RemoteControl(theirs, model)
    yield bus, control, host, remote, model
    host.close()
    remote.link.close()
    bus.close()


def test_the_plan_events_and_snapshots_reach_the_console(bridge):
    from tests.support.tui_samples import snapshot

    bus, _control, _host, remote, model = bridge
    assert remote.plan_ready.wait(10) and float(model.view().plan.t_s[-1]) == 40.0
    bus.publish_event(MissionEvent(1.0, "statustext", "Arming motors", "info", "auv"))
    _until(lambda: any(e["text"] == "Arming motors" for e in model.view().events))
    plan = sample_plan()
    host = bridge[2]
    for t in range(50):  # one state, fifty snapshots at once: thinned to the console's rate
        host.add_snapshot(snapshot(plan, t * 0.1))
    host.add_snapshot(snapshot(plan, 5.0, state="paused"))  # a new state always goes
    _until(lambda: model.view().state == "paused")
    assert model.view().snapshot["plan_time_s"] == 5.0


def test_the_gate_and_the_keys_cross_both_ways(bridge):
    import threading

    _bus, control, _host, remote, _model = bridge
    assert remote.preflight() and not remote.preflight()  # once
    _until(lambda: ("preflight",) in control.calls)
    answers = []
    threading.Thread(target=lambda: answers.append(control.gate.confirm("arm", "Arm both?")), daemon=True).start()
    _until(lambda: remote.pending_gate == "arm")
    assert remote.gate.pending.question == "Arm both?" and remote.started
    assert not remote.start()  # not the open gate: nothing sent
    assert remote.arm()
    _until(lambda: ("arm",) in control.calls)
    for send in (remote.pause, remote.resume, remote.hold, remote.return_to_start, remote.interrupt):
        send()
    remote.abort(disarm=True)
    _until(lambda: ("abort", True) in control.calls)
    assert [c[0] for c in control.calls] == ["preflight", "arm", "pause", "resume", "hold", "return_to_start", "interrupt", "abort"]
    assert remote.stop(10) and ("stop",) in control.calls and remote.finished
    control.gate.close()


def test_the_registration_gate_and_the_release_cross_too(bridge):
    import threading

    _bus, control, _host, remote, _model = bridge
    remote.preflight()
    assert not remote.accept_registration()  # no registration question open: nothing sent
    answers = []
    threading.Thread(target=lambda: answers.append(control.gate.confirm("registration", "Positions disagree. Arm?")),
                     daemon=True).start()
    _until(lambda: remote.pending_gate == "registration")
    assert not remote.arm() and remote.accept_registration()
    _until(lambda: ("accept_registration",) in control.calls)
    remote.release()
    _until(lambda: ("release",) in control.calls)
    assert [c[0] for c in control.calls] == ["preflight", "accept_registration", "release"]
    control.gate.close()


def test_the_console_process_starts_draws_and_ends_by_itself():
    bus, control = EventBus(), RecordingControl()
    proc, sock = spawn_console(headless_s=2.0, size=(80, 24))
    host = ConsoleHost(sock, control, bus, {}, sample_plan())
    try:
        bus.publish_event(MissionEvent(1.0, "info", "hello console", "info"))
        assert proc.wait(90) == 0
        assert control.calls == []  # it drew; it asked for nothing
    finally:
        host.close()
        bus.close()
        if proc.poll() is None:
            proc.kill()
