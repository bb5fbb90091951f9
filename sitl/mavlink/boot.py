"""The firmware's start-up, as its STATUSTEXT tells it: EKF start, tilt and yaw alignment.

``BootSequence`` is told the time since boot each loop and returns the texts that are
due (each once per boot, for both EKF3 lanes as the firmware prints them), and says
which stage the EKF has reached and what a pre-arm check reports meanwhile. The
timings come from ``AutopilotOptions``; each stage waits for the one before it.
"""

from __future__ import annotations

from sitl.mavlink.arming import CHECK_INS
from sitl.mavlink.failsafes import SEVERITY_INFO
from sitl.mavlink.options import AutopilotOptions

EKF_LANES = 2  # EKF3 runs one lane per IMU; the BlueROV2's Navigator and the BlueBoat's have two


class BootSequence:
    """EKF start-up stages of one boot (see the module docstring)."""

    def __init__(self, options: AutopilotOptions, *, lanes: int = EKF_LANES) -> None:
        self._lanes = lanes
        start = options.ekf_start_s
        tilt = max(options.tilt_align_s, start)
        yaw = max(options.yaw_align_s, tilt)
        self._stages: list[tuple[float, list[tuple[int, str]]]] = [
            (start, [*self._each_lane("EKF3 IMU{} initialised"), (SEVERITY_INFO, "AHRS: EKF3 active")]),
            (tilt, self._each_lane("EKF3 IMU{} tilt alignment complete")),
            (yaw, self._each_lane("EKF3 IMU{} MAG0 initial yaw alignment complete")),
        ]
        self._start_s, self._yaw_s = start, yaw
        self._uptime_s = 0.0
        self._announced = 0

    def _each_lane(self, template: str) -> list[tuple[int, str]]:
        return [(SEVERITY_INFO, template.format(lane)) for lane in range(self._lanes)]

    def each_lane(self, template: str) -> list[tuple[int, str]]:
        """``template`` ("EKF3 IMU{} is using GPS") as an INFO text for every EKF lane."""
        return self._each_lane(template)

    def update(self, uptime_s: float) -> list[tuple[int, str]]:
        """Texts of the stages reached by ``uptime_s`` and not yet announced."""
        self._uptime_s = uptime_s
        out: list[tuple[int, str]] = []
        while self._announced < len(self._stages) and uptime_s >= self._stages[self._announced][0]:
            out.extend(self._stages[self._announced][1])
            self._announced += 1
        return out

    @property
    def ekf_started(self) -> bool:
        """EKF3 is running (AP_AHRS's _ekf3_started)."""
        return self._uptime_s >= self._start_s

    @property
    def aligned(self) -> bool:
        """Tilt and yaw are aligned: the EKF has an attitude and may fuse position sources."""
        return self._uptime_s >= self._yaw_s

    def prearm_failure(self) -> tuple[int, str] | None:
        """The AHRS pre-arm failure of this stage: (ARMING_CHECK bit, reason), None once aligned."""
        if not self.ekf_started:
            return (CHECK_INS, "AHRS: EKF3 not started")
        if not self.aligned:
            return (CHECK_INS, "AHRS: EKF3 core 0 unhealthy")
        return None
