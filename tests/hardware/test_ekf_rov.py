"""The ROV's EKF: consistency over Monte-Carlo runs, frames, gating, dropouts and time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ekf_montecarlo import rov_runs
from hardware.ekf_core import rotation_frd_to_ned
from hardware.ekf_rov import RovEkf, RovEkfConfig, depth_from_pressure_m


def test_nees_is_consistent_over_monte_carlo_runs() -> None:
    result = rov_runs(runs=30, duration_s=40.0, seed=7)
    # Bar-Shalom: the run-averaged NEES at each checkpoint inside its 95 % chi-square
    # interval (about 95 % of checkpoints for a consistent filter)
    assert result.fraction_inside(result.nees, result.dim) >= 0.8
    assert result.fraction_inside(result.nees_position, result.dim_position) >= 0.8
    assert 0.85 * result.dim <= result.nees.mean() <= 1.15 * result.dim


def test_attributes_have_the_documented_shapes() -> None:
    ekf = RovEkf(RovEkfConfig(), position_ned=(1.0, 2.0, 3.0), time_s=10.0)
    assert ekf.kf.x.shape == (8, 1) and ekf.covariance.shape == (8, 8)
    assert ekf.position_ned.tolist() == [1.0, 2.0, 3.0] and ekf.velocity_ned.shape == (3,)
    assert ekf.position_std_m == pytest.approx([0.5] * 3) and ekf.velocity_std_m_s.shape == (3,)
    assert isinstance(ekf.yaw_rad, float) and ekf.time_s == 10.0
    assert ekf.rejected == {} and ekf.roll_rad is None


def _settled(yaw_rad: float = 0.0) -> RovEkf:
    ekf = RovEkf(RovEkfConfig(), position_ned=(0.0, 0.0, 5.0), time_s=0.0, yaw_rad=yaw_rad)
    for k in range(1, 21):
        ekf.update_attitude(0.1 * k, 0.0, 0.0, yaw_rad, 0.0)
        ekf.update_dvl(0.1 * k, (0.0, 0.0, 0.0), 0.0, 0.0, yaw_rad, 0.005)
    return ekf


def test_dvl_velocity_is_rotated_from_the_vehicle_frame_by_the_attitude() -> None:
    ekf = _settled(yaw_rad=math.pi / 2)  # facing east
    t = 2.0
    for k in range(1, 41):  # accelerating at 0.2 m/s^2 forward to 0.4 m/s
        t += 0.1
        ekf.update_attitude(t, 0.0, 0.0, math.pi / 2, 0.0)
        scale = min(1.0, k / 20)
        assert ekf.update_dvl(t, (0.4 * scale, 0.1 * scale, 0.0), 0.0, 0.0, math.pi / 2, 0.005)
    # forward = east, right = south
    assert ekf.velocity_ned == pytest.approx([-0.1, 0.4, 0.0], abs=0.01)
    assert ekf.position_ned[1] > 1.0 and ekf.yaw_rad == pytest.approx(math.pi / 2, abs=0.01)
    # a pitched vehicle: the DVL's z axis tilts, the rotation uses roll and pitch too
    C = rotation_frd_to_ned(0.0, 0.2, 0.0)
    assert (C @ np.array([1.0, 0.0, 0.0]))[2] == pytest.approx(-math.sin(0.2))


def test_a_dvl_outlier_is_rejected_and_counted() -> None:
    ekf = _settled()
    before = ekf.velocity_ned.copy()
    assert not ekf.update_dvl(2.1, (3.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.005)
    assert ekf.rejected == {"dvl": 1} and ekf.velocity_ned == pytest.approx(before, abs=1e-3)
    assert not ekf.innovations["dvl"].accepted and ekf.innovations["dvl"].nis > ekf.innovations["dvl"].threshold
    assert ekf.update_dvl(2.2, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.005)


def test_a_dvl_dropout_grows_the_uncertainty_and_recovers_without_divergence() -> None:
    rng = np.random.default_rng(3)
    ekf = _settled()
    truth = np.array([0.0, 0.0, 5.0])
    v_true = np.array([0.3, 0.1, 0.0])
    t = 2.0
    std_before = None
    errors = []
    for k in range(600):  # 60 s, accelerating over the first 2 s; DVL lost from 10 s to 30 s
        t += 0.1
        v_now = v_true * min(1.0, (k + 1) / 20)
        truth = truth + v_now * 0.1
        ekf.update_attitude(t, 0.0, 0.0, 0.0, 0.0)
        ekf.update_depth(t, truth[2] + rng.normal(0.0, 0.02))
        if not 100 <= k < 300:
            assert ekf.update_dvl(t, v_now + rng.normal(0.0, 0.005, 3), 0.0, 0.0, 0.0, 0.005)
        if k == 99:
            std_before = ekf.position_std_m[0]
        if k == 299:
            # unobserved for 20 s: the filter knows it knows less
            assert ekf.position_std_m[0] > 3 * std_before
        errors.append(np.abs(ekf.position_ned - truth) / np.maximum(ekf.position_std_m, 1e-9))
    assert ekf.rejected.get("dvl", 0) == 0 and ekf.resets == {}
    assert np.max(np.array(errors)[:, :2]) < 4.0  # error stays within its own sigmas
    assert np.all(np.abs(ekf.velocity_ned - v_true) < 4.0 * ekf.velocity_std_m_s)
    assert ekf.velocity_ned == pytest.approx(v_true, abs=0.02)


def test_a_position_outlier_is_rejected_but_a_persistent_offset_resets_the_filter() -> None:
    ekf = _settled()
    assert ekf.update_position(2.1, (0.2, -0.1, 5.0), 0.5)
    assert not ekf.update_position(2.2, (50.0, 0.0, 5.0), 0.5)
    assert ekf.rejected == {"position": 1} and abs(ekf.position_ned[0]) < 1.0
    # the same far-away fix again and again: after reset_after_rejections the filter takes it
    accepted = [ekf.update_position(2.3 + 0.1 * i, (50.0, 0.0, 5.0), 0.5) for i in range(6)]
    assert accepted.count(False) == RovEkfConfig().reset_after_rejections - 2
    assert ekf.resets == {"position": 1} and ekf.position_ned[0] == pytest.approx(50.0, abs=0.5)
    assert ekf.innovations["position"].reset or ekf.innovations["position"].accepted


def test_a_surface_fix_without_down_leaves_depth_to_the_pressure_sensor() -> None:
    ekf = _settled()
    ekf.update_depth(2.1, 5.0)
    down_std = ekf.position_std_m[2]
    assert ekf.update_position(2.2, (1.0, 1.0, math.nan), 0.8)
    assert ekf.position_std_m[2] == pytest.approx(down_std, rel=0.05)
    assert ekf.position_std_m[0] < 0.8
    assert not ekf.update_position(2.3, (math.nan, math.nan, math.nan), 1.0)
    assert ekf.ignored == {"position_invalid": 1}


def test_time_comes_from_the_vehicle_clock() -> None:
    ekf = _settled()
    assert ekf.time_s == pytest.approx(2.0)
    # slightly late (same autopilot loop): applied now; far too late: ignored
    assert ekf.update_depth(1.9, 5.0)
    assert ekf.time_s == pytest.approx(2.0)
    assert not ekf.update_depth(1.0, 5.0)
    assert ekf.ignored == {"depth_stale": 1}
    # the uncertainty grows with the gap between measurements, not with the call count
    p1 = ekf.position_std_m[0]
    ekf.predict(12.0)
    assert ekf.position_std_m[0] > p1 and ekf.time_s == 12.0


def test_non_finite_measurements_are_ignored() -> None:
    ekf = _settled()
    assert not ekf.update_dvl(2.1, (math.nan, 0.0, 0.0), 0.0, 0.0, 0.0, 0.005)
    assert not ekf.update_dvl(2.1, (0.0, 0.0, 0.0), 0.0, math.inf, 0.0, 0.005)
    assert not ekf.update_attitude(2.1, 0.0, 0.0, math.nan, 0.0)
    assert ekf.ignored == {"dvl_invalid": 2, "attitude_invalid": 1}
    assert np.all(np.isfinite(ekf.covariance))


def test_yaw_wraps_across_north() -> None:
    ekf = RovEkf(RovEkfConfig(), position_ned=(0.0, 0.0, 0.0), time_s=0.0, yaw_rad=math.pi - 0.05)
    for k in range(1, 30):
        yaw = math.pi - 0.05 + 0.01 * k  # crossing +pi
        assert ekf.update_attitude(0.1 * k, 0.0, 0.0, math.atan2(math.sin(yaw), math.cos(yaw)), 0.1)
    assert abs(ekf.yaw_rad) <= math.pi and abs(math.remainder(ekf.yaw_rad - (math.pi + 0.24), 2 * math.pi)) < 0.03
    assert ekf.rejected == {}


def test_depth_from_pressure() -> None:
    assert depth_from_pressure_m(101325.0 + 9806.65) == pytest.approx(1.0)
    assert depth_from_pressure_m(110000.0, surface_pressure_pa=100000.0, water_density_kg_m3=1025.0) == pytest.approx(0.9949, abs=1e-4)


def test_config_is_checked() -> None:
    with pytest.raises(ValueError, match="gate_probability must be between 0 and 1"):
        RovEkf(RovEkfConfig(gate_probability=1.5), position_ned=(0, 0, 0), time_s=0.0)


def test_the_ahrs_is_the_heading_reference_unless_told_to_gate_it() -> None:
    for gate, expected in ((False, True), (True, False)):
        ekf = RovEkf(RovEkfConfig(gate_attitude=gate), position_ned=(0.0, 0.0, 0.0), time_s=0.0)
        for k in range(1, 11):
            ekf.update_attitude(0.1 * k, 0.0, 0.0, 0.3, 0.0)
        # a fast turn the constant-yaw-rate model does not expect
        assert ekf.update_attitude(1.1, 0.0, 0.0, 0.8, 1.0) is expected
        assert ekf.innovations["attitude"].nis > ekf.innovations["attitude"].threshold


def test_constant_velocity_noise_is_filterpys_white_noise_model():
    from filterpy.common import Q_continuous_white_noise

    from hardware.ekf_core import constant_velocity_model

    F, Q = constant_velocity_model(0.3, (0.5, 0.2))
    assert np.allclose(Q[np.ix_((0, 2), (0, 2))], Q_continuous_white_noise(dim=2, dt=0.3, spectral_density=0.5))
    assert np.allclose(Q[np.ix_((1, 3), (1, 3))], Q_continuous_white_noise(dim=2, dt=0.3, spectral_density=0.2))
    assert Q[0, 1] == Q[0, 3] == Q[1, 2] == 0.0 and F[0, 2] == F[1, 3] == 0.3
