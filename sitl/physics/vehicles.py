"""The two simulated vehicles as the MAVLink personality sees them (``SimVehicle``).

``SimAuv`` is a BlueROV2 under ArduSub (``SubController`` -> vectored mixer -> six T200s),
``SimAsv`` a BlueBoat under ArduRover (``BoatController`` -> skid-steer mixer -> two
T200s). Each owns its rigid body, battery and sensors; the world steps them with the
tether force and the current, then resolves contacts. ``set_motor_override`` bypasses
the controller with raw motor outputs (ArduPilot JSON SITL, motor tests).

Faults the simulator can inject: ``set_thruster_efficiency`` (a fouled or dead
thruster: its thrust and current scaled), ``battery.drain_factor`` / ``battery.set_charge``,
``set_gps_lost`` and ``set_dvl_state`` (the sensors' own failures).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind, Demand, SensorFrame, Truth
from sitl.physics.battery import Battery, BatteryParams
from sitl.physics.boat import BoatDynamics, BoatParams, skid_mix
from sitl.physics.body import RigidBody
from sitl.physics.control import BoatControlParams, BoatController, SubControlParams, SubController
from sitl.physics.rov import RovDynamics, RovParams, vectored_mix
from sitl.physics.sensors import DVL_DROPOUT, DVL_NO_LOCK, DVL_OK, RangeDown, SensorConfig, SensorSuite
from sitl.physics.waves import WaveField, WaveMotion

Triple = tuple[float, float, float]
WAVE_RATE_HZ = 50.0


def _as_floats(v: object) -> Triple | None:
    if v is None:
        return None
    a, b, c = v  # type: ignore[misc]
    return (float(a), float(b), float(c))


def _snapshot(demand: Demand) -> Demand:
    """A private copy with plain-float targets (cheap to read every physics step)."""
    out = copy.copy(demand)  # dataclasses.replace costs several times more, 100 times a second
    out.target_position_ned = _as_floats(demand.target_position_ned)  # type: ignore[assignment]
    out.target_velocity_ned = _as_floats(demand.target_velocity_ned)  # type: ignore[assignment]
    m = demand.manual
    out.manual = (float(m[0]), float(m[1]), float(m[2]), float(m[3]))
    return out


class _SimVehicleBase:
    """What both vehicles share: demand, override, battery, sensors, truth."""

    name: str
    body: RigidBody
    dynamics: Any  # RovDynamics or BoatDynamics
    controller: Any  # SubController or BoatController

    def __init__(self, name: str, radius_m: float, attach_offset_ned: Triple, battery: BatteryParams,
                 sensors: SensorConfig, origin: GeoPoint, seed: int, range_down: RangeDown) -> None:
        self.name = name
        self.radius_m = float(radius_m)
        self.attach_offset_ned = tuple(float(x) for x in attach_offset_ned)
        self.battery = Battery(battery)
        self._demand = Demand()
        self._override: tuple[float, ...] | None = None
        self._efficiency: tuple[float, ...] | None = None
        self._time_s = 0.0
        self._sensors = SensorSuite(sensors, origin, seed, range_down)
        self._sensors.sample(0.0, self.body, self.battery)

    @property
    def motor_outputs(self) -> tuple[float, ...]:
        """Motor outputs in -1..1: the ROV's motors 1-6 (PWM = 1500 + 400 * output on
        ArduSub), the boat's (left, right) = SERVO1 ThrottleLeft, SERVO3 ThrottleRight."""
        return self.dynamics.outputs

    @property
    def position_target_ned(self) -> Triple | None:
        """The controller's current (shaped) position command, if it flies to one."""
        return self.controller.position_target_ned

    def target_reached(self) -> bool:
        return self.controller.target_reached(self.body)

    # ---------------------------------------------------------------- SimVehicle protocol

    def set_demand(self, demand: Demand) -> None:
        """Replace the controller's demand; takes effect from the next physics step."""
        self._demand = _snapshot(demand)

    @property
    def demand(self) -> Demand:
        """The demand in force (a private copy of the last one set)."""
        return self._demand

    def truth(self) -> Truth:
        """Ground truth now (body rates taken as the Euler rates: small angles)."""
        b = self.body
        return Truth(
            time_s=self._time_s,
            position_ned=np.array([b.north_m, b.east_m, b.down_m]),
            velocity_ned=np.array([b.vn, b.ve, b.vd]),
            attitude_rpy_rad=np.array([b.roll_rad, b.pitch_rad, b.yaw_rad]),
            angular_rate_frd_rad_s=np.array([b.roll_rate_rad_s, b.pitch_rate_rad_s, b.yaw_rate_rad_s]),
            accel_ned_m_s2=np.array([b.acc_n, b.acc_e, b.acc_d]),
        )

    def sensors(self) -> SensorFrame:
        """The latest noisy readings (each sensor held between its samples)."""
        return self._sensors.frame()

    # ---------------------------------------------------------------- extras for the personality

    def set_thruster_efficiency(self, efficiency: dict[int, float]) -> None:
        """Scale motor ``n`` (1-based, as ``motor_outputs``) by ``efficiency[n]`` (0 = dead); {} restores all."""
        count = len(self.dynamics.outputs)
        bad = [n for n in efficiency if not 1 <= n <= count]
        if bad:
            raise ValueError(f"{self.name} has motors 1..{count}, not {bad}")
        if not efficiency:
            self._efficiency = None
            return
        self._efficiency = tuple(min(max(float(efficiency.get(n, 1.0)), 0.0), 1.0) for n in range(1, count + 1))

    def set_gps_lost(self, lost: bool) -> None:
        """No GPS fix at all while ``lost`` (jamming, a swamped antenna)."""
        self._sensors.gps_lost = bool(lost)

    def set_dvl_state(self, state: str) -> None:
        """The DVL "ok", silent ("dropout") or without bottom lock ("no_lock")."""
        if state not in (DVL_OK, DVL_DROPOUT, DVL_NO_LOCK):
            raise ValueError(f"DVL state {state!r}: use {DVL_OK!r}, {DVL_DROPOUT!r} or {DVL_NO_LOCK!r}")
        self._sensors.dvl_state = state

    @property
    def dvl_state(self) -> str:
        return self._sensors.dvl_state

    def _apply_efficiency(self, out: tuple[float, ...]) -> tuple[float, ...]:
        eff = self._efficiency
        if eff is None:
            return out
        return tuple(o * e for o, e in zip(out, eff))

    def set_motor_override(self, outputs: tuple[float, ...] | None) -> None:
        """Drive the motors directly with outputs in -1..1 (None: back to the controller)."""
        self._override = None if outputs is None else tuple(max(-1.0, min(1.0, float(o))) for o in outputs)

    @property
    def time_s(self) -> float:
        return self._time_s

    def attach_point_ned(self) -> Triple:
        """Where the tether is fastened, NED m (offset not rotated: the planner's convention)."""
        b, o = self.body, self.attach_offset_ned
        return (b.north_m + o[0], b.east_m + o[1], b.down_m + o[2])

    def velocity_ned(self) -> Triple:
        b = self.body
        return (b.vn, b.ve, b.vd)

    def _after_step(self, time_s: float, current_a: float, dt_s: float) -> None:
        self._time_s = time_s
        self.battery.draw(current_a, dt_s)

    def sample_sensors(self) -> None:
        """Take the sensor readings due now (the world calls this after contacts)."""
        self._sensors.sample(self._time_s, self.body, self.battery)


class SimAuv(_SimVehicleBase):
    """A BlueROV2 (vectored frame) under an ArduSub-shaped controller."""

    def __init__(
        self,
        start_ned: Triple,
        start_yaw_rad: float,
        *,
        origin: GeoPoint,
        seed: int,
        range_down: RangeDown,
        radius_m: float = 0.35,
        attach_offset_ned: Triple = (0.0, 0.0, -0.1),
        params: RovParams | None = None,
        control: SubControlParams | None = None,
        sensors: SensorConfig | None = None,
        battery: BatteryParams | None = None,
        name: str = "auv",
    ) -> None:
        self.params = params or RovParams()
        self.dynamics = RovDynamics(self.params, float(start_ned[0]), float(start_ned[1]), float(start_ned[2]),
                                    float(start_yaw_rad), tether_arm_up_m=-float(attach_offset_ned[2]))
        self.body = self.dynamics.body
        self.controller = SubController(control)
        super().__init__(name, radius_m, attach_offset_ned, battery or BatteryParams(),
                         sensors or SensorConfig.auv(), origin, seed, range_down)

    def step(self, dt_s: float, time_after_s: float, external_ned_n: Triple, current_ned_m_s: Triple) -> None:
        """One physics step: controller (or override), mixer, dynamics, battery."""
        if self._override is not None:
            out = (self._override + (0.0,) * 6)[:6]
        elif not self._demand.armed or self._demand.kind is ControlKind.IDLE:
            self.controller.update(self._demand, self.body, dt_s)
            out = (0.0,) * 6
        else:
            fwd, lat, vert, yaw = self.controller.update(self._demand, self.body, dt_s)
            out = vectored_mix(fwd, lat, vert, yaw, self.controller.roll_output(self._demand, self.body))
        self.dynamics.set_outputs(self._apply_efficiency(out))
        self.dynamics.step(dt_s, external_ned_n, current_ned_m_s)
        self._after_step(time_after_s, self.dynamics.supply_current_a(), dt_s)


class SimAsv(_SimVehicleBase):
    """A BlueBoat (skid steering) under an ArduRover-shaped controller, on the surface."""

    def __init__(
        self,
        start_ned: Triple,
        start_yaw_rad: float,
        *,
        origin: GeoPoint,
        seed: int,
        range_down: RangeDown,
        radius_m: float = 0.6,
        attach_offset_ned: Triple = (0.0, 0.0, 0.15),
        params: BoatParams | None = None,
        control: BoatControlParams | None = None,
        sensors: SensorConfig | None = None,
        battery: BatteryParams | None = None,
        name: str = "asv",
        waves: WaveField | None = None,
    ) -> None:
        self.params = params or BoatParams()
        self.waves = waves if waves is not None and not waves.calm else None
        self.wave_motion = WaveMotion()
        self._next_wave_s = 0.0
        self.dynamics = BoatDynamics(self.params, float(start_ned[0]), float(start_ned[1]), float(start_yaw_rad))
        self.body = self.dynamics.body
        self.controller = BoatController(control)
        super().__init__(name, radius_m, attach_offset_ned, battery or BatteryParams(),
                         sensors or SensorConfig.asv(), origin, seed, range_down)

    def step(self, dt_s: float, time_after_s: float, external_ned_n: Triple, current_ned_m_s: Triple) -> None:
        """One physics step: controller (or override), skid mixer, dynamics, battery."""
        if self._override is not None:
            out = (self._override + (0.0, 0.0))[:2]
        else:
            throttle, steering = self.controller.update(self._demand, self.body, dt_s)
            out = skid_mix(throttle, steering) if (throttle or steering) else (0.0, 0.0)
        self.dynamics.set_outputs(self._apply_efficiency(out))  # type: ignore[arg-type]
        self.dynamics.step(dt_s, external_ned_n, (current_ned_m_s[0], current_ned_m_s[1], 0.0))
        if self.waves is not None and time_after_s + 1e-9 >= self._next_wave_s:
            # The waves are sampled at WAVE_RATE_HZ (as fast as the IMU), held in between.
            self._next_wave_s = time_after_s + 1.0 / WAVE_RATE_HZ
            b = self.body
            w = self.wave_motion = self.waves.motion(time_after_s, b.north_m, b.east_m, b.yaw_rad)
            b.set_attitude(w.roll_rad, w.pitch_rad, w.roll_rate_rad_s, w.pitch_rate_rad_s)
        self._after_step(time_after_s, self.dynamics.supply_current_a(), dt_s)

    def truth(self) -> Truth:
        """Ground truth now, riding the waves (heave on top of the hull's surface position)."""
        truth = super().truth()
        if self.waves is not None:
            w = self.wave_motion
            truth.position_ned[2] += w.heave_down_m
            truth.velocity_ned[2] += w.heave_rate_m_s
            truth.accel_ned_m_s2[2] += w.heave_accel_m_s2
        return truth

    def sample_sensors(self) -> None:
        """Take the sensor readings due now, with the wave heave."""
        w = self.wave_motion
        heave = (w.heave_down_m, w.heave_rate_m_s, w.heave_accel_m_s2) if self.waves is not None else None
        self._sensors.sample(self._time_s, self.body, self.battery, heave)

