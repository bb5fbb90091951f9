"""BlueROV2 (ArduSub FRAME_CONFIG 1, "vectored"): thruster layout, mixer and dynamics.

Six T200s: motors 1-4 horizontal at 45 degrees in the corners, 5-6 vertical on the
sides. The mixer is ArduSub's ``AP_Motors6DOF::output_armed_stabilizing_vectored``
with the vectored motor factors (reference 1.14): yaw/forward/lateral go to motors
1-4, roll/pitch/throttle to 5-6, each group scaled back together when an output would
exceed 1. Positive motor output pushes along the thruster's strong direction, which
for each motor is chosen so that the factor table is physically consistent:

    motor  position (x fwd, y right)  strong direction      factors
    1      front-right                back-right  (-1, +1)  yaw +1, fwd -1, lat +1
    2      front-left                 back-left   (-1, -1)  yaw -1, fwd -1, lat -1
    3      rear-right                 fwd-right   (+1, +1)  yaw -1, fwd +1, lat +1
    4      rear-left                  fwd-left    (+1, -1)  yaw +1, fwd +1, lat -1
    5      right side, vertical       down                  roll +1, throttle -1
    6      left side, vertical        down                  roll -1, throttle -1

Default hull figures: mass 11 kg with net buoyancy +0.2 kg; added mass and linear
damping from the BlueROV2 literature (Wu 2018 / von Benzon 2022).

Roll and pitch: the centre of gravity 2 cm below the centre of buoyancy gives a
restoring moment of m g BG = 2.2 N m/rad (a natural period of about 2.5 s); the
horizontal thrust acts 4 mm below the centre of gravity (with the frame's drag, the
net pitching arm), so full surge pitches the nose up by about 14 degrees and a cruise at
0.3 m/s by under one; the tether, fastened 10 cm above the centre, tips the hull
towards its pull; motors 5 and 6 (0.11 m either side) make the roll moment the
autopilot uses to keep the hull level (the vectored frame has no pitch authority).
Roll and pitch damping are raised above the papers' (0.07 N m s/rad), as the
translational ones are, so that an upset dies out in two or three swings. The quadratic surge,
sway, heave and yaw damping are raised above those papers' values so that the
simulated top speeds match the vendor's (about 1.5 m/s forward): the papers' figures
with ideal 45-degree T200 thrust would give 2.5 m/s, because they ignore the thrust
lost to the vectored layout and the frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sitl.physics.body import AttitudeParams, HullParams, RigidBody, ned_to_frd
from sitl.physics.thruster import T200Params

GRAVITY_M_S2 = 9.80665
_S = math.sqrt(0.5)

# ArduSub vectored motor factors: (roll, pitch, yaw, throttle, forward, lateral) per motor.
VECTORED_FACTORS: tuple[tuple[float, float, float, float, float, float], ...] = (
    (0.0, 0.0, 1.0, 0.0, -1.0, 1.0),
    (0.0, 0.0, -1.0, 0.0, -1.0, -1.0),
    (0.0, 0.0, -1.0, 0.0, 1.0, 1.0),
    (0.0, 0.0, 1.0, 0.0, 1.0, -1.0),
    (1.0, 0.0, 0.0, -1.0, 0.0, 0.0),
    (-1.0, 0.0, 0.0, -1.0, 0.0, 0.0),
)


@dataclass(frozen=True)
class RovParams:
    """BlueROV2 figures; masses in kg, damping per axis (surge, sway, heave, yaw)."""

    mass_kg: float = 11.0
    net_buoyancy_kg: float = 0.2  # positive floats up
    added_mass_kg: tuple[float, float, float] = (5.5, 12.7, 14.57)
    yaw_inertia_kg_m2: float = 0.16
    added_yaw_inertia_kg_m2: float = 0.12
    linear_damping: tuple[float, float, float, float] = (4.03, 6.22, 5.18, 0.07)
    quadratic_damping: tuple[float, float, float, float] = (55.0, 90.0, 70.0, 6.0)
    horizontal_thruster_x_m: float = 0.156
    horizontal_thruster_y_m: float = 0.111
    thruster: T200Params = field(default_factory=T200Params)
    electronics_current_a: float = 1.5
    roll_pitch_inertia_kg_m2: tuple[float, float] = (0.38, 0.35)  # rigid + added (Wu 2018)
    roll_pitch_linear_damping: tuple[float, float] = (0.5, 0.5)
    roll_pitch_quadratic_damping: tuple[float, float] = (0.45, 0.45)
    cg_below_cb_m: float = 0.02
    thrust_below_cg_m: float = 0.004
    vertical_thruster_y_m: float = 0.11

    def hull(self) -> HullParams:
        ax, ay, az = self.added_mass_kg
        m = self.mass_kg
        return HullParams(
            mass_kg=(m + ax, m + ay, m + az, self.yaw_inertia_kg_m2 + self.added_yaw_inertia_kg_m2),
            linear_damping=self.linear_damping,
            quadratic_damping=self.quadratic_damping,
        )

    def attitude(self) -> AttitudeParams:
        """Roll and pitch response (see the module docstring)."""
        k = self.mass_kg * GRAVITY_M_S2 * self.cg_below_cb_m
        return AttitudeParams(
            self.roll_pitch_inertia_kg_m2, self.roll_pitch_linear_damping, self.roll_pitch_quadratic_damping, (k, k)
        )

    @property
    def yaw_arm_m(self) -> float:
        """Yaw moment arm of each horizontal thruster [m] ((x + y) / sqrt 2)."""
        return (self.horizontal_thruster_x_m + self.horizontal_thruster_y_m) * _S


def vectored_mix(forward: float, lateral: float, vertical_down: float, yaw: float, roll: float = 0.0) -> tuple[float, ...]:
    """ArduSub vectored mixer: normalised demands (-1..1) -> six motor outputs (-1..1).

    ``vertical_down`` is positive down (NED); ArduSub's throttle is its negative.
    ``roll`` (positive: right side down) goes to the vertical motors 5 (+1) and 6 (-1);
    the vectored frame has no pitch factor.
    """
    # VECTORED_FACTORS written out (this runs every physics step); roll = pitch = 0.
    m1 = yaw - forward + lateral
    m2 = -yaw - forward - lateral
    m3 = -yaw + forward + lateral
    m4 = yaw + forward - lateral
    scale = max(1.0, abs(m1), abs(m2), abs(m3), abs(m4))
    if scale > 1.0:
        m1, m2, m3, m4 = m1 / scale, m2 / scale, m3 / scale, m4 / scale
    v = -1.0 if vertical_down < -1.0 else 1.0 if vertical_down > 1.0 else vertical_down  # throttle factor -1
    if roll == 0.0:
        return (m1, m2, m3, m4, v, v)
    m5, m6 = v + roll, v - roll
    return (m1, m2, m3, m4, -1.0 if m5 < -1.0 else 1.0 if m5 > 1.0 else m5, -1.0 if m6 < -1.0 else 1.0 if m6 > 1.0 else m6)


class RovDynamics:
    """A BlueROV2 in the water: thrusters with lag, net buoyancy, hull dynamics."""

    __slots__ = ("params", "body", "outputs", "thrusts_n", "_alpha", "_alpha_dt", "_buoyancy_n", "_attitude", "tether_arm_up_m")

    def __init__(self, params: RovParams, north_m: float, east_m: float, down_m: float, yaw_rad: float,
                 *, tether_arm_up_m: float = 0.1) -> None:
        self.params = params
        self.body = RigidBody(params.hull(), north_m, east_m, down_m, yaw_rad, min_down_m=0.0)
        self.outputs: tuple[float, ...] = (0.0,) * 6
        self.thrusts_n = [0.0] * 6
        self._alpha = 1.0
        self._alpha_dt = -1.0
        self._buoyancy_n = -params.net_buoyancy_kg * GRAVITY_M_S2  # NED down component
        self._attitude = params.attitude()
        self.tether_arm_up_m = tether_arm_up_m  # how far above the centre of gravity the tether pulls

    def set_outputs(self, outputs: tuple[float, ...]) -> None:
        """Motor outputs -1..1 for motors 1-6 (held until the next call)."""
        self.outputs = outputs

    def step(self, dt_s: float, external_ned_n: tuple[float, float, float], current_ned_m_s: tuple[float, float, float]) -> None:
        """Integrate one step: thruster lag, body forces, hull dynamics."""
        if dt_s != self._alpha_dt:
            self._alpha = self.params.thruster.lag_alpha(dt_s)
            self._alpha_dt = dt_s
        a = self._alpha
        t = self.thrusts_n
        thr = self.params.thruster
        if thr.deadband == 0.0:
            fwd_n, rev_n = thr.forward_thrust_n, thr.reverse_thrust_n
            for i, c in enumerate(self.outputs):
                c = -1.0 if c < -1.0 else 1.0 if c > 1.0 else c
                t[i] += a * ((c * fwd_n if c > 0.0 else c * rev_n) - t[i])
        else:
            for i, c in enumerate(self.outputs):
                t[i] += a * (thr.thrust_n(c) - t[i])
        # Horizontal: each strong direction is (fwd sign, lat sign) / sqrt 2 per the table.
        fx = _S * (-t[0] - t[1] + t[2] + t[3])
        fy = _S * (t[0] - t[1] + t[2] - t[3])
        fz = t[4] + t[5]
        mz = self.params.yaw_arm_m * (t[0] - t[1] - t[2] + t[3])
        ext = (external_ned_n[0], external_ned_n[1], external_ned_n[2] + self._buoyancy_n)
        body = self.body
        # Roll and pitch moments (FRD, small angles): thrust below the centre of gravity,
        # the vertical motors' difference, the tether pulling above the centre.
        p = self.params
        arm = p.thrust_below_cg_m
        roll_m = -arm * fy + p.vertical_thruster_y_m * (t[4] - t[5])
        pitch_m = arm * fx
        en, ee, ed = external_ned_n
        if en or ee or ed:
            up = self.tether_arm_up_m
            tx, ty, _ = ned_to_frd(body.roll_rad, body.pitch_rad, body.yaw_rad, en, ee, ed)
            roll_m += up * ty
            pitch_m -= up * tx
        body.step_attitude(dt_s, self._attitude, roll_m, pitch_m)
        body.step(dt_s, (fx, fy, fz), mz, ext, current_ned_m_s)

    def supply_current_a(self) -> float:
        """Battery current [A] drawn now (thrusters plus electronics)."""
        total = 0.0
        for o in self.outputs:
            m = -o if o < 0.0 else o
            total += m * math.sqrt(m) if m < 1.0 else 1.0
        return self.params.electronics_current_a + self.params.thruster.max_current_a * total
