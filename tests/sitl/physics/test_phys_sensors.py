"""Sensors: configured noise, bias and rate; GPS only on the boat; DVL lock within its range."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pymap3d
import pytest

from sim_scenarios import build_scenario
from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind as K
from sitl.interface import Demand
from sitl.physics.battery import Battery, BatteryParams
from sitl.physics.body import HullParams, RigidBody
from sitl.physics.sensors import (
    GRAVITY_M_S2,
    CompassConfig,
    DvlSensorConfig,
    GpsConfig,
    ImuConfig,
    PressureConfig,
    SensorConfig,
    SensorSuite,
)
from sitl.world import SimWorld

ORIGIN = GeoPoint(56.55, 2.25, 0.0)


def _body(down_m: float = 5.0, yaw_rad: float = 0.0) -> RigidBody:
    hull = HullParams((10.0, 10.0, 10.0, 1.0), (1.0, 1.0, 1.0, 1.0), (0.0, 0.0, 0.0, 0.0))
    return RigidBody(hull, 3.0, -2.0, down_m, yaw_rad)


def _frames(config: SensorConfig, body: RigidBody, seconds: float, seed: int = 0, step_s: float = 0.01):
    suite = SensorSuite(config, ORIGIN, seed, lambda n, e, d, m: 10.0)
    battery = Battery(BatteryParams())
    out = []
    for k in range(int(round(seconds / step_s))):
        suite.sample(k * step_s, body, battery)
        out.append(suite.frame())
    return out


def _distinct(values: list) -> list:
    seen, out = None, []
    for v in values:
        key = tuple(np.atleast_1d(v).tolist())
        if key != seen:
            out.append(v)
            seen = key
    return out


def test_imu_noise_and_bias_match_the_configuration() -> None:
    imu = ImuConfig(rate_hz=50.0, accel_sigma_m_s2=0.05, accel_bias_m_s2=(0.1, -0.2, 0.0), gyro_sigma_rad_s=0.01, gyro_bias_rad_s=(0.0, 0.0, 0.003))
    frames = _frames(SensorConfig(imu=imu), _body(), 80.0)
    accel = np.array(_distinct([f.accel_frd_m_s2 for f in frames]))
    gyro = np.array(_distinct([f.gyro_frd_rad_s for f in frames]))
    assert len(accel) == pytest.approx(4000, abs=2)  # 50 Hz for 80 s
    assert accel.std(axis=0) == pytest.approx([0.05] * 3, rel=0.06)
    assert accel.mean(axis=0) == pytest.approx([0.1, -0.2, -GRAVITY_M_S2], abs=4 * 0.05 / math.sqrt(4000))
    assert gyro.std(axis=0) == pytest.approx([0.01] * 3, rel=0.06)
    assert gyro.mean(axis=0)[2] == pytest.approx(0.003, abs=4 * 0.01 / math.sqrt(4000))


def test_readings_are_held_between_samples_at_the_configured_rate() -> None:
    cfg = SensorConfig(imu=ImuConfig(rate_hz=20.0), pressure=PressureConfig(rate_hz=4.0))
    frames = _frames(cfg, _body(), 10.0)
    assert len(_distinct([f.accel_frd_m_s2 for f in frames])) == 200
    assert len(_distinct([f.pressure_pa for f in frames])) == 40


def test_pressure_is_atmosphere_plus_water_column_with_configured_noise() -> None:
    p = PressureConfig(rate_hz=50.0, sigma_pa=30.0, bias_pa=50.0, water_density_kg_m3=1025.0, sensor_offset_down_m=-0.1)
    values = np.array(_distinct([f.pressure_pa for f in _frames(SensorConfig(pressure=p), _body(down_m=5.0), 60.0)]))
    expected = 101325.0 + 1025.0 * GRAVITY_M_S2 * 4.9 + 50.0
    assert values.std() == pytest.approx(30.0, rel=0.08)
    assert values.mean() == pytest.approx(expected, abs=4 * 30.0 / math.sqrt(len(values)))
    # In air (the boat's barometer) there is no water column.
    air = _frames(SensorConfig(pressure=replace(p, in_water=False, sigma_pa=0.0, bias_pa=0.0)), _body(down_m=0.0), 0.1)
    assert air[-1].pressure_pa == pytest.approx(101325.0)


def test_compass_reads_the_earth_field_in_the_body_frame() -> None:
    field = (0.2, 0.0, 0.4)
    cfg = SensorConfig(compass=CompassConfig(sigma_gauss=0.0, bias_gauss=(0.01, 0.0, 0.0), earth_field_ned_gauss=field))
    mag = _frames(cfg, _body(yaw_rad=math.radians(90.0)), 0.1)[-1].mag_frd_gauss
    # Heading east: magnetic north is on the left (-y).
    assert mag == pytest.approx([0.01, -0.2, 0.4], abs=1e-9)


def test_gps_position_noise_and_geodetic_conversion() -> None:
    exact = SensorConfig(gps=GpsConfig(horizontal_sigma_m=0.0, vertical_sigma_m=0.0, velocity_sigma_m_s=0.0))
    body = _body(down_m=0.0)
    body.north_m, body.east_m = 180.0, -140.0
    fix = _frames(exact, body, 0.1)[-1].gps
    assert fix is not None and fix.fix_type == 3
    n, e, d = pymap3d.geodetic2ned(fix.lat_deg, fix.lon_deg, fix.alt_m, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    assert (n, e, d) == pytest.approx((180.0, -140.0, 0.0), abs=0.01)

    noisy = SensorConfig(gps=GpsConfig(rate_hz=5.0, horizontal_sigma_m=0.5, vertical_sigma_m=1.0, bias_ned_m=(1.0, 0.0, 0.0)))
    fixes = _distinct([(f.gps.lat_deg, f.gps.lon_deg, f.gps.alt_m) for f in _frames(noisy, _body(down_m=0.0), 400.0, step_s=0.05)])
    ned = np.array([pymap3d.geodetic2ned(*f, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m) for f in fixes])
    assert len(ned) == pytest.approx(2000, abs=2)
    assert ned.std(axis=0) == pytest.approx([0.5, 0.5, 1.0], rel=0.07)
    assert ned.mean(axis=0) == pytest.approx([3.0 + 1.0, -2.0, 0.0], abs=0.1)


def test_gps_gauss_markov_error_is_correlated() -> None:
    cfg = SensorConfig(gps=GpsConfig(rate_hz=5.0, horizontal_sigma_m=0.5, correlation_time_s=2.0))
    fixes = _distinct([f.gps.lat_deg for f in _frames(cfg, _body(down_m=0.0), 400.0, step_s=0.05)])
    x = np.array(fixes) - np.mean(fixes)
    lag1 = float(np.dot(x[:-1], x[1:]) / np.dot(x, x))
    assert lag1 == pytest.approx(math.exp(-0.2 / 2.0), abs=0.05)


def test_gps_only_on_the_boat_and_dvl_only_on_the_auv() -> None:
    w = SimWorld(build_scenario(), seed=0)
    w.step(1.0)
    asv, auv = w.asv.sensors(), w.auv.sensors()
    assert auv.gps is None
    assert asv.gps is not None and asv.gps.fix_type == 3 and asv.gps.satellites > 6
    assert asv.dvl is None and auv.dvl is not None


def test_dvl_loses_bottom_lock_above_its_maximum_altitude() -> None:
    # 80 m of water: at 20 m depth the seabed is 60 m below, beyond the A50's 50 m.
    w = SimWorld(build_scenario(depth_m=80.0, tether_m=60.0, auv_start=(0.0, 0.0, 20.0)), seed=0)
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True))
    w.step(1.0)
    dvl = w.auv.sensors().dvl
    assert dvl is not None and not dvl.valid and dvl.altitude_m < 0
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True, depth_target_m=35.0))
    w.step(45.0)
    dvl = w.auv.sensors().dvl
    assert dvl is not None and dvl.valid
    assert dvl.altitude_m == pytest.approx(80.0 - w.auv.truth().position_ned[2], abs=0.1)


def test_dvl_ranges_to_an_obstacle_top_and_measures_ground_velocity() -> None:
    box = {"type": "box", "min": [-3.0, -3.0, 12.0], "max": [3.0, 3.0, 20.0]}
    cfg = SensorConfig(dvl=DvlSensorConfig(velocity_sigma_m_s=0.0, altitude_sigma_m=0.0, mount_yaw_rad=math.radians(45.0)))
    w = SimWorld(build_scenario(obstacles=[box], auv_start=(0.0, 0.0, 5.0), tether_m=6.0), current=(0.2, 0.0, 0.0), seed=0, auv_sensors=cfg)
    w.auv.set_demand(Demand(kind=K.DEPTH_HOLD, armed=True))
    w.step(0.5)
    dvl = w.auv.sensors().dvl
    assert dvl is not None and dvl.valid
    assert dvl.altitude_m == pytest.approx(12.0 - w.auv.truth().position_ned[2], abs=0.02)
    w.step(20.0)  # drifting with the current, heading north; DVL turned 45 deg to starboard
    dvl = w.auv.sensors().dvl
    v = w.auv.truth().velocity_ned
    c = math.cos(math.radians(45.0))
    assert dvl.velocity_frd[0] == pytest.approx(c * v[0], abs=1e-3)
    assert dvl.velocity_frd[1] == pytest.approx(-c * v[0], abs=1e-3)
    assert v[0] == pytest.approx(0.2, abs=0.01)


def test_battery_drains_and_sags_under_thrust() -> None:
    w = SimWorld(build_scenario(), seed=0)
    w.step(1.0)
    rest = w.auv.sensors()
    w.auv.set_demand(Demand(kind=K.MANUAL, armed=True, manual=(1.0, 0.0, 0.0, 0.0)))
    w.step(5.0)
    full = w.auv.sensors()
    assert full.battery_current_a > rest.battery_current_a + 30.0
    assert full.battery_voltage_v < rest.battery_voltage_v - 0.5
    assert 0 <= full.battery_remaining_pct <= 100
