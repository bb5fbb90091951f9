"""Each vehicle's position as the executor uses it: the estimate in the plan frame.

``AutopilotEstimator`` takes what the autopilot reports (its own EKF, mapped to the plan
frame by ``hardware``): it is what the vehicle's controller tracks, so synchronization and
the tether monitor reason about the same position the vehicle steers by. The boat's down
is its constant surface value from the plan (GPS altitude is metres of noise on a boat).
The filterpy EKFs of ``hardware`` (DVL/IMU for the ROV, GPS for the boat) run beside it as
an independent check (estimator divergence) where their sensors are available.
"""

from __future__ import annotations

import numpy as np

from hardware.telemetry import VehicleState
from mission.events import Kinematics


class AutopilotEstimator:
    """The autopilot's reported position and velocity, in the plan frame."""

    def __init__(self, *, surface_down_m: float | None = None) -> None:
        self._surface_down_m = surface_down_m
        self.last: Kinematics | None = None

    def update(self, state: VehicleState) -> Kinematics | None:
        if state.position_plan_ned is None:
            return self.last
        position = np.array(state.position_plan_ned, dtype=float)
        velocity = np.array(state.velocity_plan_ned, dtype=float) if state.velocity_plan_ned is not None else np.zeros(3)
        if self._surface_down_m is not None:
            position[2] = self._surface_down_m
            velocity[2] = 0.0
        self.last = Kinematics(position, velocity, state.yaw_rad)
        return self.last
