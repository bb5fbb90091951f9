"""Simulator frame vs EKF frame conversions (frames.SimFrame / EkfFrame)."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from coralguide.geodesy import GeoPoint
from sitl.mavlink.frames import EkfFrame, SimFrame, valid_lat_lon

ORIGIN = GeoPoint(56.55, 2.25, 0.0)


@pytest.mark.parametrize("distance_m, tolerance_m", [(200.0, 0.01), (500.0, 0.05), (1000.0, 0.2)])
def test_sim_frame_agrees_with_pymap3d(distance_m: float, tolerance_m: float) -> None:
    frame = SimFrame(ORIGIN)
    for angle in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
        ned = np.array([distance_m * np.cos(angle), distance_m * np.sin(angle), 3.0])
        where = frame.to_geodetic(ned)
        n, e, _ = pymap3d.geodetic2ned(where.lat_deg, where.lon_deg, 0.0, ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0)
        assert float(np.hypot(n - ned[0], e - ned[1])) < tolerance_m
        assert where.alt_m == pytest.approx(-3.0)
        np.testing.assert_allclose(frame.to_ned(where), ned, atol=1e-6)


def test_ekf_frame_is_a_horizontal_shift_with_the_boot_datum() -> None:
    sim = SimFrame(ORIGIN)
    ekf = EkfFrame(sim, sim.to_geodetic(np.array([10.0, -20.0, 0.0])))
    np.testing.assert_allclose(ekf.from_sim(np.array([10.0, -20.0, 4.0])), [0.0, 0.0, 4.0], atol=1e-6)
    np.testing.assert_allclose(ekf.to_sim(np.array([1.0, 2.0, 3.0])), [11.0, -18.0, 3.0], atol=1e-6)
    high = EkfFrame(sim, GeoPoint(ORIGIN.lat_deg, ORIGIN.lon_deg, 12.0))
    assert high.sim_to_geodetic(np.array([0.0, 0.0, 2.0])).alt_m == pytest.approx(10.0)
    np.testing.assert_allclose(high.geodetic_to_sim(GeoPoint(ORIGIN.lat_deg, ORIGIN.lon_deg, 9.0)), [0, 0, 3.0], atol=1e-6)


def test_valid_lat_lon() -> None:
    assert valid_lat_lon(-90.0, 180.0) and not valid_lat_lon(90.1, 0.0) and not valid_lat_lon(float("nan"), 0.0)
