"""The autopilots' position estimates err as at sea (when asked to): DVL dead reckoning on the
ROV, a slowly varying GPS error on the boat; SIM_STATE keeps the truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink import mavutil

from coralguide.geodesy import GeoPoint
from sitl.mavlink.estimator import DvlDeadReckoning, EstimationErrorConfig
from sitl.mavlink.frames import SimFrame
from stepped_sim import SYSIDS, SteppedSim

pytestmark = [pytest.mark.timeout(180), pytest.mark.flight]

SUB_GUIDED, ROVER_GUIDED = 4, 15
POSITION_ONLY = 0b0000_1101_1111_1000


def _frame(sim: SteppedSim) -> SimFrame:
    o = sim.runner.scenario.origin
    return SimFrame(GeoPoint(o.lat_deg, o.lon_deg, o.alt_m))


def _true_ned(sim: SteppedSim, msg) -> np.ndarray:
    """SIM_STATE in the scenario frame (lat_int/lon_int: the float degrees are ~0.5 m coarse)."""
    return _frame(sim).to_ned(GeoPoint(msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt))


def _believed_ned(sim: SteppedSim, msg) -> np.ndarray:
    """GLOBAL_POSITION_INT (1e7 degrees, mm) in the scenario frame."""
    return _frame(sim).to_ned(GeoPoint(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3))


def _paired(sim: SteppedSim, vehicle: str, since_s: float = 0.0) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(time, believed, true) for each GLOBAL_POSITION_INT, the truth taken from the nearest
    SIM_STATE (within 0.1 s) moved on by its velocity to the same instant."""
    states = [(t, m) for t, m in sim.received[vehicle] if m.get_type() == "SIM_STATE"]
    times = np.array([t for t, _ in states])
    out = []
    for t, m in sim.received[vehicle]:
        if t < since_s or m.get_type() != "GLOBAL_POSITION_INT" or not len(times):
            continue
        i = int(np.argmin(np.abs(times - t)))
        ts, state = states[i]
        if abs(ts - t) > 0.1:
            continue
        true = _true_ned(sim, state) + (t - ts) * np.array([state.vn, state.ve, state.vd])
        out.append((t, _believed_ned(sim, m), true))
    return out


def _same_rates(sim: SteppedSim) -> None:
    """GLOBAL_POSITION_INT and SIM_STATE at 5 Hz on both vehicles, so that they pair up tick by tick."""
    for vehicle in ("auv", "asv"):
        for msg_id in (33, 108):
            sim.command(vehicle, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 200_000)


def _ready_rov(sim: SteppedSim) -> None:
    _same_rates(sim)
    sim.keep_gcs_alive(0.3)
    sim.set_origin("auv")
    sim.run(1.0)
    assert sim.set_mode("auv", SUB_GUIDED) == 0 and sim.arm("auv") == 0


def _fly_local(sim: SteppedSim, target: tuple[float, float, float], sim_s: float) -> None:
    sim.client["auv"].mav.set_position_target_local_ned_send(
        0, SYSIDS["auv"], 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, *target, 0, 0, 0, 0, 0, 0, 0, 0
    )
    sim.run(sim_s)


def test_estimation_error_is_off_by_default_the_autopilot_reports_the_truth() -> None:
    with SteppedSim("open", fast_boot=True) as sim:
        _ready_rov(sim)
        _fly_local(sim, (-1.0, 1.0, 3.0), 15.0)
        for vehicle in ("auv", "asv"):
            pairs = _paired(sim, vehicle, since_s=2.0)
            assert len(pairs) > 20
            worst = max(float(np.linalg.norm((b - t)[:2])) for _, b, t in pairs)
            assert worst < 0.01, f"{vehicle}: {worst:.3f} m between the estimate and the truth"


def test_rov_dead_reckoning_error_grows_with_the_distance_flown_as_the_model_says() -> None:
    with SteppedSim("open", fast_boot=True, estimation_error="realistic", seed=8) as sim:
        estimator = sim.runner.autopilots["auv"].estimator
        _ready_rov(sim)
        armed_s = sim.received["auv"][-1][0]
        start = _true_ned(sim, sim.last("auv", "SIM_STATE"))
        target = (-1.0, 1.0, 3.0)  # 6 m east of the start, as the ROV believes
        _fly_local(sim, target, 25.0)
        local = sim.last("auv", "LOCAL_POSITION_NED")
        assert math.dist((local.x, local.y, local.z), target) < 0.15  # it arrives where it believes the target is
        pairs = _paired(sim, "auv", since_s=armed_s)  # its origin set: a global position to compare
        _, believed0, true0 = pairs[0]
        start_error = estimator.start_error_ned[:2]
        assert np.linalg.norm(start_error) > 0.05, "seed 8 draws a registration error large enough to see"
        assert (believed0 - true0)[:2] == pytest.approx(start_error, abs=0.01), "the dead reckoning starts off by it"
        _, believed, true = pairs[-1]
        grown = (believed - true)[:2] - start_error
        s, h = estimator.scale_error, estimator.yaw_error_rad
        m = (1.0 + s) * np.array([[math.cos(h), -math.sin(h)], [math.sin(h), math.cos(h)]]) - np.eye(2)
        predicted = m @ (true - start)[:2]
        assert np.linalg.norm(predicted) > 0.05, "seed 8 draws a scale/heading error large enough to see"
        assert grown == pytest.approx(predicted, abs=0.05)  # plus the slowly wandering velocity bias
        distance = float(np.linalg.norm((true - start)[:2]))
        assert 0.001 < np.linalg.norm(grown) / distance < 0.05
        # The heading bias is in the attitude the autopilot reports; SIM_STATE has the truth.
        att, state = sim.last("auv", "ATTITUDE"), sim.last("auv", "SIM_STATE")
        assert math.remainder(att.yaw - state.yaw - h, 2 * math.pi) == pytest.approx(0.0, abs=0.01)
        # The DVL's own readings carry the same scale error (the A50 stream shares it).
        assert sim.runner.world.auv._sensors.config.dvl.scale_factor == pytest.approx(1.0 + s)


def test_boat_gps_error_wanders_slowly_and_gps_raw_int_agrees_with_the_ekf() -> None:
    with SteppedSim("open", fast_boot=True, estimation_error="realistic", seed=5) as sim:
        _same_rates(sim)
        sim.keep_gcs_alive(0.5)
        sim.run(240.0)
        pairs = _paired(sim, "asv", since_s=5.0)
        errors = np.array([(b - t)[:2] for _, b, t in pairs])
        spread = errors.std(axis=0)
        assert 0.2 < spread.max() < 1.5, spread  # decimetres to a metre (GpsFollowing: 0.7 m per axis)
        lag = 50  # 10 s at 5 Hz
        centred = errors - errors.mean(axis=0)
        corr = (centred[:-lag] * centred[lag:]).sum() / (centred * centred).sum()
        assert corr > 0.6, f"the error 10 s apart should be alike (correlation {corr:.2f}): slowly varying"
        gps = [m for t, m in sim.received["asv"] if t >= sim.time_s - 10.0 and m.get_type() == "GPS_RAW_INT"]
        frame = _frame(sim)
        gps_ned = np.array([frame.to_ned(GeoPoint(g.lat * 1e-7, g.lon * 1e-7, 0.0))[:2] for g in gps])
        _, believed, true = pairs[-1]
        assert np.linalg.norm(gps_ned.mean(axis=0) - believed[:2]) < 0.3  # the EKF follows its GPS ...
        assert np.linalg.norm(gps_ned.mean(axis=0) - true[:2]) > 0.1  # ... which is wrong
        ratios = [m.pos_horiz_variance for t, m in sim.received["asv"] if t >= 5.0 and m.get_type() == "EKF_STATUS_REPORT"]
        assert 0.0 < max(ratios) < 1.0 and len(set(ratios)) > 5  # GPS innovations, well inside their gate


def test_estimation_errors_are_seeded() -> None:
    def run(seed: int) -> np.ndarray:
        with SteppedSim("open", fast_boot=True, estimation_error="realistic", seed=seed) as sim:
            sim.run(20.0)
            _, believed, true = _paired(sim, "asv")[-1]
            return (believed - true)[:2]

    a, b, c = run(11), run(11), run(12)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    assert EstimationErrorConfig.preset("realistic").rov == DvlDeadReckoning()
    with pytest.raises(ValueError, match="realistic"):
        EstimationErrorConfig.preset("perfectish")


def test_rtk_boat_reports_float_then_fixed_and_centimetres() -> None:
    with SteppedSim("open", fast_boot=True, estimation_error="rtk", seed=5) as sim:
        _same_rates(sim)
        sim.keep_gcs_alive(0.5)
        sim.run(60.0)
        gps = [(t, m) for t, m in sim.received["asv"] if m.get_type() == "GPS_RAW_INT" and m.fix_type >= 3]
        types = [m.fix_type for _, m in gps]
        assert set(types) == {5, 6} and types[-1] == 6
        switch = next(t for t, m in gps if m.fix_type == 6)
        assert types == sorted(types) and 25.0 < switch < 40.0  # RTK float for its first 30 s, then fixed
        pairs = _paired(sim, "asv", since_s=switch + 10.0)
        errors = np.array([np.linalg.norm((b - t)[:2]) for _, b, t in pairs])
        assert len(errors) > 50 and errors.max() < 0.1, errors.max()  # centimetres, not the realistic metre


@pytest.mark.parametrize("preset, sigma", [("realistic", 0.3), ("poor", 1.0), ("rtk", 0.3)])
def test_the_rovs_dead_reckoning_starts_off_by_its_presets_registration_error_and_nothing_else_moves(preset, sigma) -> None:
    """The EKF origin an operator sets is not exactly where the ROV's dead reckoning began: each
    seed draws that error per horizontal axis with the preset's 1-sigma, from a stream of its
    own, so the DVL's scale and heading errors of a seed are those drawn without it."""
    from dataclasses import replace

    from sitl.mavlink.estimator import DvlDeadReckoningEstimate

    model = EstimationErrorConfig.preset(preset).rov
    assert model.start_sigma_m == sigma
    draws = np.array([DvlDeadReckoningEstimate(model, np.random.default_rng(seed)).start_error_ned for seed in range(400)])
    assert np.all(draws[:, 2] == 0.0), "depth is measured: no start error"
    assert draws[:, :2].std(axis=0) == pytest.approx([sigma, sigma], rel=0.15)
    assert np.abs(draws[:, :2].mean(axis=0)).max() < 0.2 * sigma
    exact = DvlDeadReckoningEstimate(replace(model, start_sigma_m=0.0), np.random.default_rng(7))
    drawn = DvlDeadReckoningEstimate(model, np.random.default_rng(7))
    assert np.array_equal(exact.start_error_ned, np.zeros(3))
    assert (exact.scale_error, exact.yaw_error_rad) == (drawn.scale_error, drawn.yaw_error_rad)
