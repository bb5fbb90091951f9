"""Simulated sensors of one vehicle: IMU, compass, pressure, GPS, DVL and battery monitor.

Each sensor samples the vehicle's true state at its own rate (sample and hold) and adds
a constant bias plus white Gaussian noise of a configured standard deviation; the GPS
position error can instead be a first-order Gauss-Markov process (``correlation_time_s``).
Every sensor draws from its own seeded stream and samples on a fixed grid of simulated
time, so readings depend only on the seed and the simulated time, never on how often
``frame()`` is asked.

Conventions: body axes FRD, NED world, specific force as an accelerometer reads it
(about (0, 0, -9.81) m/s^2 at rest, tilted with the hull), magnetic field in gauss,
absolute pressure in Pa. The IMU, compass and DVL see the hull's roll and pitch (and a
boat's wave heave, passed to ``sample``).

Faults (``gps_lost``, ``dvl_state``) are switched by the simulator's fault injector: no
GPS fix at all, and a DVL that sends nothing ("dropout") or reports no bottom lock
("no_lock").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from coralguide.geodesy import GeoPoint, plan_to_geodetic
from sitl.interface import DvlReading, GpsFix, SensorFrame
from sitl.physics.battery import Battery
from sitl.physics.body import RigidBody, ned_to_frd
from sitl.physics.noise import NormalStream, spawn_streams

GRAVITY_M_S2 = 9.80665
AIR_DENSITY_KG_M3 = 1.225
Triple = tuple[float, float, float]
# (north_m, east_m, down_m, max_range_m) -> distance straight down, inf beyond the maximum
RangeDown = Callable[[float, float, float, float], float]
# What an A50 reports for the figure of merit while it has no bottom lock.
NO_LOCK_FOM_M_S = 2.7
NO_LOCK_ALTITUDE_M = -1.0
DVL_OK, DVL_DROPOUT, DVL_NO_LOCK = "ok", "dropout", "no_lock"


@dataclass(frozen=True)
class ImuConfig:
    """Accelerometer and gyro (noise per sample, bias constant), FRD."""

    rate_hz: float = 50.0
    accel_sigma_m_s2: float = 0.02
    accel_bias_m_s2: Triple = (0.0, 0.0, 0.0)
    gyro_sigma_rad_s: float = 0.002
    gyro_bias_rad_s: Triple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CompassConfig:
    """Magnetometer: the earth's field rotated into the body, plus hard-iron bias and noise.

    The default field is roughly the North Sea's (56 N, 2 E): 0.17 G horizontal, 0.47 G
    down, declination about -1 degree.
    """

    rate_hz: float = 25.0
    sigma_gauss: float = 0.002
    bias_gauss: Triple = (0.0, 0.0, 0.0)
    earth_field_ned_gauss: Triple = (0.17, -0.003, 0.47)


@dataclass(frozen=True)
class PressureConfig:
    """Absolute pressure at the sensor: a Bar30 (MS5837-30BA) in water, the autopilot's
    barometer in air (``in_water`` False: atmosphere only).

    Defaults: 0.2 mbar (20 Pa, 2 mm of water) noise, fresh water of 1000 kg/m^3 (ArduSub
    turns pressure into depth with BARO_SPEC_GRAV 1.0), sensor 0.1 m above the centre.
    """

    rate_hz: float = 25.0
    in_water: bool = True
    sigma_pa: float = 20.0
    bias_pa: float = 0.0
    atmosphere_pa: float = 101325.0
    water_density_kg_m3: float = 1000.0
    sensor_offset_down_m: float = -0.1
    temperature_c: float = 15.0
    temperature_sigma_c: float = 0.01


@dataclass(frozen=True)
class GpsConfig:
    """A u-blox-class receiver with a 3D fix (the boat's; the submerged AUV has none).

    ``correlation_time_s`` 0 gives white position noise; above 0 the position error is a
    Gauss-Markov process with that correlation time and the sigmas as its steady spread
    (starting from a draw of that spread, as a receiver has its error from the first fix),
    plus white noise of ``white_sigma_m`` per horizontal axis.

    ``rtk_float_s``: None for a standalone receiver (GPS_RAW_INT fix type 3); a number for an
    RTK receiver, which reports fix type 5 (RTK float) for that long after it gets (or gets
    back) its fix, with ``rtk_float_white_m`` of extra white noise per horizontal axis while
    its ambiguities are unresolved, then 6 (RTK fixed). ``eph_m`` stays what the receiver
    reports as HDOP-scaled accuracy: ArduPilot sends HDOP there, which RTK does not improve.
    """

    rate_hz: float = 5.0
    horizontal_sigma_m: float = 0.3
    vertical_sigma_m: float = 0.6
    correlation_time_s: float = 0.0
    white_sigma_m: float = 0.0
    bias_ned_m: Triple = (0.0, 0.0, 0.0)
    velocity_sigma_m_s: float = 0.05
    satellites: int = 14
    eph_m: float = 0.8
    epv_m: float = 1.2
    rtk_float_s: float | None = None
    rtk_float_white_m: float = 0.3


@dataclass(frozen=True)
class DvlSensorConfig:
    """Bottom-tracking DVL (Water Linked A50 figures): lock between ``min_altitude_m`` and
    ``max_altitude_m`` above the seabed or an obstacle top straight below.

    ``mount_yaw_rad`` is the clockwise angle from vehicle forward to DVL forward; readings
    are in the DVL frame. The figure of merit reported is ``velocity_sigma_m_s``.
    ``scale_factor`` multiplies the measured velocity (sound-speed and calibration error:
    1.005 reads 0.5 % fast).
    """

    rate_hz: float = 10.0
    velocity_sigma_m_s: float = 0.005
    velocity_bias_m_s: Triple = (0.0, 0.0, 0.0)
    altitude_sigma_m: float = 0.01
    min_altitude_m: float = 0.05
    max_altitude_m: float = 50.0
    mount_yaw_rad: float = 0.0
    scale_factor: float = 1.0


@dataclass(frozen=True)
class BatterySensorConfig:
    """Power module readings."""

    rate_hz: float = 10.0
    voltage_sigma_v: float = 0.01
    voltage_bias_v: float = 0.0
    current_sigma_a: float = 0.05
    current_bias_a: float = 0.0


@dataclass(frozen=True)
class SensorConfig:
    """Which sensors a vehicle has and how they err. ``gps``/``dvl`` None: not fitted."""

    imu: ImuConfig = field(default_factory=ImuConfig)
    compass: CompassConfig = field(default_factory=CompassConfig)
    pressure: PressureConfig = field(default_factory=PressureConfig)
    battery: BatterySensorConfig = field(default_factory=BatterySensorConfig)
    gps: GpsConfig | None = None
    dvl: DvlSensorConfig | None = None

    @classmethod
    def auv(cls) -> "SensorConfig":
        """BlueROV2: IMU, compass, Bar30, A50 DVL, no GPS."""
        return cls(dvl=DvlSensorConfig())

    @classmethod
    def asv(cls) -> "SensorConfig":
        """BlueBoat: IMU, compass, air barometer, GPS, no DVL."""
        return cls(pressure=PressureConfig(in_water=False, sensor_offset_down_m=-0.2), gps=GpsConfig())


class _Schedule:
    """Fixed sampling grid: due at k / rate_hz; never bursts after a long gap."""

    __slots__ = ("period_s", "next_s")

    def __init__(self, rate_hz: float) -> None:
        if rate_hz <= 0:
            raise ValueError("sensor rates must be positive")
        self.period_s = 1.0 / rate_hz
        self.next_s = 0.0

    def due(self, time_s: float) -> bool:
        if time_s + 1e-9 < self.next_s:
            return False
        self.next_s += self.period_s
        if self.next_s <= time_s:
            self.next_s = time_s + self.period_s
        return True


def _noisy3(stream: NormalStream, sigma: float, bias: Triple, x: float, y: float, z: float) -> Triple:
    return (
        x + bias[0] + sigma * stream.next(),
        y + bias[1] + sigma * stream.next(),
        z + bias[2] + sigma * stream.next(),
    )


class SensorSuite:
    """All sensors of one vehicle; ``sample`` after each physics step, ``frame`` to read.

    ``range_down`` answers the distance straight down from a NED point to the seabed or
    an obstacle top (``inf`` beyond the given maximum); the DVL uses it.
    """

    def __init__(
        self,
        config: SensorConfig,
        origin: GeoPoint,
        seed: int,
        range_down: RangeDown,
    ) -> None:
        self.config = config
        self.origin = origin
        self._range_down = range_down
        s = spawn_streams(seed, 7)
        self._s_imu, self._s_mag, self._s_press, self._s_bat, self._s_gps, self._s_gps_vel, self._s_dvl = s
        c = config
        self._t_imu = _Schedule(c.imu.rate_hz)
        self._t_mag = _Schedule(c.compass.rate_hz)
        self._t_press = _Schedule(c.pressure.rate_hz)
        self._t_bat = _Schedule(c.battery.rate_hz)
        self._t_gps = _Schedule(c.gps.rate_hz) if c.gps else None
        self._t_dvl = _Schedule(c.dvl.rate_hz) if c.dvl else None
        self._schedules = [t for t in (self._t_imu, self._t_mag, self._t_press, self._t_bat, self._t_gps, self._t_dvl) if t]
        self._next_due_s = 0.0
        # Linearised geodetic conversion about the origin: exact to millimetres over the
        # few hundred metres of a scenario, and ~100x cheaper than the exact one per fix.
        probe = plan_to_geodetic((100.0, 100.0, 0.0), origin)
        self._deg_per_m_n = (probe.lat_deg - origin.lat_deg) / 100.0
        self._deg_per_m_e = (probe.lon_deg - origin.lon_deg) / 100.0
        self._gps_err = [0.0, 0.0, 0.0]
        self._gps_first = True
        self._rtk_since_s: float | None = None  # when the RTK receiver (re)gained its fix
        self._accel: Triple = (0.0, 0.0, -GRAVITY_M_S2)
        self._gyro: Triple = (0.0, 0.0, 0.0)
        self._mag: Triple = c.compass.earth_field_ned_gauss
        self._pressure_pa = c.pressure.atmosphere_pa
        self._temperature_c = c.pressure.temperature_c
        self._voltage_v = 0.0
        self._current_a = 0.0
        self._remaining_pct = 100
        self._gps: GpsFix | None = None
        self._dvl: DvlReading | None = None
        self._time_s = 0.0
        self.gps_lost = False
        self.dvl_state = DVL_OK

    # ------------------------------------------------------------------ sampling

    def sample(self, time_s: float, body: RigidBody, battery: Battery, heave: tuple[float, float, float] | None = None) -> None:
        """Take the readings that are due at ``time_s`` from the true state; ``heave`` is a
        boat's wave heave (down m, m/s, m/s^2) on top of the body's."""
        self._time_s = time_s
        if time_s + 1e-9 < self._next_due_s:
            return
        c = self.config
        roll, pitch, yaw = body.roll_rad, body.pitch_rad, body.yaw_rad
        heave_d, heave_vd, heave_ad = heave if heave is not None else (0.0, 0.0, 0.0)
        if self._t_imu.due(time_s):
            i = c.imu
            fx, fy, fz = ned_to_frd(roll, pitch, yaw, body.acc_n, body.acc_e, body.acc_d + heave_ad - GRAVITY_M_S2)
            self._accel = _noisy3(self._s_imu, i.accel_sigma_m_s2, i.accel_bias_m_s2, fx, fy, fz)
            self._gyro = _noisy3(self._s_imu, i.gyro_sigma_rad_s, i.gyro_bias_rad_s,
                                 body.roll_rate_rad_s, body.pitch_rate_rad_s, body.yaw_rate_rad_s)  # fmt: skip
        if self._t_mag.due(time_s):
            m = c.compass
            bx, by, bz = ned_to_frd(roll, pitch, yaw, *m.earth_field_ned_gauss)
            self._mag = _noisy3(self._s_mag, m.sigma_gauss, m.bias_gauss, bx, by, bz)
        if self._t_press.due(time_s):
            p = c.pressure
            pressure = p.atmosphere_pa
            if p.in_water:
                depth = max(body.down_m + p.sensor_offset_down_m, 0.0)
                pressure += p.water_density_kg_m3 * GRAVITY_M_S2 * depth
            else:
                pressure += AIR_DENSITY_KG_M3 * GRAVITY_M_S2 * heave_d  # a barometer riding the waves
            self._pressure_pa = pressure + p.bias_pa + p.sigma_pa * self._s_press.next()
            self._temperature_c = p.temperature_c + p.temperature_sigma_c * self._s_press.next()
        if self._t_bat.due(time_s):
            b = c.battery
            self._voltage_v = battery.voltage_v + b.voltage_bias_v + b.voltage_sigma_v * self._s_bat.next()
            self._current_a = battery.current_a + b.current_bias_a + b.current_sigma_a * self._s_bat.next()
            self._remaining_pct = battery.remaining_pct
        if self._t_gps is not None and self._t_gps.due(time_s):
            if self.gps_lost:
                self._rtk_since_s = None
            elif self._rtk_since_s is None:
                self._rtk_since_s = time_s
            gps = self._sample_gps(body, heave_d, heave_vd, time_s)
            self._gps = None if self.gps_lost else gps
        if self._t_dvl is not None and self._t_dvl.due(time_s):
            dvl = self._sample_dvl(body)
            if self.dvl_state == DVL_DROPOUT:
                dvl = None
            elif self.dvl_state == DVL_NO_LOCK:
                dvl = DvlReading(velocity_frd=np.zeros(3), altitude_m=NO_LOCK_ALTITUDE_M, valid=False, fom_m_s=NO_LOCK_FOM_M_S)
            self._dvl = dvl
        self._next_due_s = min(t.next_s for t in self._schedules)

    def _sample_gps(self, body: RigidBody, heave_down_m: float = 0.0, heave_vd: float = 0.0, time_s: float = 0.0) -> GpsFix:
        g = self.config.gps
        assert g is not None
        err = self._gps_err
        sig = (g.horizontal_sigma_m, g.horizontal_sigma_m, g.vertical_sigma_m)
        if g.correlation_time_s > 0.0:
            if self._gps_first:
                phi, kick = 0.0, 1.0  # the stationary spread from the first fix
            else:
                phi = math.exp(-self._t_gps.period_s / g.correlation_time_s)  # type: ignore[union-attr]
                kick = math.sqrt(1.0 - phi * phi)
            for k in range(3):
                err[k] = phi * err[k] + kick * sig[k] * self._s_gps.next()
        else:
            for k in range(3):
                err[k] = sig[k] * self._s_gps.next()
        self._gps_first = False
        white_n = white_e = 0.0
        if g.white_sigma_m > 0.0:
            white_n, white_e = g.white_sigma_m * self._s_gps.next(), g.white_sigma_m * self._s_gps.next()
        fix_type = 3
        if g.rtk_float_s is not None:
            floating = self._rtk_since_s is None or time_s - self._rtk_since_s < g.rtk_float_s
            fix_type = 5 if floating else 6
            if floating:
                white_n += g.rtk_float_white_m * self._s_gps.next()
                white_e += g.rtk_float_white_m * self._s_gps.next()
        n = body.north_m + g.bias_ned_m[0] + err[0] + white_n
        e = body.east_m + g.bias_ned_m[1] + err[1] + white_e
        d = body.down_m + heave_down_m + g.bias_ned_m[2] + err[2]
        o = self.origin
        sv = g.velocity_sigma_m_s
        vel = np.array(
            [body.vn + sv * self._s_gps_vel.next(), body.ve + sv * self._s_gps_vel.next(), body.vd + heave_vd + sv * self._s_gps_vel.next()]
        )
        return GpsFix(
            lat_deg=o.lat_deg + n * self._deg_per_m_n,
            lon_deg=o.lon_deg + e * self._deg_per_m_e,
            alt_m=o.alt_m - d,
            velocity_ned=vel,
            fix_type=fix_type,
            satellites=g.satellites,
            eph_m=g.eph_m,
            epv_m=g.epv_m,
        )

    def _sample_dvl(self, body: RigidBody) -> DvlReading:
        dv = self.config.dvl
        assert dv is not None
        s = self._s_dvl
        altitude = self._range_down(body.north_m, body.east_m, body.down_m, dv.max_altitude_m)
        # Draw the same number of samples whatever the lock, so the stream stays aligned.
        z = (s.next(), s.next(), s.next(), s.next())
        if not (dv.min_altitude_m <= altitude <= dv.max_altitude_m):
            return DvlReading(velocity_frd=np.zeros(3), altitude_m=NO_LOCK_ALTITUDE_M, valid=False, fom_m_s=NO_LOCK_FOM_M_S)
        fwd, rgt, dwn = body.body_velocity_ground()
        cm, sm = math.cos(dv.mount_yaw_rad), math.sin(dv.mount_yaw_rad)
        vx, vy = cm * fwd + sm * rgt, -sm * fwd + cm * rgt
        sig = dv.velocity_sigma_m_s
        b = dv.velocity_bias_m_s
        k = dv.scale_factor
        vel = np.array([k * vx + b[0] + sig * z[0], k * vy + b[1] + sig * z[1], k * dwn + b[2] + sig * z[2]])
        return DvlReading(
            velocity_frd=vel,
            altitude_m=max(altitude + dv.altitude_sigma_m * z[3], 0.0),
            valid=True,
            fom_m_s=sig,
        )

    # ------------------------------------------------------------------ reading

    def frame(self) -> SensorFrame:
        """The latest reading of every sensor (held between samples)."""
        return SensorFrame(
            time_s=self._time_s,
            accel_frd_m_s2=np.array(self._accel),
            gyro_frd_rad_s=np.array(self._gyro),
            mag_frd_gauss=np.array(self._mag),
            pressure_pa=self._pressure_pa,
            temperature_c=self._temperature_c,
            battery_voltage_v=self._voltage_v,
            battery_current_a=self._current_a,
            battery_remaining_pct=self._remaining_pct,
            gps=self._gps,
            dvl=self._dvl,
        )
