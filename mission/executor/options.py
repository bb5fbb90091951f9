"""How a mission is flown (``ExecutorOptions``) and how it ended (``MissionResult``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mission.events import MissionState
from mission.executor.envelope import EnvelopeOptions
from mission.executor.failsafes import FailsafeOptions
from mission.executor.guidance import BoatGuidanceOptions
from mission.executor.preflight import PreflightOptions, PreflightReport
from mission.executor.sync import SyncOptions
from mission.executor.tether_monitor import TetherLimits


@dataclass(frozen=True)
class ExecutorOptions:
    """How a mission is flown. Times are vehicle seconds unless they say wall."""

    rate_hz: float = 10.0
    snapshot_rate_hz: float = 10.0
    preflight: PreflightOptions = field(default_factory=PreflightOptions)
    failsafes: FailsafeOptions = field(default_factory=FailsafeOptions)
    sync: SyncOptions = field(default_factory=SyncOptions)
    tether: TetherLimits = field(default_factory=TetherLimits)
    boat: BoatGuidanceOptions = field(default_factory=BoatGuidanceOptions)
    envelope: EnvelopeOptions = field(default_factory=EnvelopeOptions)  # the setpoint envelope in front of the links
    current_reserve_m_s: float = 0.0  # fly the plan's clock slow enough to hold it in a current this strong
    force_arm: bool = False
    approach_tolerance_m: float = 0.15
    settled_speed_m_s: float = 0.08  # horizontal: at rest at the start or the goal
    approach_settle_s: float = 20.0
    goal_tolerance_m: float = 0.5
    goal_settle_s: float = 15.0
    replan_deviation_m: float | None = 2.5
    replan_after_s: float = 3.0
    max_replans: int = 3
    on_done: str = "hold"  # hold (at the goals until released) | disarm | release (hold modes, then leave)
    done_hold_s: float | None = None  # on_done hold: release after holding this long (None: until the operator releases)
    hold_poll_s: float = 0.1  # wall
    unattended_hold_s: float | None = None  # nobody to resume (demo, --yes): abort after holding this long

    def __post_init__(self) -> None:
        if not 1.0 <= self.rate_hz <= 50.0:
            raise ValueError(f"--rate {self.rate_hz:g}: the setpoint rate must be 1-50 Hz (10 is the default)")
        if self.on_done not in ("hold", "disarm", "release"):
            raise ValueError(f"--on-done {self.on_done}: hold, disarm or release")
        if self.done_hold_s is not None and not self.done_hold_s >= 0:
            raise ValueError(f"--hold-s {self.done_hold_s:g}: seconds of vehicle time to hold after the mission, 0 or more")
        if not 0.0 <= self.current_reserve_m_s < 2.0:
            raise ValueError(f"--current-reserve {self.current_reserve_m_s:g}: the current to keep speed in hand for, 0 to 2 m/s")


@dataclass
class MissionResult:
    state: MissionState
    reason: str
    preflight: PreflightReport | None = None
    replans: int = 0
    plan_time_s: float = 0.0
    failsafes: list[str] = field(default_factory=list)
    contacts: int = 0  # contacts the vehicles reported from arming on (any makes the outcome a failure)
    release: str | None = None  # what each vehicle's own failsafes do now that CoralGuide left them

    @property
    def completed(self) -> bool:
        return self.state is MissionState.DONE
