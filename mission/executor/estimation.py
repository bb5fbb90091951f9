"""Each vehicle's position as the executor uses it, and an independent filter to check it by.

``AutopilotEstimator`` takes what the autopilot reports (its own EKF, mapped to the plan
frame by ``hardware``): it is what the vehicle's controller tracks, so synchronization, the
tether monitor and the boat's guidance reason about the same position the vehicle steers by.
The boat's down is its constant surface value from the plan (GPS altitude is metres of noise
on a boat).

``CrossCheck`` runs one of ``hardware``'s filterpy EKFs beside it on the vehicle's own sensors
and never on the autopilot's answer: the ROV's dead reckoning from its DVL (through the Water
Linked A50 driver), attitude and depth, started at its registered position; the boat's raw GPS
fixes (GPS_RAW_INT), heading and course/speed. When the autopilot's position and the
independent filter disagree by more than ``sigmas`` of the filter's own uncertainty (and at
least ``floor_m``) the estimator is called divergent: the executor's "estimator" failsafe.
Without a DVL the ROV has no independent source, and no cross-check runs.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from coralguide.geodesy import GeoPoint
from hardware.dvl_a50_protocol import VelocityReport
from hardware.ekf_boat import BoatEkf, BoatEkfConfig
from hardware.ekf_rov import RovEkf, RovEkfConfig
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


@dataclass(frozen=True)
class CrossCheckResult:
    """The independent filter's position (plan NED, m), its 1-sigma (m), and how far the
    autopilot's position is from it (horizontal m, and in filter sigmas)."""

    position_ned: np.ndarray
    position_std_m: np.ndarray
    gap_m: float
    gap_sigmas: float
    divergent: bool


class CrossCheck:
    """An independent EKF beside the autopilot's position (see the module docstring)."""

    def __init__(self, *, sigmas: float = 4.0, floor_m: float = 1.0) -> None:
        self.sigmas = sigmas
        self.floor_m = floor_m
        self.last: CrossCheckResult | None = None

    def _judge(self, position_ned: np.ndarray, std_m: np.ndarray, autopilot: Kinematics | None) -> CrossCheckResult | None:
        if autopilot is None or autopilot.position_ned is None:
            return None
        gap = float(np.linalg.norm(np.asarray(autopilot.position_ned)[:2] - position_ned[:2]))
        sigma = float(np.linalg.norm(std_m[:2])) or 1e-6
        divergent = gap > max(self.floor_m, self.sigmas * sigma)
        self.last = CrossCheckResult(position_ned, std_m, gap, gap / sigma, divergent)
        return self.last


class BoatCrossCheck(CrossCheck):
    """The boat's raw GPS, heading and course/speed through ``BoatEkf``."""

    def __init__(self, plan_origin: GeoPoint, *, sigmas: float = 4.0, floor_m: float = 2.0) -> None:
        super().__init__(sigmas=sigmas, floor_m=floor_m)
        self.ekf = BoatEkf(BoatEkfConfig(), origin=plan_origin)
        self._last_gps_t: float | None = None
        self._last_att_t: float | None = None

    def update(self, state: VehicleState, autopilot: Kinematics | None) -> CrossCheckResult | None:
        if state.gps_position is not None and state.gps_time_s is not None and state.gps_time_s != self._last_gps_t:
            self._last_gps_t = state.gps_time_s
            self.ekf.update_gps(state.gps_time_s, state.gps_position.lat_deg, state.gps_position.lon_deg, state.gps_accuracy_m or 0.0)
            if state.gps_course_rad is not None and state.gps_speed_m_s is not None:
                self.ekf.update_course_speed(state.gps_time_s, state.gps_course_rad, state.gps_speed_m_s)
        if state.yaw_rad is not None and state.attitude_time_s is not None and state.attitude_time_s != self._last_att_t:
            self._last_att_t = state.attitude_time_s
            self.ekf.update_heading(state.attitude_time_s, state.yaw_rad)
        if not self.ekf.has_fix:
            return None
        return self._judge(np.asarray(self.ekf.position_ned, dtype=float), np.asarray(self.ekf.position_std_m, dtype=float), autopilot)


class RovCrossCheck(CrossCheck):
    """The ROV's DVL dead reckoning (A50 velocity reports), attitude and depth through ``RovEkf``."""

    def __init__(self, start_ned: np.ndarray, start_time_s: float, *, sigmas: float = 4.0, floor_m: float = 1.0) -> None:
        super().__init__(sigmas=sigmas, floor_m=floor_m)
        self.ekf = RovEkf(RovEkfConfig(), position_ned=np.asarray(start_ned, dtype=float), time_s=start_time_s)
        self._reports: list[tuple[float, VelocityReport]] = []
        self._lock = threading.Lock()
        self._last_att_t: float | None = None

    def on_dvl(self, vehicle_time_s: float | None, report: VelocityReport) -> None:
        """A DVL velocity report, stamped with the ROV's clock when it arrived (any thread)."""
        if vehicle_time_s is not None and report.velocity_valid:
            with self._lock:
                self._reports.append((vehicle_time_s, report))

    def update(self, state: VehicleState, autopilot: Kinematics | None) -> CrossCheckResult | None:
        if state.yaw_rad is not None and state.attitude_time_s is not None and state.attitude_time_s != self._last_att_t:
            self._last_att_t = state.attitude_time_s
            self.ekf.update_attitude(state.attitude_time_s, state.roll_rad or 0.0, state.pitch_rad or 0.0, state.yaw_rad,
                                     state.yaw_rate_rad_s or 0.0)
            if state.depth_m is not None:
                self.ekf.update_depth(state.attitude_time_s, state.depth_m)
        with self._lock:
            reports, self._reports = self._reports, []
        for t, report in reports:
            self.ekf.update_dvl(t, report.velocity_frd_m_s, state.roll_rad or 0.0, state.pitch_rad or 0.0,
                                state.yaw_rad or 0.0, report.fom_m_s)
        return self._judge(np.asarray(self.ekf.position_ned, dtype=float), np.asarray(self.ekf.position_std_m, dtype=float), autopilot)


class VehicleEstimates:
    """Both vehicles' estimates (the autopilots'), with their independent cross-checks.

    The boat's check runs from the start; the ROV's once a DVL is attached and the ROV's
    position is known (``start_rov_check``, at arming: its dead reckoning starts there).
    """

    def __init__(self, plan_origin: GeoPoint, boat_surface_down_m: float) -> None:
        self.estimators = {"asv": AutopilotEstimator(surface_down_m=boat_surface_down_m), "auv": AutopilotEstimator()}
        self.checks: dict[str, CrossCheck] = {"asv": BoatCrossCheck(plan_origin)}
        self.results: dict[str, CrossCheckResult | None] = {"asv": None, "auv": None}
        self._dvl = None
        self._rov_check: RovCrossCheck | None = None  # the ROV's dead reckoning, once started

    def attach_dvl(self, client) -> None:
        """A ``hardware.dvl_a50.DvlA50Client`` for the ROV's independent dead reckoning."""
        self._dvl = client

    def start_rov_check(self, state: VehicleState, now_s: float | None, clock) -> None:
        """Start the ROV's dead reckoning at its position now (needs a DVL and a position)."""
        if self._dvl is None or state.position_plan_ned is None or now_s is None:
            return
        check = RovCrossCheck(np.asarray(state.position_plan_ned, dtype=float), now_s)
        self._dvl.subscribe(lambda report: check.on_dvl(clock.now_s(), report), kinds=("velocity",))
        self.checks["auv"] = self._rov_check = check

    def ugps_fix(self, position_plan_ne_m: np.ndarray, sigma_m: float, measured_s: float) -> None:
        """A USBL fix of the ROV (``mission.executor.ugps``), fused by its independent EKF when one runs
        (outliers gated there, each refusal counted: ``RovEkf.update_ugps``)."""
        if self._rov_check is not None:
            self._rov_check.ekf.update_ugps(position_plan_ne_m, sigma_m, measured_s)

    def update(self, states: dict[str, VehicleState]) -> dict[str, Kinematics | None]:
        estimates = {v: self.estimators[v].update(states[v]) for v in states}
        for v, check in self.checks.items():
            self.results[v] = check.update(states[v], estimates[v])
        return estimates

    def uncertainty(self, vehicle: str) -> tuple[float, str] | None:
        """The vehicle's live horizontal 1-sigma per axis (the larger of north and east, m) and its
        source: its independent filter's covariance; None while no filter runs for it."""
        result = self.results.get(vehicle)
        if result is None:
            return None
        return float(max(result.position_std_m[0], result.position_std_m[1])), "independent filter's 1-sigma"

    def divergence(self, vehicle: str) -> str | None:
        """Why the autopilot's position is not to be trusted, or None."""
        result = self.results.get(vehicle)
        if result is None or not result.divergent:
            return None
        return f"autopilot {result.gap_m:.1f} m ({result.gap_sigmas:.0f} sigma) from the independent filter"
