"""The EKFs against the built-in simulator's ground truth, unpaced and in-process.

The physics is commanded directly (a GUIDED-style position+velocity target each control
step), so a 5-minute run takes seconds. The ROV's EKF is fed as the executor will feed it:
DVL reports from the simulator's Water Linked A50 emulation over loopback TCP through
``DvlA50Client`` (timestamps mapped from the DVL's Unix time to the vehicle's clock, as
SYSTEM_TIME allows), attitude and yaw rate as ArduSub's ATTITUDE reports them (10 Hz), and
depth from the Bar30 pressure. Truth is the world's (what SIM_STATE sends).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pymap3d

from coralguide.scenario import load_scenario
from hardware.dvl_a50 import DvlA50Client
from hardware.dvl_a50_protocol import VelocityReport
from hardware.ekf_boat import BoatEkf, BoatEkfConfig
from hardware.ekf_rov import RovEkf, RovEkfConfig, depth_from_pressure_m
from sitl.dvl_a50 import DvlA50Server
from sitl.interface import ControlKind, Demand
from sitl.physics.sensors import PressureConfig
from sitl.world import SimWorld

EPOCH_S = 1_765_000_000.0  # the DVL's Unix time at the vehicle's boot
CONTROL_DT_S = 0.02  # the autopilot loop (50 Hz)
ATTITUDE_PERIOD_S = 0.1  # ArduSub ATTITUDE at 10 Hz
BARRIER_S = 1.0  # sim seconds between synchronisations with the DVL client
WALL_LIMIT_S = 20.0  # per barrier: generous, two shared cores


@dataclass
class RovRun:
    distance_m: float = 0.0
    final_error_m: float = 0.0  # horizontal
    max_error_m: float = 0.0
    final_std_m: float = 0.0  # horizontal 1-sigma the EKF claims at the end
    max_normalised_error: float = 0.0  # max over time of |error| / sigma, per horizontal axis
    depth_rms_m: float = 0.0
    dvl_used: int = 0
    dvl_invalid: int = 0
    rejected: dict = field(default_factory=dict)
    resets: dict = field(default_factory=dict)
    client_parse_errors: int = 0
    sim_s: float = 0.0
    wall_s: float = 0.0

    @property
    def drift_pct(self) -> float:
        return 100.0 * self.final_error_m / self.distance_m


def _circle_target(t_s: float, centre: np.ndarray, radius_m: float, speed_m_s: float, phase0: float,
                   depth0_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    w = speed_m_s / radius_m
    a = phase0 + w * t_s
    pos = centre + radius_m * np.array([math.cos(a), math.sin(a), 0.0])
    vel = speed_m_s * np.array([-math.sin(a), math.cos(a), 0.0])
    pos[2] = depth0_m + 0.8 * math.sin(2 * math.pi * t_s / 60.0)
    vel[2] = 0.8 * 2 * math.pi / 60.0 * math.cos(2 * math.pi * t_s / 60.0)
    return pos, vel, math.atan2(vel[1], vel[0])


def run_rov(duration_s: float = 300.0, *, seed: int = 4, yaw_bias_rad: float = 0.0, yaw_noise_rad: float = 0.0,
            dropout_s: tuple[float, float] | None = (150.0, 170.0), config: RovEkfConfig = RovEkfConfig()) -> RovRun:
    """Fly the ROV round a 4 m circle (depth varying by +-0.8 m) for ``duration_s`` and dead-reckon
    it with RovEkf from its registration at the true start. ``yaw_bias_rad``/``yaw_noise_rad``
    add an AHRS heading error to what the EKF is told (the simulator's ATTITUDE is exact).
    ``dropout_s``: the DVL loses bottom lock between these sim times."""
    scenario = load_scenario("open")
    world = SimWorld(scenario, seed=seed)
    rng = np.random.default_rng(seed)
    auv, asv = world.vehicle("auv"), world.vehicle("asv")
    asv.set_demand(Demand(kind=ControlKind.HOLD_POSITION, armed=True))
    start = auv.truth().position_ned.copy()
    centre = start + np.array([0.0, 4.0, 0.0])
    phase0 = -math.pi / 2  # the start is on the circle
    sensor_offset_down_m = PressureConfig().sensor_offset_down_m  # the Bar30 sits 0.1 m above the reference point
    server = DvlA50Server("127.0.0.1", 0, epoch_offset_s=EPOCH_S)
    client = DvlA50Client("127.0.0.1", server.port, reconnect_min_s=0.05, reconnect_max_s=0.2).start()
    reports = client.queue(maxlen=10000, kinds=("velocity",))
    result = RovRun()
    wall0 = time.monotonic()
    try:
        _await(lambda: client.connected, server, world, auv)
        ekf = RovEkf(config, position_ned=start, time_s=world.time_s, yaw_rad=float(auv.truth().attitude_rpy_rad[2]))
        attitude_log: list[tuple[float, float, float, float]] = []  # t, roll, pitch, yaw as the AHRS reports
        next_attitude_s = world.time_s
        last_pos = start.copy()
        depth_errors = []
        chunk_events: list[tuple[float, int, tuple]] = []
        t_end = world.time_s + duration_s
        next_barrier = world.time_s + BARRIER_S
        while world.time_s < t_end - 1e-9:
            pos, vel, yaw = _circle_target(world.time_s, centre, 4.0, 0.35, phase0, start[2])
            auv.set_demand(Demand(kind=ControlKind.POSVEL, armed=True, target_position_ned=pos,
                                  target_velocity_ned=vel, target_yaw_rad=yaw))
            world.step(CONTROL_DT_S)
            now = world.time_s
            truth = auv.truth()
            sensors = auv.sensors()
            reading = sensors.dvl
            if dropout_s is not None and dropout_s[0] <= now < dropout_s[1]:
                reading = None
            server.update(now, reading, truth.attitude_rpy_rad)
            result.distance_m += float(np.linalg.norm((truth.position_ned - last_pos)[:2]))
            last_pos = truth.position_ned.copy()
            if now + 1e-9 >= next_attitude_s:
                next_attitude_s += ATTITUDE_PERIOD_S
                roll, pitch, yaw_true = (float(a) for a in truth.attitude_rpy_rad)
                yaw_ahrs = yaw_true + yaw_bias_rad + rng.normal(0.0, yaw_noise_rad) if yaw_noise_rad else yaw_true + yaw_bias_rad
                attitude_log.append((now, roll, pitch, yaw_ahrs))
                chunk_events.append((now, 0, (roll, pitch, yaw_ahrs, float(truth.angular_rate_frd_rad_s[2]))))
                depth = depth_from_pressure_m(sensors.pressure_pa) - sensor_offset_down_m
                chunk_events.append((now, 1, (depth,)))
            if now + 1e-9 >= next_barrier:
                next_barrier += BARRIER_S
                _barrier(client, server, world, auv)
                for message in reports.drain():
                    assert isinstance(message, VelocityReport)
                    if not message.velocity_valid or message.time_of_validity_us is None:
                        result.dvl_invalid += 1
                        continue
                    t_vehicle = message.time_of_validity_us / 1e6 - EPOCH_S
                    chunk_events.append((t_vehicle, 2, (message,)))
                chunk_events.sort(key=lambda e: (e[0], e[1]))
                for t_event, kind, data in chunk_events:
                    if kind == 0:
                        ekf.update_attitude(t_event, data[0], data[1], data[2], data[3])
                    elif kind == 1:
                        ekf.update_depth(t_event, data[0])
                    else:
                        report = data[0]
                        roll, pitch, yaw_at = _attitude_at(attitude_log, t_event)
                        if ekf.update_dvl(t_event, report.velocity_frd_m_s, roll, pitch, yaw_at, report.fom_m_s):
                            result.dvl_used += 1
                chunk_events.clear()
                ekf.predict(now)
                err = (ekf.position_ned - truth.position_ned)[:2]
                std = ekf.position_std_m[:2]
                result.max_error_m = max(result.max_error_m, float(np.linalg.norm(err)))
                depth_errors.append(float(ekf.position_ned[2] - truth.position_ned[2]))
                result.max_normalised_error = max(result.max_normalised_error, float(np.max(np.abs(err) / std)))
        err = (ekf.position_ned - auv.truth().position_ned)[:2]
        result.final_error_m = float(np.linalg.norm(err))
        result.final_std_m = float(np.linalg.norm(ekf.position_std_m[:2]))
        result.depth_rms_m = float(np.sqrt(np.mean(np.square(depth_errors))))
        result.rejected = dict(ekf.rejected)
        result.resets = dict(ekf.resets)
        result.client_parse_errors = client.counters.parse_errors
        result.sim_s = duration_s
    finally:
        client.close()
        server.close()
    result.wall_s = time.monotonic() - wall0
    return result


def _attitude_at(log: list[tuple[float, float, float, float]], t_s: float) -> tuple[float, float, float]:
    """The AHRS attitude at ``t_s``, interpolated between the reports around it (yaw unwrapped)."""
    for i in range(len(log) - 1, -1, -1):
        if log[i][0] <= t_s:
            break
    else:
        return log[0][1:]
    if i == len(log) - 1:
        return log[i][1:]
    t0, r0, p0, y0 = log[i]
    t1, r1, p1, y1 = log[i + 1]
    f = (t_s - t0) / (t1 - t0) if t1 > t0 else 0.0
    dy = math.remainder(y1 - y0, 2 * math.pi)
    return r0 + f * (r1 - r0), p0 + f * (p1 - p0), y0 + f * dy


def _await(predicate, server: DvlA50Server, world: SimWorld, auv) -> None:
    """Serve the DVL's sockets at the current sim time until ``predicate()`` (bounded)."""
    deadline = time.monotonic() + WALL_LIMIT_S
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError("the DVL client did not keep up with the simulator")
        server.update(world.time_s, auv.sensors().dvl, auv.truth().attitude_rpy_rad)
        time.sleep(0.001)


def _barrier(client: DvlA50Client, server: DvlA50Server, world: SimWorld, auv) -> None:
    """Every report the server has sent has reached the client: a get_config round trip
    (TCP keeps order, so its answer comes after them)."""
    pending = client.request("get_config")
    _await(pending.done, server, world, auv)
    pending.wait(0.0)


@dataclass
class BoatRun:
    rms_error_m: float = 0.0
    max_error_m: float = 0.0
    gps_rms_error_m: float = 0.0  # the raw fixes' error, for comparison
    outlier_rejected: bool = False
    rejected: dict = field(default_factory=dict)
    distance_m: float = 0.0


def run_boat(duration_s: float = 300.0, *, seed: int = 5, outlier_at_s: float = 120.0, outlier_m: float = 25.0,
             config: BoatEkfConfig = BoatEkfConfig()) -> BoatRun:
    """Sail the boat round a 3 m circle at 0.5 m/s; feed BoatEkf the simulated GPS (5 Hz, with
    its velocity) and heading (10 Hz); one fix at ``outlier_at_s`` is moved ``outlier_m`` north."""
    scenario = load_scenario("open")
    world = SimWorld(scenario, seed=seed)
    auv, asv = world.vehicle("auv"), world.vehicle("asv")
    auv.set_demand(Demand(kind=ControlKind.HOLD_POSITION, armed=True))
    o = scenario.origin
    ekf = BoatEkf(config, origin=o)
    start = asv.truth().position_ned.copy()
    centre = start + np.array([3.0, 0.0, 0.0])
    result = BoatRun()
    errors, gps_errors = [], []
    last_fix = None
    next_heading_s = world.time_s
    outlier_sent = False
    last_pos = start.copy()
    t_end = world.time_s + duration_s
    while world.time_s < t_end - 1e-9:
        t = world.time_s
        w = 0.5 / 3.0
        a = math.pi + w * t
        pos = centre + 3.0 * np.array([math.cos(a), math.sin(a), 0.0])
        vel = 0.5 * np.array([-math.sin(a), math.cos(a), 0.0])
        asv.set_demand(Demand(kind=ControlKind.POSVEL, armed=True, target_position_ned=pos, target_velocity_ned=vel,
                              target_yaw_rad=math.atan2(vel[1], vel[0])))
        world.step(CONTROL_DT_S)
        now = world.time_s
        truth = asv.truth()
        result.distance_m += float(np.linalg.norm((truth.position_ned - last_pos)[:2]))
        last_pos = truth.position_ned.copy()
        gps = asv.sensors().gps
        if now + 1e-9 >= next_heading_s:
            next_heading_s += ATTITUDE_PERIOD_S
            ekf.update_heading(now, float(truth.attitude_rpy_rad[2]))
        if gps is not None and (last_fix is None or (gps.lat_deg, gps.lon_deg) != last_fix):
            last_fix = (gps.lat_deg, gps.lon_deg)
            lat = gps.lat_deg
            if not outlier_sent and now >= outlier_at_s:
                outlier_sent = True
                before = ekf.rejected.get("gps", 0)
                n, e = ekf.to_plan_ned(gps.lat_deg, gps.lon_deg)
                lat = float(pymap3d.ned2geodetic(n + outlier_m, e, 0.0, o.lat_deg, o.lon_deg, o.alt_m)[0])
                ekf.update_gps(now, lat, gps.lon_deg, gps.eph_m, velocity_ned=gps.velocity_ned)
                result.outlier_rejected = ekf.rejected.get("gps", 0) == before + 1
            else:
                ekf.update_gps(now, lat, gps.lon_deg, gps.eph_m, velocity_ned=gps.velocity_ned)
                n, e = ekf.to_plan_ned(gps.lat_deg, gps.lon_deg)
                gps_errors.append(math.hypot(n - truth.position_ned[0], e - truth.position_ned[1]))
            if now > 5.0:
                errors.append(float(np.linalg.norm((ekf.position_ned - truth.position_ned)[:2])))
    result.rms_error_m = float(np.sqrt(np.mean(np.square(errors))))
    result.max_error_m = float(np.max(errors))
    result.gps_rms_error_m = float(np.sqrt(np.mean(np.square(gps_errors))))
    result.rejected = dict(ekf.rejected)
    return result
