"""Failsafes fire once when their condition starts, clear when it ends, with their actions."""

import numpy as np

from hardware.telemetry import Ekf, VehicleState
from mission.events import Kinematics, TetherSnapshot
from mission.executor.failsafes import Action, FailsafeMonitor, FailsafeOptions, Uncertainty, VehicleWatch
from tests.support.mission_samples import planned

BOUNDS = planned("open").world.bounds
HEALTHY = Ekf(flags=1 | 2 | 4 | 8 | 16 | 32 | 256 | 512, velocity_variance=0.1, pos_horiz_variance=0.1, pos_vert_variance=0.1, compass_variance=0.1)


def watch(*, silence=0.1, armed=True, mode="GUIDED", ekf=HEALTHY, at=(0.0, 0.0, 1.0), battery=90.0, uncertainty=None):
    state = VehicleState(mode_name=mode, armed=armed, ekf=ekf, battery_remaining_pct=battery)
    return VehicleWatch(state, Kinematics(np.array(at), np.zeros(3), 0.0), silence, True, True, uncertainty=uncertainty)


def check(monitor, t=10.0, tether=None, **auv):
    return monitor.check({"asv": watch(), "auv": watch(**auv)}, tether, t)


def test_quiet_when_all_is_well():
    assert check(FailsafeMonitor(BOUNDS)) == []


def test_link_loss_fires_once_then_clears():
    monitor = FailsafeMonitor(BOUNDS, FailsafeOptions(link_loss_s=1.5))
    assert check(monitor, silence=1.0) == []
    fired = check(monitor, silence=2.0)
    assert [(t.kind, t.vehicle, t.action) for t in fired] == [("link", "auv", Action.HOLD)]
    assert check(monitor, silence=5.0) == [], "latched: not again while it lasts"
    assert check(monitor, silence=0.1) == [] and ("link", "auv") in monitor.cleared
    assert [t.kind for t in check(monitor, silence=3.0)] == ["link"], "fires again after it cleared"


def test_leaving_guided_and_disarming():
    monitor = FailsafeMonitor(BOUNDS)
    assert [t.kind for t in check(monitor, mode="MANUAL")] == ["mode"]
    assert [t.kind for t in check(monitor, armed=False)] == ["disarmed"]


def test_estimator_must_be_bad_for_a_while():
    monitor = FailsafeMonitor(BOUNDS, FailsafeOptions(estimator_s=2.0))
    bad = Ekf(flags=1 | 128, velocity_variance=1.2, pos_horiz_variance=1.0, pos_vert_variance=0.1, compass_variance=0.1)
    assert check(monitor, t=10.0, ekf=bad) == []
    assert check(monitor, t=11.0, ekf=bad) == []
    assert [t.kind for t in check(monitor, t=12.5, ekf=bad)] == ["estimator"]


def test_geofence_leak_battery_and_tether():
    monitor = FailsafeMonitor(BOUNDS, FailsafeOptions(geofence_margin_m=1.0, low_battery_pct=20))
    outside = (BOUNDS.north_m[1] + 1.5, 0.0, 1.0)
    assert [t.kind for t in check(monitor, at=outside)] == ["geofence"]
    monitor.note_text("auv", "Leak Detected")
    leak = [t for t in check(monitor, at=outside) if t.kind == "leak"]
    assert leak and leak[0].action is Action.SURFACE
    assert "battery" in [t.kind for t in check(monitor, at=outside, battery=10.0)]
    taut = TetherSnapshot(8.95, 9.0, 0.994, 0.05, 1.0, None, "limit")
    assert "tether" in [t.kind for t in check(monitor, at=outside, battery=10.0, tether=taut)]


def test_actions_are_configurable():
    monitor = FailsafeMonitor(BOUNDS, FailsafeOptions(actions={"link": Action.WARN}))
    assert check(monitor, silence=9.0)[0].action is Action.WARN


def test_an_uncertainty_above_the_plans_budget_for_a_while_holds_saying_by_how_much():
    monitor = FailsafeMonitor(BOUNDS, FailsafeOptions(uncertainty_s=5.0))
    over = Uncertainty(1.3, "independent filter's 1-sigma", 0.7)
    assert check(monitor, t=10.0, uncertainty=Uncertainty(0.5, "independent filter's 1-sigma", 0.7)) == []
    assert check(monitor, t=11.0, uncertainty=over) == []
    assert check(monitor, t=15.0, uncertainty=over) == [], "not yet 5 s"
    fired = check(monitor, t=16.5, uncertainty=over)
    assert [(t.kind, t.vehicle, t.action) for t in fired] == [("uncertainty", "auv", Action.HOLD)]
    assert "1.30 m" in fired[0].text and "budget of 0.70 m" in fired[0].text and "filter" in fired[0].text
    assert check(monitor, t=17.0, uncertainty=Uncertainty(0.6, "independent filter's 1-sigma", 0.7)) == []
    assert ("uncertainty", "auv") in monitor.cleared
    assert check(monitor, t=18.0, uncertainty=over) == [], "the clock restarts when it comes back"
