"""The error of the autopilot's position estimate: what the EKF believes, against the truth.

The simulator does not run an EKF. Each autopilot reports the physics' truth plus the
error of one of these seeded models, and flies on that belief: LOCAL_POSITION_NED,
GLOBAL_POSITION_INT, VFR_HUD, ATTITUDE's yaw, home, mission arrivals and GUIDED
targets are in the believed frame, and the demand handed to the physics is shifted
back by the error (``to_physics``), so the vehicle really ends up where its estimate
is wrong. SIM_STATE and SIMSTATE keep the truth.

- ``DvlDeadReckoning`` (the BlueROV2, no GPS): while the DVL has bottom lock the EKF
  integrates ``(1 + s) R(h) v + b(t)``: a DVL scale error ``s`` (also applied to the DVL's
  own readings, so a ground station's EKF fusing the A50 stream shares it), a heading
  bias ``h`` (also in ATTITUDE's yaw) and a slowly wandering velocity bias ``b``
  (Ornstein-Uhlenbeck). The error grows with the distance travelled: 0.5 % scale and
  1 degree of heading give about 2 % of the distance. Once the DVL is lost the EKF
  coasts on the IMU, its velocity error growing with an accelerometer bias drawn per
  loss; after ``dead_reckon_s`` it stops aiding and holds its last position while the
  vehicle drifts, so the error grows with all of the true motion. The error stays
  when the DVL comes back: dead reckoning never recovers an absolute position. It also never
  knew one: the dead reckoning starts off by a registration error drawn once (``start_sigma_m``
  per horizontal axis: the EKF origin an operator sets from the topside's GNSS at the launch
  point is not exactly where the ROV's dead reckoning began). Registering the ROV by its start,
  a plan position or UGPS fixes absorbs it; trusting its EKF origin (``--auv-registration
  origin``) flies with it.
- ``GpsFollowing`` (the BlueBoat): the EKF follows its GPS (first-order, ``ekf_tau_s``),
  whose error is the GPS receiver's own slowly varying (Gauss-Markov) error, so
  GPS_RAW_INT and GLOBAL_POSITION_INT agree as they do at sea; plus a heading bias.
  Without a fix it coasts and then holds, as above; back on GPS it converges again
  (or jumps, beyond ``reset_m``, as EKF3's GPS reset does).

Depth is measured (pressure) and carries no model error. Roll and pitch are the
truth. ``EstimationErrorConfig.preset("realistic")`` gives documented figures; off (the
default) the estimate is the truth.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind, Demand, SensorFrame, Truth
from sitl.mavlink.frames import SimFrame
from sitl.mavlink.navigation import Aiding
from sitl.physics.noise import NormalStream

_GATE = 5.0  # innovation gate in standard deviations (EK3_POS_I_GATE / VEL_I_GATE 500 %)


@dataclass(frozen=True)
class DvlDeadReckoning:
    """Error model of the ROV's DVL dead reckoning (see the module docstring).

    ``scale_sigma``: standard deviation of the DVL scale error (fraction), drawn once.
    ``heading_sigma_deg``: standard deviation of the heading bias, drawn once.
    ``bias_sigma_m_s`` / ``bias_tau_s``: spread and correlation time of the velocity bias.
    ``coast_accel_sigma_m_s2``: accelerometer bias while coasting, drawn per loss of the DVL.
    ``start_sigma_m``: the registration error of its EKF origin per horizontal axis, drawn once
    (a topside GNSS of 0.3 m, as the UGPS topside's ``master_gps_sigma_m`` in ``sitl.ugps_model``).
    """

    scale_sigma: float = 0.005
    heading_sigma_deg: float = 1.0
    bias_sigma_m_s: float = 0.002
    bias_tau_s: float = 60.0
    coast_accel_sigma_m_s2: float = 0.005
    start_sigma_m: float = 0.3


@dataclass(frozen=True)
class GpsFollowing:
    """Error model of the boat's GPS-aided EKF (see the module docstring).

    ``gps_sigma_m`` / ``gps_tau_s``: the receiver's slowly varying horizontal error per
    axis (Gauss-Markov spread and correlation time) and ``gps_white_m`` its white noise;
    ``ekf_tau_s``: how fast the EKF follows the GPS; ``reset_m``: an innovation beyond
    this resets the EKF onto the GPS; ``heading_sigma_deg``, ``coast_accel_sigma_m_s2``
    as for the ROV. ``rtk_float_s``: an RTK receiver (fix type 5 for that long after its fix,
    then 6; see ``sitl.physics.sensors.GpsConfig``), None a standalone one (fix type 3).
    """

    gps_sigma_m: float = 0.7
    gps_tau_s: float = 120.0
    gps_white_m: float = 0.1
    ekf_tau_s: float = 1.0
    reset_m: float = 5.0
    heading_sigma_deg: float = 1.0
    coast_accel_sigma_m_s2: float = 0.02
    rtk_float_s: float | None = None


@dataclass(frozen=True)
class EstimationErrorConfig:
    """Which vehicles' estimates err, and how. None: that vehicle reports the truth."""

    rov: DvlDeadReckoning | None = None
    boat: GpsFollowing | None = None

    @classmethod
    def preset(cls, name: str) -> "EstimationErrorConfig":
        """"off" (the truth), "realistic" (the defaults of both models), "poor" (a badly
        calibrated DVL and compass, a cheap GPS) or "rtk" (the realistic ROV; the boat on an RTK
        receiver: centimetres, fix type 5 for its first 30 s then 6); ValueError naming the
        choices otherwise."""
        key = name.strip().lower()
        if key not in PRESETS:
            raise ValueError(f"estimation error preset {name!r}: choose one of {', '.join(PRESETS)}")
        return PRESETS[key]

    @property
    def enabled(self) -> bool:
        return self.rov is not None or self.boat is not None


PRESETS: dict[str, EstimationErrorConfig] = {
    "off": EstimationErrorConfig(),
    "realistic": EstimationErrorConfig(rov=DvlDeadReckoning(), boat=GpsFollowing()),
    "poor": EstimationErrorConfig(
        rov=DvlDeadReckoning(scale_sigma=0.02, heading_sigma_deg=4.0, bias_sigma_m_s=0.01, coast_accel_sigma_m_s2=0.02,
                             start_sigma_m=1.0),
        boat=GpsFollowing(gps_sigma_m=2.0, gps_tau_s=300.0, gps_white_m=0.3, heading_sigma_deg=4.0, coast_accel_sigma_m_s2=0.05),
    ),
    # RTK fixed: ~1 cm + 1 ppm horizontal (u-blox ZED-F9P class); the EKF follows it (ekf_tau_s as realistic)
    "rtk": EstimationErrorConfig(
        rov=DvlDeadReckoning(),
        boat=GpsFollowing(gps_sigma_m=0.01, gps_tau_s=60.0, gps_white_m=0.005, reset_m=1.0, rtk_float_s=30.0),
    ),
}


class Estimator(Protocol):
    """What the personality needs from an estimate model."""

    def update(self, now_s: float, truth: Truth, sensors: SensorFrame, aiding: Aiding) -> None: ...

    def estimate(self, truth: Truth) -> Truth: ...

    def to_physics(self, demand: Demand) -> Demand: ...

    def test_ratio(self) -> float | None: ...


class PerfectEstimate:
    """No estimation error: the autopilot knows the truth."""

    position_error_ned = np.zeros(3)
    velocity_error_ned = np.zeros(3)
    yaw_error_rad = 0.0

    def update(self, now_s: float, truth: Truth, sensors: SensorFrame, aiding: Aiding) -> None:
        """Nothing to do."""

    def estimate(self, truth: Truth) -> Truth:
        return truth

    def to_physics(self, demand: Demand) -> Demand:
        return demand

    def test_ratio(self) -> float | None:
        return None


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class _DriftingEstimate:
    """Shared part: a horizontal position/velocity error and a heading bias, coasting and
    holding when the source is lost. Subclasses say how the error moves while aided."""

    def __init__(self, heading_sigma_deg: float, coast_accel_sigma: float, rng: np.random.Generator) -> None:
        self._rng = rng
        self.yaw_error_rad = math.radians(heading_sigma_deg) * float(rng.standard_normal())
        self._coast_sigma = coast_accel_sigma
        self._err = [0.0, 0.0]
        self._verr = [0.0, 0.0]
        self._coast_verr = [0.0, 0.0]
        self._coast_accel = [0.0, 0.0]
        self._coast_start_s: float | None = None
        self._aiding = Aiding.NONE
        self._now_s: float | None = None
        self._ratio: float | None = None
        self._ever_aided = False

    @property
    def position_error_ned(self) -> np.ndarray:
        """Believed minus true position, NED metres (down: 0)."""
        return np.array([self._err[0], self._err[1], 0.0])

    @property
    def velocity_error_ned(self) -> np.ndarray:
        """Believed minus true velocity, NED m/s (down: 0)."""
        return np.array([self._verr[0], self._verr[1], 0.0])

    @property
    def holding(self) -> bool:
        """The EKF stopped aiding and holds its last position (constant-position mode)."""
        return self._aiding is Aiding.NONE and self._ever_aided

    def update(self, now_s: float, truth: Truth, sensors: SensorFrame, aiding: Aiding) -> None:
        dt = 0.0 if self._now_s is None else max(0.0, now_s - self._now_s)
        self._now_s = now_s
        self._aiding = aiding
        vn, ve = float(truth.velocity_ned[0]), float(truth.velocity_ned[1])
        if aiding is Aiding.AIDING:
            self._ever_aided = True
            self._coast_start_s = None
            self._aided(dt, vn, ve, truth, sensors)
        elif aiding is Aiding.COASTING:
            if self._coast_start_s is None:
                self._coast_start_s = now_s
                self._coast_verr = list(self._verr)
                self._coast_accel = [self._coast_sigma * float(self._rng.standard_normal()) for _ in range(2)]
                self._ratio = None
            t = now_s - self._coast_start_s
            self._verr = [self._coast_verr[k] + self._coast_accel[k] * t for k in range(2)]
        elif self._ever_aided:
            self._verr = [-vn, -ve]  # the estimate stands still where it was
            self._ratio = None
        self._err[0] += self._verr[0] * dt
        self._err[1] += self._verr[1] * dt

    def _aided(self, dt: float, vn: float, ve: float, truth: Truth, sensors: SensorFrame) -> None:
        raise NotImplementedError

    def estimate(self, truth: Truth) -> Truth:
        """The believed state: truth plus the horizontal errors and the heading bias."""
        err, verr = self._err, self._verr
        p, v, att = truth.position_ned.copy(), truth.velocity_ned.copy(), truth.attitude_rpy_rad.copy()
        p[0] += err[0]
        p[1] += err[1]
        v[0] += verr[0]
        v[1] += verr[1]
        att[2] = _wrap(float(att[2]) + self.yaw_error_rad)
        return Truth(truth.time_s, p, v, att, truth.angular_rate_frd_rad_s, truth.accel_ned_m_s2)

    def to_physics(self, demand: Demand) -> Demand:
        """The demand the controller flies on the true state (believed targets shifted back).

        Holding its last position, the EKF sees no motion, so the position controller
        commands nothing horizontally: the ROV keeps its depth and drifts; the boat stops.
        """
        if not demand.armed:
            return demand
        if self.holding and demand.kind in _HORIZONTAL_KINDS:
            if self._vertical:
                depth = demand.target_position_ned[2] if demand.target_position_ned is not None else None
                return replace(demand, kind=ControlKind.DEPTH_HOLD, manual=(0.0, 0.0, 0.0, 0.0), depth_target_m=depth,
                               target_position_ned=None, target_velocity_ned=None)  # fmt: skip
            return replace(demand, kind=ControlKind.STOP, target_position_ned=None, target_velocity_ned=None)
        tp, tv, ty = demand.target_position_ned, demand.target_velocity_ned, demand.target_yaw_rad
        if tp is None and tv is None and ty is None:
            return demand  # sticks or holds: nothing in the believed frame to shift
        out = copy.copy(demand)
        err, verr = self._err, self._verr
        if tp is not None:
            out.target_position_ned = (float(tp[0]) - err[0], float(tp[1]) - err[1], float(tp[2]))  # type: ignore[assignment]
        if tv is not None:
            out.target_velocity_ned = (float(tv[0]) - verr[0], float(tv[1]) - verr[1], float(tv[2]))  # type: ignore[assignment]
        if ty is not None:
            out.target_yaw_rad = _wrap(ty - self.yaw_error_rad)
        return out

    _vertical = False

    def test_ratio(self) -> float | None:
        """The fused source's innovation test ratio while aided; None otherwise."""
        return self._ratio if self._aiding is Aiding.AIDING else None


_HORIZONTAL_KINDS = (ControlKind.HOLD_POSITION, ControlKind.POSITION, ControlKind.VELOCITY, ControlKind.POSVEL)


class DvlDeadReckoningEstimate(_DriftingEstimate):
    """The ROV's estimate under ``DvlDeadReckoning`` (see the module docstring)."""

    _vertical = True

    def __init__(self, model: DvlDeadReckoning, rng: np.random.Generator, *, scale_error: float | None = None) -> None:
        super().__init__(model.heading_sigma_deg, model.coast_accel_sigma_m_s2, rng)
        self.model = model
        self.scale_error = model.scale_sigma * float(rng.standard_normal()) if scale_error is None else scale_error
        self._bias = [model.bias_sigma_m_s * float(rng.standard_normal()) for _ in range(2)]
        self._noise = NormalStream(rng)  # the bias's driving noise, drawn in blocks
        self._bias_dt, self._bias_phi, self._bias_kick = -1.0, 1.0, 0.0
        c, s = math.cos(self.yaw_error_rad), math.sin(self.yaw_error_rad)
        k = 1.0 + self.scale_error
        self._m = (k * c - 1.0, -k * s, k * s, k * c - 1.0)  # (1 + s) R(h) - I
        # From a stream of its own, so that the other draws stay those of the same seed.
        self._err = [model.start_sigma_m * float(x) for x in rng.spawn(1)[0].standard_normal(2)]
        self.start_error_ned = self.position_error_ned

    def _aided(self, dt: float, vn: float, ve: float, truth: Truth, sensors: SensorFrame) -> None:
        m = self.model
        if dt > 0.0 and m.bias_tau_s > 0.0:
            if dt != self._bias_dt:
                self._bias_dt = dt
                self._bias_phi = math.exp(-dt / m.bias_tau_s)
                self._bias_kick = m.bias_sigma_m_s * math.sqrt(1.0 - self._bias_phi**2)
            phi, kick, z = self._bias_phi, self._bias_kick, self._noise
            self._bias = [phi * self._bias[0] + kick * z.next(), phi * self._bias[1] + kick * z.next()]
        a, b, c, d = self._m
        self._verr = [a * vn + b * ve + self._bias[0], c * vn + d * ve + self._bias[1]]
        dvl = sensors.dvl
        fom = dvl.fom_m_s if dvl is not None and dvl.valid else 0.01
        # DVL velocity innovation against its figure of merit: the bias the EKF cannot see.
        self._ratio = (math.hypot(*self._bias) / (_GATE * max(fom, 1e-3))) ** 2


class GpsFollowingEstimate(_DriftingEstimate):
    """The boat's estimate under ``GpsFollowing`` (see the module docstring)."""

    def __init__(self, model: GpsFollowing, rng: np.random.Generator, frame: SimFrame) -> None:
        super().__init__(model.heading_sigma_deg, model.coast_accel_sigma_m_s2, rng)
        self.model = model
        self._frame = frame
        self._started = False
        self._gps: object = None
        self._gps_ned = (0.0, 0.0)

    def _aided(self, dt: float, vn: float, ve: float, truth: Truth, sensors: SensorFrame) -> None:
        gps = sensors.gps
        self._verr = [0.0, 0.0]
        if gps is None or gps.fix_type < 3:
            return
        if gps is not self._gps:  # a new fix (5 Hz); the autopilot runs faster
            self._gps = gps
            ned = self._frame.to_ned(GeoPoint(gps.lat_deg, gps.lon_deg, gps.alt_m))
            self._gps_ned = (float(ned[0]), float(ned[1]))
        north, east = self._gps_ned
        target = (north - float(truth.position_ned[0]), east - float(truth.position_ned[1]))
        innovation = math.hypot(target[0] - self._err[0], target[1] - self._err[1])
        self._ratio = (innovation / (_GATE * max(gps.eph_m, 0.1))) ** 2
        if not self._started or innovation > self.model.reset_m:
            self._started = True
            self._err = [target[0], target[1]]  # EKF3 (re)initialises its position on the GPS
            return
        alpha = 1.0 - math.exp(-dt / self.model.ekf_tau_s) if self.model.ekf_tau_s > 0 else 1.0
        self._err = [self._err[k] + alpha * (target[k] - self._err[k]) for k in range(2)]
