"""What each run of a sweep flies, drawn from its seed, and the command that replays it.

Run ``i`` of a sweep has seed ``seed0 + i`` and scenario ``scenarios[i % len(scenarios)]``.
The seed alone decides everything else: the starts and goals (``coralguide.scenario.
randomized(scenario, seed)``, as ``coralguide plan --seed``), the vehicle planned first, the
current (horizontal, magnitude uniform in [0, current_max_m_s], direction uniform; NED m/s,
rounded to mm/s so that the replay command carries it exactly) and the simulator's noise
seed. The first vehicle and the current come from a generator of their own (the seed with
a salt), so they are not correlated with the starts and goals.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from mission.sweep.world import FaultDraw, WorldOptions, draw_fault

from coralguide.vehicles import VEHICLES

_SALT = 0x5EE9  # separates this draw from randomized()'s generator on the same seed
CLOCKS = ("virtual", "wall")


@dataclass(frozen=True)
class SweepOptions:
    """The parameters of a sweep that every run shares. ``clock``: "virtual" (each flight on its
    own deterministic clock, as fast as the CPU goes: ``hardware.virtual_time``) or "wall" (a
    simulator child process at ``speedup`` simulated seconds per wall second, over loopback
    sockets); rate: setpoints per vehicle second."""

    scenarios: tuple[str, ...]
    runs: int
    seed0: int = 0
    current_max_m_s: float = 0.3
    current_variation: tuple[float, float] | None = None  # (std m/s, correlation time s)
    speedup: float = 10.0
    rate_hz: float = 10.0
    asv_vehicle: str = "blueboat"  # the surface role's platform (--asv-vehicle)
    clock: str = "virtual"
    world: WorldOptions = WorldOptions()  # estimation error, waves, links, faults (mission.sweep.world)
    # The plans' uncertainty budget (coralguide.uncertainty.sweep_budget): "auto" = the runs'
    # estimation preset's, "none", or an --uncertainty spec ("asv=0.7,auv=0.3,k=2").
    uncertainty: str = "auto"
    # Each run's simulator serves the Water Linked UGPS (--ugps): the ROV registered by its fixes and its
    # map kept on them in flight (in memory in virtual time, over HTTP on the wall clock; docs/ugps.md).
    ugps: bool = False

    def __post_init__(self) -> None:
        from coralguide.uncertainty import sweep_budget

        sweep_budget(self.uncertainty, self.world.estimation_error)  # a bad spec: ValueError naming --uncertainty
        if self.clock not in CLOCKS:
            raise ValueError(f"--clock {self.clock!r}: use {' or '.join(CLOCKS)}")
        if not self.scenarios:
            raise ValueError("--scenarios: name at least one scenario")
        if self.runs < 1:
            raise ValueError(f"--runs {self.runs}: must be at least 1")
        if not 0.0 <= self.current_max_m_s <= 2.0:
            raise ValueError(f"--current-max {self.current_max_m_s:g}: must be 0-2 m/s")
        if self.speedup <= 0:
            raise ValueError(f"--speedup {self.speedup:g}: must be positive")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["scenarios"] = list(self.scenarios)
        d["current_variation"] = list(self.current_variation) if self.current_variation else None
        if self.asv_vehicle == "blueboat":
            del d["asv_vehicle"]  # sweeps from before the surface platform was a choice compare equal
        if self.clock == "wall":
            del d["clock"]  # sweeps from before virtual time flew on the wall clock
        else:
            del d["speedup"]  # a virtual clock has no speed-up
        if self.world == WorldOptions():
            del d["world"]  # a kind world, as every sweep before the world was a choice
        if self.uncertainty == "auto":
            del d["uncertainty"]
        if not self.ugps:
            del d["ugps"]  # sweeps from before the UGPS was a choice compare equal
        return d


@dataclass(frozen=True)
class RunSpec:
    """One run: everything needed to fly it again."""

    index: int
    seed: int
    scenario: str
    first: str  # "asv" | "auv"
    current_ned_m_s: tuple[float, float, float]
    current_variation: tuple[float, float] | None
    speedup: float
    rate_hz: float
    asv_vehicle: str = "blueboat"
    clock: str = "virtual"
    world: WorldOptions = WorldOptions()
    fault: FaultDraw | None = None  # the fault this run meets (drawn when the world's faults are "random")
    uncertainty: str = "auto"
    ugps: bool = False  # the simulator serves the UGPS; the ROV registered (--auv-registration ugps) and kept on it

    def budget(self):
        """The ``coralguide.uncertainty.UncertaintyBudget`` this run plans with, or None."""
        from coralguide.uncertainty import sweep_budget

        return sweep_budget(self.uncertainty, self.world.estimation_error)

    @property
    def current_speed_m_s(self) -> float:
        return math.hypot(*self.current_ned_m_s)

    @property
    def name(self) -> str:
        return f"run-{self.index:05d}-{_slug(self.scenario)}-seed{self.seed}"

    def simulator_config(self) -> dict[str, Any]:
        """The ``SimulatorConfig`` fields of this run (what ``coralguide demo`` sets from its options)."""
        config = {"speedup": self.speedup if self.clock == "wall" else 1.0, "current_ned": self.current_ned_m_s, "current_variation": self.current_variation,
                  "seed": self.seed}
        if self.asv_vehicle != "blueboat":
            config["asv_vehicle"] = self.asv_vehicle
        return config | self.world.simulator_config()

    def replay_command(self) -> str:
        """The ``coralguide demo`` command that flies this run again (same plan, current and noise,
        ended as the run was: ``--stop-at-hold``).
        ``--current=`` with the equals sign: a value starting with a minus is not an option."""
        n, e, d = self.current_ned_m_s
        parts = ["coralguide", "demo", self.scenario, "--seed", str(self.seed), "--first", self.first,
                 f"--current={n:g},{e:g},{d:g}", "--sim-seed", str(self.seed), "--stop-at-hold"]
        parts += ["--clock", "virtual"] if self.clock == "virtual" else ["--speedup", f"{self.speedup:g}"]
        if self.current_variation is not None:
            parts += ["--current-variation", f"{self.current_variation[0]:g},{self.current_variation[1]:g}"]
        if self.rate_hz != 10.0:
            parts += ["--rate", f"{self.rate_hz:g}"]
        if self.asv_vehicle != "blueboat":
            parts += ["--asv-vehicle", self.asv_vehicle]
        w = self.world
        if w.estimation_error != "off":
            parts += ["--estimation-error", w.estimation_error]
        if w.sea_state:
            parts += ["--sea-state", f"{w.sea_state:g}"]
        if w.link:
            parts += ["--link", w.link]
        if self.fault is not None:
            parts += ["--fault-at", self.fault.replay_argument()]
        if self.ugps:
            parts += ["--ugps"]
        if self.uncertainty == "auto" and self.world.estimation_error != "off":
            parts += ["--uncertainty", self.world.estimation_error]
        elif self.uncertainty not in ("auto", "none"):
            parts += ["--uncertainty", self.uncertainty]
        return " ".join(parts)


def draw_run(options: SweepOptions, index: int) -> RunSpec:
    """Run ``index`` of the sweep ``options`` describes (deterministic)."""
    seed = options.seed0 + index
    scenario = options.scenarios[index % len(options.scenarios)]
    rng = np.random.default_rng([seed, _SALT])
    first = VEHICLES[int(rng.integers(2))]
    speed = float(rng.uniform(0.0, options.current_max_m_s))
    heading = float(rng.uniform(0.0, 2.0 * math.pi))
    current = (round(speed * math.cos(heading), 3) + 0.0, round(speed * math.sin(heading), 3) + 0.0, 0.0)
    return RunSpec(index, seed, scenario, first, current, options.current_variation, options.speedup, options.rate_hz, options.asv_vehicle,
                   options.clock, options.world, draw_fault(seed, options.world.faults), options.uncertainty, options.ugps)


def draw_runs(options: SweepOptions, skip: Sequence[int] = ()) -> list[RunSpec]:
    """Every run of the sweep but those in ``skip`` (indices already done), in order."""
    done = set(skip)
    return [draw_run(options, i) for i in range(options.runs) if i not in done]


def _slug(scenario: str) -> str:
    stem = scenario.replace("\\", "/").rsplit("/", 1)[-1]
    stem = stem[:-5] if stem.endswith(".toml") else stem
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in stem)
