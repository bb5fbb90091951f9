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


# ---------------------------------------------------------------------- USBL (Underwater GPS) fixes


def _survey_run(*, ugps: bool, seed: int = 11, duration_s: float = 600.0, outlier_p: float = 0.03):
    """A ROV surveying east at 0.4 m/s, meandering +-5 m, 10 m deep, its DVL 2 % scale error
    and its AHRS 3 degrees off (dead reckoning drifts with the distance); the boat's antenna
    follows 10 m behind and 5 m north of it. USBL fixes at 2 Hz describing 0.5 s ago, noise 1 %
    of slant range + 0.1 m, outliers of 5-20 m. Returns (ekf, errors_m, [(outlier, accepted)] per fix)."""
    rng = np.random.default_rng(seed)
    speed, depth, meander_m, period_s = 0.4, 10.0, 5.0, 100.0
    w = 2 * math.pi / period_s

    def truth(t: float) -> tuple[np.ndarray, np.ndarray, float]:
        p = np.array([meander_m * math.sin(w * t), speed * t, depth])
        v = np.array([meander_m * w * math.cos(w * t), speed, 0.0])
        return p, v, math.atan2(v[1], v[0])

    p0, v0, yaw0 = truth(0.0)
    heading_bias = math.radians(1.5)
    ekf = RovEkf(RovEkfConfig(), position_ned=p0, time_s=0.0, velocity_ned=v0, yaw_rad=yaw0 + heading_bias)
    errors, verdicts = [], []  # (an outlier, accepted) per fix
    dt = 0.1
    for k in range(1, int(duration_s / dt) + 1):
        t = k * dt
        p, v, yaw = truth(t)
        yaw_seen = yaw + heading_bias + rng.normal(0.0, 0.005)
        ekf.update_attitude(t, 0.0, 0.0, yaw_seen, 0.0)
        ekf.update_depth(t, depth + rng.normal(0.0, 0.02))
        if k % 2 == 0:  # DVL at 5 Hz
            v_frd = rotation_frd_to_ned(0.0, 0.0, yaw).T @ v * 1.01 + rng.normal(0.0, 0.005, 3)
            ekf.update_dvl(t, v_frd, 0.0, 0.0, yaw_seen, 0.005)
        if ugps and k % 5 == 0 and t > 1.0:  # a fix at 2 Hz, describing 0.5 s ago
            then, _, _ = truth(t - 0.5)
            antenna = then + np.array([5.0, -10.0, 0.0])
            slant = math.sqrt((then[0] - antenna[0]) ** 2 + (then[1] - antenna[1]) ** 2 + (then[2] - 1.0) ** 2)
            sigma = 0.01 * slant + 0.1
            fix = then[:2] + rng.normal(0.0, sigma, 2)
            outlier = rng.random() < outlier_p
            if outlier:
                angle = rng.uniform(0.0, 2 * math.pi)
                fix = fix + rng.uniform(5.0, 20.0) * np.array([math.cos(angle), math.sin(angle)])
            verdicts.append((outlier, ekf.update_ugps(fix, sigma, t - 0.5)))
        errors.append(float(np.linalg.norm(ekf.position_ned[:2] - p[:2])))
    return ekf, np.array(errors), verdicts


def test_ugps_fixes_bound_the_dead_reckoning_and_outliers_are_gated_and_counted() -> None:
    dvl_only, drift, _ = _survey_run(ugps=False)
    fused, errors, verdicts = _survey_run(ugps=True)
    assert drift[-1] > 5.0  # 1.5 degrees and 1 % over 240 m: dead reckoning alone drifts with the distance
    assert dvl_only.ugps_accepted == 0 and "dvl" not in dvl_only.rejected
    settled = errors[100:]
    # bounded, and far below the drift; not at the fixes' 0.25 m noise: the filter does not model
    # the DVL's heading and scale bias, so it lags behind their pull (0.03 m rms without them)
    assert settled.max() < 1.0 and math.sqrt(np.mean(settled**2)) < 0.5
    assert errors[-1] < drift[-1] / 10
    outliers = [accepted for outlier, accepted in verdicts if outlier]
    good = [accepted for outlier, accepted in verdicts if not outlier]
    assert len(outliers) >= 15 and not any(outliers)  # 5 m at 0.25 m sigma: far outside the gate
    assert good.count(False) <= 0.02 * len(good)  # the biases push some good fixes out too
    assert fused.ugps_rejected == len(outliers) + good.count(False) and fused.ugps_accepted == good.count(True)
    assert fused.resets == {} and fused.innovations["ugps"].threshold == pytest.approx(13.8155, abs=1e-3)


def test_a_late_fix_is_applied_against_where_the_rov_was() -> None:
    ekf = _settled()
    t = 2.0
    for _ in range(50):  # 5 s at 1 m/s north
        t += 0.1
        ekf.update_attitude(t, 0.0, 0.0, 0.0, 0.0)
        ekf.update_dvl(t, (1.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.005)
    now_north = ekf.position_ned[0]
    assert now_north > 4.0 and ekf.velocity_ned[0] == pytest.approx(1.0, abs=0.02)
    # a fix saying where it was 1 s ago, 0.3 m east of the estimate there
    assert ekf.update_ugps((now_north - 1.0, 0.3), 0.2, t - 1.0)
    assert ekf.position_ned[0] == pytest.approx(now_north, abs=0.1)  # not pulled back 1 m
    assert 0.1 < ekf.position_ned[1] < 0.3 and ekf.time_s == pytest.approx(t)
    # too old to place: ignored and counted; non-finite: ignored
    assert not ekf.update_ugps((0.0, 0.0), 0.2, t - 10.0)
    assert not ekf.update_ugps((math.nan, 0.0), 0.2, t)
    assert ekf.ignored == {"ugps_stale": 1, "ugps_invalid": 1} and ekf.ugps_accepted == 1


def test_a_drifted_filter_is_reset_by_consistent_ugps_fixes() -> None:
    ekf = _settled()
    results = [ekf.update_ugps((30.0, -10.0), 0.5, 2.0 + 0.5 * i) for i in range(8)]
    assert results[:4] == [False] * 4 and results[4] and ekf.resets == {"ugps": 1}
    assert ekf.position_ned[:2] == pytest.approx([30.0, -10.0], abs=0.6)
