"""BlueBoat under the ArduRover-shaped controller: nonholonomic, on the surface, every ControlKind."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_scenarios import build_scenario, horizontal
from sitl.interface import ControlKind as K
from sitl.interface import Demand
from sitl.physics.boat import skid_mix
from sitl.world import SimWorld


def _world(current: tuple[float, float, float] | None = None, **kw: object) -> SimWorld:
    return SimWorld(build_scenario(**kw), current=current, seed=5)  # type: ignore[arg-type]


def _sway_surge(w: SimWorld) -> tuple[float, float]:
    fwd, rgt, _ = w.asv.body.body_velocity_rel()
    return rgt, fwd


def test_skid_mixer_is_ardurover_s() -> None:
    assert skid_mix(0.5, 0.0) == (0.5, 0.5)
    assert skid_mix(0.0, 0.5) == (0.5, -0.5)
    left, right = skid_mix(1.0, 1.0)  # saturated: scaled back together
    assert (left, right) == pytest.approx((1.0, 0.0))


def test_boat_cannot_move_sideways() -> None:
    w = _world()
    # Straight ahead: no sway at all, and it stays on the surface.
    w.asv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(0.5, 0.0, 0.0, 0.0)))
    w.step(10.0)
    sway, surge = _sway_surge(w)
    assert surge > 1.0 and abs(sway) < 1e-9
    assert w.asv.truth().position_ned[2] == 0.0
    # Hard turn: the hull skids only a little (drift angle well under 15 deg).
    w.asv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(0.6, 0.0, 0.0, 0.5)))
    worst = 0.0
    for _ in range(100):
        w.step(0.1)
        sway, surge = _sway_surge(w)
        worst = max(worst, abs(math.atan2(sway, surge)))
    assert math.degrees(worst) < 15.0
    # A sideways velocity command makes it turn first, not crab.
    w = _world()
    w.asv.set_demand(Demand(kind=K.VELOCITY, armed=True, target_velocity_ned=np.array([0.0, 1.0, 0.0])))
    w.step(1.0)
    assert abs(w.asv.truth().position_ned[1]) < 0.1
    w.step(14.0)
    t = w.asv.truth()
    assert math.degrees(t.attitude_rpy_rad[2]) == pytest.approx(90.0, abs=5.0)
    assert t.velocity_ned[1] == pytest.approx(1.0, abs=0.1)


def test_guided_position_reaches_the_point_and_loiters() -> None:
    w = _world()
    target = np.array([25.0, -10.0, 0.0])
    w.asv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=target))
    w.step(5.0)
    assert horizontal(w.asv.truth().position_ned - target) > 15.0  # WP_SPEED 2 m/s, ATC_ACCEL_MAX 1 m/s^2
    w.step(25.0)
    assert horizontal(w.asv.truth().position_ned - target) < 2.0  # WP_RADIUS
    assert w.asv.target_reached()
    assert max(abs(o) for o in w.asv.motor_outputs) == 0.0  # drifting inside LOIT_RADIUS


def test_loiter_holds_within_the_radius_against_a_current() -> None:
    w = _world(current=(0.0, 0.3, 0.0))
    w.asv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    dists = []
    for _ in range(600):
        w.step(0.2)
        dists.append(horizontal(w.asv.truth().position_ned))
    assert max(dists) < 4.0  # LOIT_RADIUS 2 m plus the excursion while it returns
    assert max(dists) > 1.5  # it does drift inside the radius (motors off there)


def test_hold_and_idle_stop_the_motors_and_the_boat_drifts() -> None:
    for kind in (K.STOP, K.IDLE, K.SURFACE):
        w = _world(current=(0.2, 0.0, 0.0))
        w.asv.set_demand(Demand(kind=kind, armed=True))
        w.step(20.0)
        assert w.asv.motor_outputs == (0.0, 0.0)
        assert w.asv.truth().velocity_ned[0] == pytest.approx(0.2, abs=0.01)


def test_manual_steering_turns_right_and_left() -> None:
    w = _world()
    w.asv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(0.0, 0.0, 0.0, 0.3)))
    w.step(2.0)
    assert w.asv.truth().angular_rate_frd_rad_s[2] > 0.2  # steering positive = turn right
    assert horizontal(w.asv.truth().position_ned) < 0.5  # pivots near the spot (T200 reverse is weaker)
    w.asv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(0.0, 0.0, 0.0, -0.3)))
    w.step(4.0)
    assert w.asv.truth().angular_rate_frd_rad_s[2] < -0.2


def test_posvel_tracks_a_moving_target_with_lag() -> None:
    w = _world()
    errs = []
    for _ in range(400):
        t = w.time_s
        w.asv.set_demand(Demand(kind=K.POSVEL, armed=True, target_position_ned=np.array([0.8 * t, 0.0, 0.0]),
                                target_velocity_ned=np.array([0.8, 0.0, 0.0])))
        w.step(0.1)
        if w.time_s > 15.0:
            errs.append(horizontal(w.asv.truth().position_ned - np.array([0.8 * w.time_s, 0.0, 0.0])))
    assert max(errs) < 1.0
    assert np.mean(errs) > 1e-3


def test_speed_limit_caps_the_cruise() -> None:
    w = _world()
    w.asv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array([50.0, 0.0, 0.0]), speed_limit_m_s=0.8))
    w.step(20.0)
    assert horizontal(w.asv.truth().velocity_ned) == pytest.approx(0.8, abs=0.1)


@pytest.mark.parametrize("kind", [K.STABILIZE, K.DEPTH_HOLD])
def test_sub_only_stick_modes_act_as_manual_on_the_boat(kind: K) -> None:
    sticks = (0.3, 0.0, 0.0, 0.1)
    manual, other = _world(), _world()
    manual.asv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=sticks))
    other.asv.set_demand(Demand(kind=kind, armed=True, manual=sticks))
    manual.step(5.0)
    other.step(5.0)
    assert other.asv.motor_outputs == manual.asv.motor_outputs != (0.0, 0.0)
    assert other.asv.truth().position_ned.tolist() == manual.asv.truth().position_ned.tolist()
