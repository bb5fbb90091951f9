"""Failsafe state machines of ArduSub (GCS, pilot input, leak, EKF), ArduRover (GCS, EKF)
and the battery monitor both share.

Each ``update`` takes simulation time and the inputs the firmware looks at and returns
a ``FailsafeOutcome`` (texts to send, what to do); the personality carries it out.
Logic follows ``ArduSub/failsafe.cpp``, ``Rover/Rover.cpp`` (gcs_failsafe_check),
``Rover/failsafe.cpp`` (failsafe_trigger), ``Rover/ekf_check.cpp`` and
``AP_BattMonitor.cpp`` / ``AP_BattMonitor_Backend.cpp`` (update_failsafes, check_failsafes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

SEVERITY_CRITICAL = 2
SEVERITY_WARNING = 4
SEVERITY_INFO = 6

_GCS_WARN_PERIOD_S = 30.0
_LEAK_WARN_PERIOD_S = 20.0
_SUB_EKF_BAD_S = 2.0
_SUB_EKF_WARN_PERIOD_S = 20.0
_ROVER_EKF_CHECK_HZ = 10.0
_ROVER_EKF_ITERATIONS = 10  # EKF_CHECK_ITERATIONS_MAX: 1 s of bad variances
_ROVER_EKF_WARN_PERIOD_S = 30.0


@dataclass
class FailsafeOutcome:
    """What a failsafe check asks for.

    ``modes`` are tried in order (ArduPilot mode numbers); if none can be entered and
    ``disarm_if_modes_fail`` is set the vehicle disarms.
    """

    texts: list[tuple[int, str]] = field(default_factory=list)
    disarm: bool = False
    modes: tuple[int, ...] = ()
    disarm_if_modes_fail: bool = False
    neutral_controls: bool = False


class SubGcsFailsafe:
    """ArduSub GCS heartbeat failsafe (FS_GCS_ENABLE: 0 off, 1 warn, 2 disarm, 3 depth hold, 4 surface)."""

    ALT_HOLD = 2
    SURFACE = 9

    def __init__(self, boot_time_s: float) -> None:
        self.active = False
        self._last_warn_s = boot_time_s

    def update(self, now_s: float, last_gcs_seen_s: float | None, *, action: int, timeout_s: float, armed: bool, gcs_sysid: int) -> FailsafeOutcome:
        out = FailsafeOutcome()
        if not self.active and action == 0:
            return out
        if last_gcs_seen_s is None:
            return out  # never seen a GCS: nothing to lose
        if now_s - last_gcs_seen_s < timeout_s:
            if self.active:
                self.active = False
                out.texts.append((SEVERITY_INFO, "GCS Failsafe Cleared"))
            return out
        if now_s - self._last_warn_s > _GCS_WARN_PERIOD_S:
            self._last_warn_s = now_s
            out.texts.append((SEVERITY_WARNING, f"MYGCS: {gcs_sysid}, heartbeat lost"))
        if self.active or not armed:
            return out
        self.active = True
        if action == 2:
            out.disarm = True
        elif action == 3:
            out.modes, out.disarm_if_modes_fail = (self.ALT_HOLD,), True
        elif action == 4:
            out.modes, out.disarm_if_modes_fail = (self.SURFACE,), True
        return out


class PilotInputFailsafe:
    """ArduSub pilot-input failsafe as real hardware has it (compiled out of SITL builds).

    FS_PILOT_INPUT: 0 off, 1 warn, 2 disarm. Acts once per loss; the timer starts at
    boot and is refreshed by MANUAL_CONTROL from the GCS system id.
    """

    def __init__(self) -> None:
        self.active = False

    def update(self, now_s: float, last_input_s: float, *, action: int, timeout_s: float) -> FailsafeOutcome:
        out = FailsafeOutcome()
        if action == 0:
            self.active = False
            return out
        if now_s < last_input_s + timeout_s:
            self.active = False
            return out
        if self.active:
            return out
        self.active = True
        out.texts.append((SEVERITY_CRITICAL, "Lost manual control"))
        out.neutral_controls = True
        out.disarm = action == 2
        return out


class RoverGcsFailsafe:
    """ArduRover GCS failsafe: FS_GCS_ENABLE, FS_GCS_TIMEOUT, then FS_TIMEOUT before FS_ACTION.

    FS_ACTION: 0 nothing, 1 RTL, 2 Hold, 3 SmartRTL or RTL, 4 SmartRTL or Hold (this
    simulator has no SmartRTL, so 3 behaves as 1 and 4 as 2). Unlike ArduSub it does
    not look at the arming state.

    ``radio_check``: FS_THR_ENABLE is on. The firmware's one ``failsafe_trigger`` serves the
    radio check (read_radio, 50 Hz, first in the scheduler table) and the GCS check (10 Hz)
    and announces the failsafe with the name of whichever check runs first once FS_TIMEOUT
    has passed: the radio check, whenever it runs ("Radio Failsafe" for a GCS loss, as real
    ArduRover 4.7 says: step boat.fs.gcs_lost_hold). Clearing happens in the GCS check.
    """

    HOLD = 4
    AUTO = 10
    RTL = 11

    def __init__(self) -> None:
        self.pending = False  # loss detected, FS_TIMEOUT running
        self.triggered = False
        self._start_s = 0.0

    def update(
        self,
        now_s: float,
        last_gcs_seen_s: float | None,
        *,
        enable: int,
        gcs_timeout_s: float,
        fs_timeout_s: float,
        fs_action: int,
        fs_options: int,
        mode: int,
        radio_check: bool = False,
    ) -> FailsafeOutcome:
        out = FailsafeOutcome()
        if enable == 0 or last_gcs_seen_s is None:
            return out
        lost = now_s - last_gcs_seen_s >= gcs_timeout_s
        if lost and not self.pending:
            self._start_s = now_s
        self.pending = lost
        if self.triggered and not lost:
            out.texts.append((SEVERITY_INFO, "GCS Failsafe Cleared"))
        self.triggered = self.triggered and lost
        in_hold_ok = mode != self.HOLD or bool(fs_options & 1)
        if not self.triggered and lost and now_s - self._start_s > fs_timeout_s and mode != self.RTL and in_hold_ok:
            self.triggered = True
            out.texts.append((SEVERITY_WARNING, "Radio Failsafe" if radio_check else "GCS Failsafe"))
            if mode == self.AUTO and enable == 2:
                out.texts.append((SEVERITY_WARNING, "Failsafe - Continuing Auto Mode"))
            elif fs_action in (1, 3):
                out.modes = (self.RTL, self.HOLD)
            elif fs_action in (2, 4):
                out.modes = (self.HOLD,)
        return out


class LeakFailsafe:
    """ArduSub failsafe_leak_check: FS_LEAK_ENABLE 0 off, 1 warn, 2 surface (only if armed).

    "Leak Detected" at once and every 20 s while wet; the action once per leak.
    """

    SURFACE = 9

    def __init__(self) -> None:
        self.active = False
        self._last_warn_s: float | None = None

    def update(self, now_s: float, *, leaking: bool, action: int, armed: bool) -> FailsafeOutcome:
        out = FailsafeOutcome()
        if not leaking or action == 0:
            self.active = False
            return out
        if self._last_warn_s is None or now_s - self._last_warn_s > _LEAK_WARN_PERIOD_S:
            self._last_warn_s = now_s
            out.texts.append((SEVERITY_CRITICAL, "Leak Detected"))
        if self.active:
            return out
        self.active = True
        if action == 2 and armed:
            out.modes = (self.SURFACE,)
        return out


class SubEkfFailsafe:
    """ArduSub failsafe_ekf_check: compass or velocity test ratio at or over FS_EKF_THRESH for
    2 s -> "EKF bad" (at most every 20 s) and, with FS_EKF_ACTION 2, disarm; once per event."""

    def __init__(self, boot_time_s: float) -> None:
        self.active = False
        self._last_good_s = boot_time_s
        self._last_warn_s: float | None = None

    def update(self, now_s: float, *, action: int, thresh: float, velocity_ratio: float, compass_ratio: float) -> FailsafeOutcome:
        out = FailsafeOutcome()
        if action == 0 or (compass_ratio < thresh and velocity_ratio < thresh):
            self._last_good_s = now_s
            self.active = False
            return out
        if now_s < self._last_good_s + _SUB_EKF_BAD_S or self.active:
            return out
        self.active = True
        if self._last_warn_s is None or now_s > self._last_warn_s + _SUB_EKF_WARN_PERIOD_S:
            self._last_warn_s = now_s
            out.texts.append((SEVERITY_WARNING, "EKF bad"))
        out.disarm = action == 2
        return out


class RoverEkfFailsafe:
    """ArduRover ekf_check at 10 Hz: armed, with an origin, two of the compass, velocity and
    position test ratios at or over FS_EKF_THRESH, or no position estimate (constant-position
    mode), for 10 checks -> "EKF variance" (at most every 30 s) and the EKF failsafe: in a
    mode that needs a position FS_EKF_ACTION 1 holds, 2 only reports ("EKF failsafe"); the
    count runs back down when the variances are good, then "EKF failsafe cleared"."""

    HOLD = 4

    def __init__(self) -> None:
        self.active = False
        self._count = 0
        self._bad = False
        self._next_check_s: float | None = None
        self._last_warn_s: float | None = None

    def update(
        self, now_s: float, *, armed: bool, has_origin: bool, thresh: float, action: int, velocity_ratio: float,
        position_ratio: float, compass_ratio: float, position_ok: bool, mode_requires_position: bool,
    ) -> FailsafeOutcome:  # fmt: skip
        out = FailsafeOutcome()
        if self._next_check_s is not None and now_s + 1e-6 < self._next_check_s:
            return out
        self._next_check_s = now_s + 1.0 / _ROVER_EKF_CHECK_HZ
        if not has_origin:
            return out
        if not armed or thresh <= 0.0:
            self._count, self._bad = 0, False
            self._off(out)
            return out
        over = sum(r >= thresh for r in (compass_ratio, velocity_ratio, position_ratio)) >= 2 or not position_ok
        if over:
            if not self._bad:
                self._count += 1
                if self._count >= _ROVER_EKF_ITERATIONS:
                    self._count, self._bad = _ROVER_EKF_ITERATIONS, True
                    if self._last_warn_s is None or now_s - self._last_warn_s > _ROVER_EKF_WARN_PERIOD_S:
                        self._last_warn_s = now_s
                        out.texts.append((SEVERITY_CRITICAL, "EKF variance"))
                    self._on(out, action, mode_requires_position)
        elif self._count > 0:
            self._count -= 1
            if self._bad and self._count == 0:
                self._bad = False
                self._off(out)
        return out

    def _on(self, out: FailsafeOutcome, action: int, mode_requires_position: bool) -> None:
        if self.active:
            return
        self.active = True
        if not mode_requires_position or action == 0:
            return
        if action != 2:
            out.modes = (self.HOLD,)
        out.texts.append((SEVERITY_CRITICAL, "EKF failsafe"))

    def _off(self, out: FailsafeOutcome) -> None:
        if self.active:
            self.active = False
            out.texts.append((SEVERITY_CRITICAL, "EKF failsafe cleared"))


@dataclass
class BatteryThresholds:
    """BATT_* failsafe parameters: volts, mAh (0 = that trigger off), seconds, actions."""

    low_volt: float = 0.0
    low_mah: float = 0.0
    crit_volt: float = 0.0
    crit_mah: float = 0.0
    low_timer_s: float = 10.0
    low_action: int = 0
    crit_action: int = 0
    capacity_mah: float = 0.0


class BatteryFailsafe:
    """AP_BattMonitor for one battery: low / critical by voltage (for BATT_LOW_TIMER) or by
    remaining capacity, checked while armed; each level once ("Battery 1 is low 14.10V used
    1234 mAh"), its action run only if at least as urgent as the last one (``priorities``:
    the firmware's actions, most urgent first)."""

    NONE, LOW, CRITICAL = 0, 1, 2

    def __init__(self, priorities: tuple[int, ...]) -> None:
        self.level = self.NONE
        self._priorities = priorities
        self._highest = len(priorities)
        self._low_since_s: float | None = None
        self._crit_since_s: float | None = None

    def update(self, now_s: float, *, armed: bool, voltage_v: float, consumed_mah: float, t: BatteryThresholds) -> tuple[list[tuple[int, str]], int | None]:
        """(texts, action to carry out or None)."""
        if not armed:
            return [], None
        remaining = t.capacity_mah - consumed_mah
        low_v = t.low_volt > 0.0 and voltage_v < t.low_volt
        crit_v = t.crit_volt > 0.0 and voltage_v < t.crit_volt
        low_c = t.low_mah > 0.0 and remaining < t.low_mah
        crit_c = t.crit_mah > 0.0 and remaining < t.crit_mah
        self._crit_since_s = (self._crit_since_s if self._crit_since_s is not None else now_s) if crit_v else None
        self._low_since_s = (self._low_since_s if self._low_since_s is not None else now_s) if low_v else None
        timer = t.low_timer_s
        level = self.NONE
        if (crit_v and timer > 0 and now_s - self._crit_since_s > timer) or crit_c:  # type: ignore[operator]
            level = self.CRITICAL
        elif (low_v and timer > 0 and now_s - self._low_since_s > timer) or low_c:  # type: ignore[operator]
            level = self.LOW
        if level <= self.level:
            return [], None
        self.level = level
        name, action = ("critical", t.crit_action) if level == self.CRITICAL else ("low", t.low_action)
        texts = [(SEVERITY_WARNING, f"Battery 1 is {name} {voltage_v:.2f}V used {consumed_mah:.0f} mAh")]
        priority = self._priorities.index(action) if action in self._priorities else len(self._priorities)
        if priority <= self._highest:
            self._highest = priority
            return texts, action
        return texts, None
