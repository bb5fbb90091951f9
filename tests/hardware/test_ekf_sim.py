"""The EKFs against the built-in simulator's ground truth (unpaced: a 5-minute run takes
seconds). Figures are printed (pytest -s) for the closing note."""

from __future__ import annotations

from ekf_sim_runs import run_boat, run_rov


def test_rov_dead_reckoning_drift_over_a_five_minute_run() -> None:
    run = run_rov(300.0, dropout_s=None)
    print(f"\nROV 300 s dead reckoning: {run.distance_m:.1f} m travelled, final error {run.final_error_m:.3f} m "
          f"= {run.drift_pct:.3f} % of distance, max {run.max_error_m:.3f} m, EKF 1-sigma {run.final_std_m:.2f} m, "
          f"depth RMS {run.depth_rms_m * 1000:.1f} mm, {run.dvl_used} DVL reports, wall {run.wall_s:.1f} s")
    assert run.distance_m > 80.0
    assert run.drift_pct < 0.5
    assert run.max_normalised_error < 3.0  # the error stays inside what the filter claims
    assert run.dvl_used > 1000 and run.dvl_invalid == 0  # ~5.5 Hz at 6-7 m altitude
    assert run.rejected == {} and run.resets == {} and run.client_parse_errors == 0
    assert run.depth_rms_m < 0.02


def test_rov_survives_a_dvl_dropout_without_divergence() -> None:
    run = run_rov(120.0, dropout_s=(60.0, 80.0))
    print(f"\nROV 120 s with a 20 s DVL dropout: final error {run.final_error_m:.2f} m, max {run.max_error_m:.2f} m, "
          f"max error/sigma {run.max_normalised_error:.2f}, {run.dvl_invalid} invalid reports skipped")
    assert run.dvl_invalid >= 30  # no bottom lock: the A50 keeps reporting, velocity_valid false
    assert run.max_normalised_error < 3.0
    assert run.max_error_m < 10.0 and run.final_error_m < 3.0
    # bottom lock back: the DVL is taken again at once (the covariance grew; no reset needed)
    assert run.rejected.get("dvl", 0) == 0 and run.resets == {}


def test_boat_position_error_against_truth_with_a_gps_outlier() -> None:
    run = run_boat(300.0, outlier_at_s=120.0, outlier_m=25.0)
    print(f"\nBoat 300 s ({run.distance_m:.0f} m): EKF position RMS error {run.rms_error_m:.3f} m, max "
          f"{run.max_error_m:.3f} m; raw GPS RMS {run.gps_rms_error_m:.3f} m; 25 m outlier rejected: {run.outlier_rejected}")
    assert run.outlier_rejected and run.rejected == {"gps": 1}
    assert run.rms_error_m < 0.25 and run.rms_error_m < 0.5 * run.gps_rms_error_m
    assert run.max_error_m < 1.0
