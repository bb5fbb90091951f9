"""BlueROV2 under the ArduSub-shaped controller: every ControlKind as the firmware mode does it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_scenarios import build_scenario, horizontal
from sitl.interface import ControlKind as K
from sitl.interface import Demand
from sitl.physics.rov import VECTORED_FACTORS, vectored_mix
from sitl.world import SimWorld


def _world(**kw: object) -> SimWorld:
    return SimWorld(build_scenario(**kw), seed=3)  # type: ignore[arg-type]


def _pos(w: SimWorld) -> np.ndarray:
    return w.auv.truth().position_ned


def test_mixer_matches_the_vectored_factor_table() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        fwd, lat, vert, yaw = rng.uniform(-0.6, 0.6, 4)
        out = vectored_mix(fwd, lat, vert, yaw)
        for i in range(4):
            f = VECTORED_FACTORS[i]
            assert out[i] == pytest.approx(yaw * f[2] + fwd * f[4] + lat * f[5]) or max(abs(x) for x in out[:4]) == pytest.approx(1.0)
        assert out[4] == out[5] == pytest.approx(-vert * VECTORED_FACTORS[4][3])


def test_guided_position_reaches_the_target_in_a_realistic_time() -> None:
    w = _world()
    target = np.array([10.0, 5.0, 8.0])
    w.auv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=target))
    track = []
    for _ in range(450):
        w.step(0.1)
        t = w.auv.truth()
        track.append((w.time_s, np.linalg.norm(t.position_ned - target), horizontal(t.velocity_ned)))
    err_at = {round(t): e for t, e, _ in track}
    # Speed-limited (WPNAV_SPEED 1 m/s, accel 1 m/s^2): 11 m cannot be flown in 5 s ...
    assert err_at[5] > 5.0
    assert max(v for _, _, v in track) < 1.4
    # ... but it arrives within ~half a minute and then holds the point.
    arrived = next(t for t, e, _ in track if e < 0.3)
    assert 11.0 < arrived < 35.0
    assert max(e for t, e, _ in track if t > 40.0) < 0.1
    assert w.auv.target_reached()


def test_depth_hold_keeps_depth_and_follows_a_new_depth_target() -> None:
    w = _world()
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True))
    w.step(0.2)
    depths = []
    for _ in range(200):
        w.step(0.1)
        depths.append(_pos(w)[2])
    assert max(abs(d - 5.0) for d in depths) < 0.05  # positively buoyant, still held
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True, depth_target_m=8.0))
    w.step(3.0)
    assert 5.5 < _pos(w)[2] < 7.8  # descending at PILOT_SPEED_DN, not jumping
    w.step(15.0)
    assert _pos(w)[2] == pytest.approx(8.0, abs=0.05)


def test_depth_hold_pilot_throttle_changes_depth() -> None:
    w = _world()
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True, manual=(0.0, 0.0, 1.0, 0.0)))
    w.step(6.0)
    assert _pos(w)[2] > 7.0  # full stick down: about 0.5 m/s
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True))
    w.step(1.0)
    held = _pos(w)[2]
    w.step(10.0)
    assert _pos(w)[2] == pytest.approx(held, abs=0.1)


def test_surface_climbs_at_pilot_rate_to_the_surface() -> None:
    w = _world(auv_start=(0.0, 0.0, 10.0), tether_m=14.0)
    w.auv.set_demand(Demand(kind=K.SURFACE, armed=True))
    w.step(8.0)
    assert 4.0 < _pos(w)[2] < 8.0
    w.step(20.0)
    assert _pos(w)[2] < 0.15


def test_idle_and_disarmed_give_no_thrust_and_the_hull_floats_up() -> None:
    w = _world()
    for demand in (Demand(kind=K.IDLE, armed=True), Demand(kind=K.POSITION, armed=False, target_position_ned=np.zeros(3))):
        w.auv.set_demand(demand)
        w.step(1.0)
        assert w.auv.motor_outputs == (0.0,) * 6
    w.step(20.0)
    assert _pos(w)[2] < 4.0  # +0.2 kg net buoyancy


def test_manual_sticks_drive_the_motors_directly() -> None:
    w = _world()
    w.auv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(0.5, 0.0, 0.0, 0.0)))
    w.step(8.0)
    t = w.auv.truth()
    assert t.position_ned[0] > 4.0 and abs(t.position_ned[1]) < 0.2
    assert w.auv.motor_outputs[:4] == pytest.approx((-0.5, -0.5, 0.5, 0.5))
    assert _pos(w)[2] < 5.0  # nobody holds depth in MANUAL: it floats up


def test_stabilize_holds_heading_and_yaw_stick_turns() -> None:
    w = _world(auv_yaw_deg=30.0)
    w.auv.set_demand(Demand(kind=K.STABILIZE, armed=True, manual=(0.4, 0.2, 0.0, 0.0)))
    w.step(10.0)
    assert math.degrees(w.auv.truth().attitude_rpy_rad[2]) == pytest.approx(30.0, abs=2.0)
    w.auv.set_demand(Demand(kind=K.STABILIZE, armed=True, manual=(0.0, 0.0, 0.0, 0.3)))
    w.step(2.0)
    assert w.auv.truth().angular_rate_frd_rad_s[2] > 0.3


def test_hold_position_stays_put_against_a_current() -> None:
    w = SimWorld(build_scenario(), current=(0.3, 0.0, 0.0), seed=1)
    w.auv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    errs = []
    for _ in range(300):
        w.step(0.2)
        errs.append(np.linalg.norm(_pos(w) - np.array([0.0, 0.0, 5.0])))
    assert 0.05 < max(errs[:50]) < 1.0  # the current pushes it off at first ...
    assert max(errs[-100:]) < 0.05  # ... until the integrator has learnt the current


def test_hold_position_sticks_reposition_and_the_new_point_is_held() -> None:
    w = _world()
    w.auv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True, manual=(0.5, 0.0, 0.0, 0.0)))
    w.step(5.0)
    moved = _pos(w)[0]
    assert moved > 2.0
    w.auv.set_demand(Demand(kind=K.HOLD_POSITION, armed=True))
    w.step(15.0)
    settled = _pos(w)[0]
    w.step(10.0)
    assert _pos(w)[0] == pytest.approx(settled, abs=0.1)
    assert settled == pytest.approx(moved, abs=1.0)  # the new point, not the entry point


def test_guided_velocity_follows_the_velocity_with_lag() -> None:
    w = _world()
    w.auv.set_demand(Demand(kind=K.VELOCITY, armed=True, target_velocity_ned=np.array([0.0, 0.5, 0.2])))
    w.step(0.5)
    assert horizontal(w.auv.truth().velocity_ned) < 0.4  # accel-limited start
    w.step(30.0)
    v = w.auv.truth().velocity_ned
    assert v[1] == pytest.approx(0.5, abs=0.05)
    assert abs(v[0]) < 0.05
    assert v[2] == pytest.approx(0.2, abs=0.05)


def test_guided_velocity_has_no_position_loop_so_it_lags_the_path_as_ardusub_does() -> None:
    """ModeGuided::guided_vel_control_run: the velocity as sent, the position target kept on
    the vehicle: real ArduSub 4.7 makes 1.6 m of the 2.4 m of 8 s at 0.3 m/s on its own
    physics and 2.0 m on this project's through the JSON bridge (differential step
    sub.guided.local_ned.vel_streamed); with the firmware's PSC_VELXY_P 6 the built-in ROV 2.1 m."""
    w = _world()
    start = _pos(w).copy()
    speeds = []
    for _ in range(16):
        w.auv.set_demand(Demand(kind=K.VELOCITY, armed=True, target_velocity_ned=np.array([0.3, 0.0, 0.0])))
        w.step(0.5)
        speeds.append(w.auv.truth().velocity_ned[0])
    moved = _pos(w)[0] - start[0]
    assert 1.4 < moved < 2.3, moved
    # no catching up: the speed never passes the one sent (a dip of millimetres per second after
    # the quick rise the firmware's gain gives is allowed)
    assert all(b >= a - 0.01 for a, b in zip(speeds, speeds[1:])) and max(speeds) < 0.3


def test_guided_posvel_tracks_a_moving_target_with_bounded_lag() -> None:
    w = _world()
    errs = []
    for k in range(400):
        t = w.time_s
        target = np.array([0.4 * t, 0.0, 5.0])
        w.auv.set_demand(Demand(kind=K.POSVEL, armed=True, target_position_ned=target, target_velocity_ned=np.array([0.4, 0.0, 0.0])))
        w.step(0.1)
        if t > 15.0:
            errs.append(np.linalg.norm(_pos(w) - np.array([0.4 * w.time_s, 0.0, 5.0])))
    assert max(errs) < 0.3
    assert np.mean(errs) > 1e-3


def test_guided_posvel_holds_a_turning_target_as_the_firmware_does() -> None:
    """0.4 m/s around a 2 m circle (a plan's turns at the ROV's cruise speed). With ArduSub 4.7's
    velocity gain (PSC_VELXY_P 6, as real SITL reports it) the mean lag is about 0.14 m; with
    the 1.0 it had here before it was 0.36 m, twice the real firmware's lag on the same physics
    (differential: bench/ardupilot_fidelity.py, ROV 202 vs 89 mm)."""
    w = _world()
    radius, speed = 2.0, 0.4
    rate = speed / radius

    def target(t: float) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([radius * math.sin(rate * t), radius * (1.0 - math.cos(rate * t)), 5.0]),
                np.array([speed * math.cos(rate * t), speed * math.sin(rate * t), 0.0]))

    errs = []
    for _ in range(600):
        position, velocity = target(w.time_s)
        w.auv.set_demand(Demand(kind=K.POSVEL, armed=True, target_position_ned=position, target_velocity_ned=velocity))
        w.step(0.1)
        if w.time_s > 20.0:
            errs.append(float(np.linalg.norm(_pos(w) - target(w.time_s)[0])))
    assert np.mean(errs) < 0.2 and max(errs) < 0.3, (np.mean(errs), max(errs))


def test_guided_yaw_target_turns_at_the_auto_yaw_slew_rate() -> None:
    w = _world()
    w.auv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=np.array([0.0, 0.0, 5.0]), target_yaw_rad=math.radians(90.0)))
    w.step(1.0)
    assert 30.0 < math.degrees(w.auv.truth().attitude_rpy_rad[2]) < 75.0  # 60 deg/s slew
    w.step(5.0)
    assert math.degrees(w.auv.truth().attitude_rpy_rad[2]) == pytest.approx(90.0, abs=2.0)


def test_stop_is_motors_off_for_the_sub_too() -> None:
    w = _world()
    w.auv.set_demand(Demand(kind=K.STOP, armed=True, manual=(1.0, 0.0, 0.0, 0.0)))
    w.step(2.0)
    assert w.auv.motor_outputs == (0.0,) * 6


@pytest.mark.parametrize(("resend_hz", "lo_m", "hi_m"), [(1.0, 1.9, 2.1), (10.0, 0.05, 0.5)])
def test_re_sent_position_only_targets_restart_the_leg_as_ardusub_does(resend_hz: float, lo_m: float, hi_m: float) -> None:
    # Measured on ArduSub SITL (reference section 8): a 2 m target re-sent at 1 Hz is
    # reached (1.8 m in 8 s); re-sent several times a second the ROV crawls (0.17 m in 40 s).
    w = _world()
    start = _pos(w).copy()
    target = start + np.array([2.0, 0.0, 0.0])
    seq, t, next_send = 0, 0.0, 0.0
    while t < 40.0:
        if t >= next_send:
            seq += 1
            next_send += 1.0 / resend_hz
        w.auv.set_demand(Demand(kind=K.POSITION, armed=True, target_position_ned=target, target_seq=seq))
        w.step(0.02)
        t += 0.02
    moved = float(np.linalg.norm(_pos(w) - start))
    assert lo_m <= moved <= hi_m
