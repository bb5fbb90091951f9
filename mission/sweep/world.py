"""The world a sweep's runs fly in: the simulator's estimation error, waves, links and faults.

A sweep's world is what the sea does to a mission that no plan controls. ``WorldOptions``
names it: the autopilots' estimation error (``off``, ``realistic``, ``poor``, ``rtk``:
``sitl.mavlink.estimator``), the sea state (WMO 0-6, the waves the boat rides), the links'
impairment (``loss=0.05,delay=0.05,jitter=0.02``, as ``coralguide sitl --link``) and the
faults (``random``: one run in ``FAULT_SHARE`` draws one fault of ``FAULTS``). ``--world sea``
is the preset ``SEA``: realistic estimation, sea state 3, a lossy and late link, a current
that wanders, a random fault in one run in five.

A drawn fault happens at a drawn share of the plan (20-70 % of its duration): the sweep's
watchdog injects it into the simulator when the plan's clock gets there (``FaultTrigger``),
so it meets the mission while it flies, whatever the start-up took. Its row says which.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

ESTIMATION = ("off", "realistic", "poor", "rtk")
# The faults a sweep draws from (``sitl.faults`` syntax, durations in simulated seconds).
FAULTS: dict[str, str] = {
    "dvl-bottom-lock-lost": "auv:dvl-no-lock+20",  # the DVL loses the bottom for 20 s: the ROV dead-reckons
    "boat-gps-lost": "asv:gps-loss+15",  # the boat's GPS gives no fix for 15 s: ArduRover's EKF failsafe
    "rov-link-cut": "auv:link-drop+8",  # the ROV's link is silent both ways for 8 s
    "boat-link-cut": "asv:link-drop+8",
    "leak": "auv:leak",  # the ROV's leak detector reads wet (FS_LEAK_ENABLE: surface)
    "weak-thruster": "auv:thruster:1=0.5",  # one of the ROV's horizontal thrusters gives half its thrust
    "low-battery": "auv:battery:charge=12%",  # the ROV's pack at 12 %: its battery failsafe
}
FAULT_SHARE = 0.2  # with faults "random": the share of runs that draw a fault
FAULT_WINDOW = (0.2, 0.7)  # when it happens, as a share of the plan's duration
_FAULT_SALT = 0xFA17


@dataclass(frozen=True)
class WorldOptions:
    """What the simulator does to every run (see the module docstring)."""

    estimation_error: str = "off"
    sea_state: float = 0.0
    link: str = ""  # an impairment spec for both vehicles' links, "" for clean links
    faults: str = "none"  # "none" or "random"

    def __post_init__(self) -> None:
        if self.estimation_error not in ESTIMATION:
            raise ValueError(f"--estimation-error {self.estimation_error!r}: use one of {', '.join(ESTIMATION)}")
        if not 0.0 <= self.sea_state <= 6.0:
            raise ValueError(f"--sea-state {self.sea_state:g}: a WMO sea state 0 (flat) to 6")
        if self.faults not in ("none", "random"):
            raise ValueError(f"--faults {self.faults!r}: use none or random")

    def simulator_config(self) -> dict:
        """The ``sitl.runner.SimulatorConfig`` fields this world sets (none for a kind world)."""
        config: dict = {}
        if self.estimation_error != "off":
            config["estimation_error"] = self.estimation_error
        if self.sea_state:
            config["sea_state"] = self.sea_state
        if self.link:
            config["links"] = (self.link,)
        return config


SEA = WorldOptions(estimation_error="realistic", sea_state=3.0, link="loss=0.05,delay=0.05,jitter=0.02", faults="random")
SEA_CURRENT_MAX_M_S = 0.3
SEA_CURRENT_VARIATION = (0.05, 60.0)  # the sea preset's current wanders: std m/s, correlation time s
WORLDS = {"sea": SEA}


@dataclass(frozen=True)
class FaultDraw:
    """One run's fault: its name in ``FAULTS`` and when, as a share of the plan's duration."""

    name: str
    at_plan_share: float

    @property
    def spec(self) -> str:
        return FAULTS[self.name]

    def describe(self) -> str:
        return f"{self.name} ({self.spec}) at {100 * self.at_plan_share:.0f}% of the plan"

    def replay_argument(self) -> str:
        """``--fault-at NAME@SHARE`` of ``coralguide demo``."""
        return f"{self.name}@{self.at_plan_share:g}"


def draw_fault(seed: int, faults: str) -> FaultDraw | None:
    """The fault of the run with ``seed`` (None: no fault), from a generator of its own."""
    if faults != "random":
        return None
    rng = np.random.default_rng([seed, _FAULT_SALT])
    if rng.uniform() >= FAULT_SHARE:
        return None
    name = sorted(FAULTS)[int(rng.integers(len(FAULTS)))]
    return FaultDraw(name, round(float(rng.uniform(*FAULT_WINDOW)), 3))


def parse_fault_at(text: str | None) -> FaultDraw | None:
    """``NAME@SHARE`` (``--fault-at``), e.g. ``leak@0.4``; ValueError names the fix."""
    if not text:
        return None
    name, sep, share = text.partition("@")
    if name not in FAULTS or not sep:
        raise ValueError(f"--fault-at {text!r}: NAME@SHARE of the plan, NAME one of {', '.join(sorted(FAULTS))}")
    try:
        at = float(share)
    except ValueError:
        at = -1.0
    if not 0.0 <= at <= 1.0:
        raise ValueError(f"--fault-at {text!r}: SHARE is the share of the plan's duration, 0-1 (e.g. leak@0.4)")
    return FaultDraw(name, at)


class FaultTrigger:
    """Injects ``fault`` through ``inject(spec)`` once the plan's clock reaches its share of the
    plan (``on_snapshot``, a bus subscriber's callback: on the flight's own clock)."""

    def __init__(self, fault: FaultDraw, inject: Callable[[str], None]) -> None:
        self.fault = fault
        self._inject = inject
        self.injected_at_plan_s: float | None = None

    def on_snapshot(self, snapshot) -> None:
        if self.injected_at_plan_s is not None or snapshot.plan_duration_s <= 0:
            return
        if snapshot.state.value == "running" and snapshot.plan_time_s >= self.fault.at_plan_share * snapshot.plan_duration_s:
            self.injected_at_plan_s = float(snapshot.plan_time_s)
            self._inject(self.fault.spec)
