"""Building the executor's per-cycle picture of one vehicle (``VehicleSnapshot``)."""

from __future__ import annotations

import numpy as np

from hardware.telemetry import VehicleState
from hardware.vehicle import VehicleAdapter
from mission.events import Kinematics, LinkHealth, VehicleSnapshot
from mission.executor.plan_track import PlanPoint


def link_health(adapter: VehicleAdapter) -> LinkHealth:
    s = adapter.link.stats_snapshot()
    return LinkHealth(s.connected, s.heartbeat_age_s, round(s.loss_pct, 2), s.rtt_ms, s.bytes_received, s.bytes_sent)


def autopilot_kinematics(state: VehicleState) -> Kinematics | None:
    if state.position_plan_ned is None:
        return None
    return Kinematics(state.position_plan_ned, state.velocity_plan_ned, state.yaw_rad)


def vehicle_snapshot(adapter: VehicleAdapter, state: VehicleState, estimate: Kinematics | None, setpoint: Kinematics | None,
                     plan_point: PlanPoint | None, progress_s: float | None, dvl_lock: bool | None = None,
                     check=None) -> VehicleSnapshot:
    """One vehicle's part of a mission snapshot."""
    plan = Kinematics(plan_point.position_ned, plan_point.velocity_ned, plan_point.yaw_rad) if plan_point else None
    deviation = None
    if estimate is not None and estimate.position_ned is not None and plan_point is not None:
        deviation = np.asarray(estimate.position_ned) - plan_point.position_ned
    return VehicleSnapshot(
        estimate=estimate,
        autopilot=autopilot_kinematics(state),
        setpoint=setpoint,
        plan=plan,
        deviation_ned_m=deviation,
        progress_s=progress_s,
        link=link_health(adapter),
        mode=state.mode_name,
        armed=state.armed,
        battery_pct=state.battery_remaining_pct,
        battery_v=state.battery_voltage_v,
        gps_fix=state.gps_fix_type,
        dvl_lock=dvl_lock,
        depth_m=state.depth_m,
        ekf_ok=bool(state.ekf is not None and state.ekf.healthy),
        check=None if check is None else {
            "position_ned": [round(float(x), 3) for x in check.position_ned], "position_std_m": [round(float(x), 3) for x in check.position_std_m],
            "gap_m": round(check.gap_m, 3), "gap_sigmas": round(check.gap_sigmas, 2), "divergent": check.divergent},
    )
