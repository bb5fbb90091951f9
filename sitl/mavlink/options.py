"""Options of a simulated autopilot that are not parameters: start-up timing, link pacing."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class AutopilotOptions:
    """Timing of the simulated firmware's start-up (simulation seconds) and link pacing.

    ``ekf_start_s``: boot to "EKF3 started" (before that arming fails "AHRS: EKF3 not
    started"). ``gps_origin_delay_s``: first 3D fix to the EKF using GPS and setting its
    origin (real Rover SITL takes ~40 s; shorten it in tests). ``dead_reckon_s``:
    how long the EKF keeps an absolute position after its position source is lost.
    ``param_rate_hz``: PARAM_VALUE list streaming rate per channel.
    ``unix_time_at_zero_s``: UTC the GPS reports at simulation time 0.
    """

    ekf_start_s: float = 5.0
    gps_origin_delay_s: float = 15.0
    dead_reckon_s: float = 10.0
    param_rate_hz: float = 200.0
    initialising_s: float = 2.0
    unix_time_at_zero_s: float = 1_767_225_600.0  # 2026-01-01T00:00:00Z
