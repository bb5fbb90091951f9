"""Options of a simulated autopilot that are not parameters: start-up timing, link pacing.

The start-up times are simulated seconds since boot (a speed-up shortens them in wall
time, as it does for real SITL). The defaults follow what real ArduSub and ArduRover
SITL 4.7 showed (reference section 8): the ROV arms about 9 s after boot and accepts
GUIDED about 10 s after its EKF has an origin, a yaw alignment and DVL data (real
SITL: 20-43 s); the boat has a 3D fix after 10 s and its EKF uses GPS (origin, home,
GUIDED, arming) 20 s later (real SITL: 25-41 s). ``AutopilotOptions.fast()`` is the
same sequence within about a second, for tests that do not test start-up.
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class AutopilotOptions:
    """Start-up timing of the simulated firmware (simulated seconds since boot) and link pacing.

    - ``ekf_start_s``: "EKF3 IMU0 initialised", "AHRS: EKF3 active"; before it arming fails
      "AHRS: EKF3 not started" and EKF_STATUS_REPORT says UNINITIALIZED.
    - ``tilt_align_s``, ``yaw_align_s``: "EKF3 IMU0 tilt alignment complete", "EKF3 IMU0 MAG0
      initial yaw alignment complete"; until the yaw alignment arming fails "AHRS: EKF3 core
      0 unhealthy" and the EKF reports no attitude.
    - ``extnav_delay_s``: ArduSub: DVL data for this long after the yaw alignment ->
      "EKF3 IMU0 is using external nav data" (position modes need that and an origin).
    - ``gps_detect_s``, ``gps_fix_s``: ArduRover: "GPS 1: detected as u-blox", then the
      first 3D fix (before it GPS_RAW_INT says no fix and arming fails "GPS 1: Bad fix").
    - ``gps_origin_delay_s``: from the first 3D fix (and the yaw alignment) to "EKF3 IMU0
      is using GPS": origin and home set; until then arming fails "AHRS: waiting for home".
    - ``initialising_s``: ArduRover's INITIALISING mode before INITIAL_MODE.
    - ``dead_reckon_s``: how long the EKF keeps a position after its source is lost, then
      "EKF3 IMU0 stopped aiding" (constant-position mode).
    - ``reacquire_s``: a lost source back for this long -> the EKF uses it again.
    - ``param_rate_hz``: PARAM_VALUE list streaming rate per channel.
    - ``unix_time_at_zero_s``: UTC the GPS reports at simulation time 0.
    """

    ekf_start_s: float = 3.0
    tilt_align_s: float = 6.0
    yaw_align_s: float = 9.0
    extnav_delay_s: float = 10.0
    gps_detect_s: float = 1.0
    gps_fix_s: float = 10.0
    gps_origin_delay_s: float = 20.0
    initialising_s: float = 2.0
    dead_reckon_s: float = 10.0
    reacquire_s: float = 2.0
    param_rate_hz: float = 200.0
    unix_time_at_zero_s: float = 1_767_225_600.0  # 2026-01-01T00:00:00Z

    @classmethod
    def fast(cls, **overrides: float) -> "AutopilotOptions":
        """The same start-up within about a second (GUIDED and arming possible by ~0.6 s)."""
        quick = cls(
            ekf_start_s=0.1, tilt_align_s=0.2, yaw_align_s=0.3, extnav_delay_s=0.3, gps_detect_s=0.1,
            gps_fix_s=0.2, gps_origin_delay_s=0.4, initialising_s=0.2, reacquire_s=0.3,
        )  # fmt: skip
        return replace(quick, **overrides)  # type: ignore[arg-type]
