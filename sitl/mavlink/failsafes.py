"""Failsafe state machines of ArduSub (GCS, pilot input) and ArduRover (GCS).

Each ``update`` takes simulation time and the inputs the firmware looks at and returns
a ``FailsafeOutcome`` (texts to send, what to do); the personality carries it out.
Logic follows ``ArduSub/failsafe.cpp``, ``Rover/Rover.cpp`` (gcs_failsafe_check) and
``Rover/failsafe.cpp`` (failsafe_trigger).
"""

from __future__ import annotations

from dataclasses import dataclass, field

SEVERITY_CRITICAL = 2
SEVERITY_WARNING = 4
SEVERITY_INFO = 6

_GCS_WARN_PERIOD_S = 30.0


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
            out.texts.append((SEVERITY_WARNING, "GCS Failsafe"))
            if mode == self.AUTO and enable == 2:
                out.texts.append((SEVERITY_WARNING, "Failsafe - Continuing Auto Mode"))
            elif fs_action in (1, 3):
                out.modes = (self.RTL, self.HOLD)
            elif fs_action in (2, 4):
                out.modes = (self.HOLD,)
        return out
