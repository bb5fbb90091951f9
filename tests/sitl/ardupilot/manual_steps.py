"""Step responses in MANUAL, judged by SIM_STATE: the same commanded step through any simulator.

The ROV is flown with MANUAL_CONTROL (x forward, y right, z 0..1000 with 500 neutral and
above it up, r yaw right), the boat with RC overrides (channel 1 steering, 3 throttle,
1500 neutral), each held for ``hold_s`` of the vehicle's clock after ``rest_s`` at neutral.
Each response is the body-frame velocity (forward, right, down) and yaw rate from SIM_STATE
truth; a step's ``top`` is the mean of its main quantity over the last quarter of the hold,
its rise time the time from 10 % to 90 % of the change from its value at the step's start.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace

import numpy as np

from coralguide.scenario import Scenario

from gcs_link import MSG_ATTITUDE, MSG_SIM_STATE, FlightError, GcsLink, Truth

QUANTITIES = ("forward", "right", "down", "yaw_rate")  # m/s, m/s, m/s, rad/s (clockwise positive)
ROV_NEUTRAL = (0, 0, 500, 0)
BOAT_NEUTRAL = {1: 1500, 3: 1500}
STREAMS_HZ = {MSG_SIM_STATE: 25.0, MSG_ATTITUDE: 25.0}  # ArduRover (50 Hz loop) ignores 50 Hz requests


def slack_tether(scenario: Scenario, length_m: float = 200.0) -> Scenario:
    """``scenario`` with a tether too long to pull during the steps (a slack tether pulls nothing):
    the firmware's own models have none, so a step compares the hulls alone."""
    return replace(scenario, tether=replace(scenario.tether, length_m=length_m))


@dataclass(frozen=True)
class Step:
    """A held pilot input (``pilot``: MANUAL_CONTROL (x, y, z, r) or {RC channel: PWM}) and the
    quantity it should move (``main``, one of QUANTITIES; ``sign`` the expected direction).
    ``rest_s`` None: the module's rest at neutral before it; 0: straight after the last step."""

    name: str
    pilot: tuple[int, int, int, int] | dict[int, int]
    main: str
    sign: float = 1.0
    rest_s: float | None = None


# Heave first, so that the ROV is under water for the rest; its rise straight after (no thrust)
# is the net buoyancy against the drag.
ROV_STEPS = (
    Step("heave down, 50 %", (0, 0, 250, 0), "down"),
    Step("rise, no thrust", ROV_NEUTRAL, "down", sign=-1.0, rest_s=0.0),
    Step("surge, 50 %", (500, 0, 500, 0), "forward"),
    Step("sway right, 50 %", (0, 500, 500, 0), "right"),
    Step("yaw right, 50 %", (0, 0, 500, 500), "yaw_rate"),
)
BOAT_STEPS = (
    Step("surge, 50 %", {1: 1500, 3: 1750}, "forward"),
    Step("turn right at 50 %", {1: 1750, 3: 1750}, "yaw_rate"),
)


@dataclass
class StepResponse:
    """One step: samples from its start (``t_s``, and one array per quantity in QUANTITIES)."""

    step: Step
    t_s: list[float] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=lambda: {q: [] for q in QUANTITIES})

    def _series(self, quantity: str) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.t_s), np.array(self.values[quantity])

    def steady(self, quantity: str) -> float:
        """Mean of ``quantity`` over the last quarter of the hold."""
        t, v = self._series(quantity)
        if len(t) < 4:
            raise FlightError(f"step {self.step.name!r}: only {len(t)} SIM_STATE samples")
        return float(np.mean(v[t >= 0.75 * t[-1]]))

    @property
    def top(self) -> float:
        """The main quantity's steady value, in its expected direction (positive if it went that way)."""
        return self.step.sign * self.steady(self.step.main)

    @property
    def rise_time_s(self) -> float | None:
        """10 % to 90 % of the main quantity's change; None if it never got there."""
        t, v = self._series(self.step.main)
        change = self.steady(self.step.main) - v[0]
        if abs(change) < 1e-6:
            return None
        progress = (v - v[0]) / change
        low, high = np.flatnonzero(progress >= 0.1), np.flatnonzero(progress >= 0.9)
        if len(low) == 0 or len(high) == 0:
            return None
        return float(t[high[0]] - t[low[0]])


def _quantities(truth: Truth) -> dict[str, float]:
    forward, right, down = truth.body_velocity()
    return {"forward": forward, "right": right, "down": down, "yaw_rate": truth.yaw_rate_rad_s}


def run_steps(link: GcsLink, steps: tuple[Step, ...], *, rest_s: float = 4.0, hold_s: float = 8.0,
              boot_timeout_s: float = 120.0, step_timeout_s: float = 60.0) -> list[StepResponse]:
    """Arm in MANUAL and fly ``steps`` one after the other; their responses."""
    neutral = ROV_NEUTRAL if link.is_sub else BOAT_NEUTRAL
    link.pilot = neutral
    link.wait_for_clock(30.0)
    link.request_streams(STREAMS_HZ)
    link.set_mode("MANUAL", boot_timeout_s, hold_s=1.0)
    link.arm(boot_timeout_s)
    link.stay("MANUAL")
    responses = []
    for step in steps:
        link.pilot = neutral
        rest = rest_s if step.rest_s is None else step.rest_s
        t_rest = link.time_s
        link.until(f"rest before {step.name}", lambda: link.time_s - t_rest >= rest, step_timeout_s)
        response = StepResponse(step)
        t0 = link.time_s

        def record(truth: Truth, response: StepResponse = response, t0: float = t0) -> None:
            response.t_s.append(link.time_s - t0)
            for quantity, value in _quantities(truth).items():
                response.values[quantity].append(value)

        link.pilot = step.pilot
        link.on_truth.append(record)
        try:
            link.until(step.name, lambda: link.time_s - t0 >= hold_s, step_timeout_s)
        finally:
            link.on_truth.remove(record)
        responses.append(response)
    link.pilot = neutral
    return responses


def run_both(urls: dict[str, str], origin: tuple[float, float, float], *, sysids: dict[str, int] | None = None,
             timeout_s: float = 300.0, **options: float) -> dict[str, list[StepResponse]]:
    """``ROV_STEPS`` on "auv" and ``BOAT_STEPS`` on "asv", at once, each on its own link and thread."""
    sysids = sysids or {"auv": 1, "asv": 2}
    stop = threading.Event()
    links = {name: GcsLink(name, urls[name], sysids[name], origin, stop) for name in ("auv", "asv")}
    results: dict[str, list[StepResponse]] = {}
    errors: list[BaseException] = []

    def fly(name: str) -> None:
        try:
            results[name] = run_steps(links[name], ROV_STEPS if name == "auv" else BOAT_STEPS, **options)  # type: ignore[arg-type]
        except BaseException as err:
            errors.append(err)
            stop.set()

    threads = [threading.Thread(target=fly, args=(name,), name=f"steps-{name}", daemon=True) for name in links]
    try:
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout_s)
        stop.set()
        for thread in threads:
            thread.join(5.0)
        if errors:
            raise FlightError("; ".join(str(e) for e in errors))
        missing = [name for name in links if name not in results]
        if missing:
            raise FlightError(f"steps not finished within {timeout_s:g} s wall: {missing}")
        return results
    finally:
        stop.set()
        for link in links.values():
            link.close()
