"""Ending a run nobody attends, as a sweep does: at a hold before the plan's end, or past its time bound.

A sweep's run has nobody to answer a hold, so a hold before the plan's end ends it at once
(outcome ``held``, the executor stopped); and every run has a time bound (outcome
``timeout``): in virtual time ``SLOWDOWN`` times the plan and a start-up allowance in the
flight's own seconds, on the wall clock the same in simulated seconds at the speed-up plus a
margin. ``coralguide demo --stop-at-hold`` (a row's replay command) ends its flight the same
way, so that the replay of a held run is the run.
"""

from __future__ import annotations

from typing import Any

# Preflight, arming and the approach take up to a couple of simulated minutes on top of the
# plan; a plan whose clock the governor slows for a lagging vehicle in a current takes several
# times its duration; a loaded machine runs a wall-clock simulator slower than asked.
WALL_MARGIN_S, SIM_ALLOWANCE_S, SLOWDOWN = 60.0, 150.0, 4.0


def plan_seconds(data: Any, current_reserve_m_s: float) -> float:
    """The plan's duration [s] at the rate the executor flies it with ``current_reserve_m_s``
    (``mission.executor.sync.plan_rate_for_current``: slower in a current)."""
    from mission.executor.sync import plan_rate_for_current

    rate = plan_rate_for_current(data, current_reserve_m_s) if current_reserve_m_s > 0 else 1.0
    return float(data.t_s[-1]) / rate


def run_bound_s(plan_s: float, *, virtual: bool, speedup: float) -> float:
    """The run's time bound: in the flight's own seconds in virtual time, else wall seconds."""
    if virtual:
        return SLOWDOWN * (plan_s + SIM_ALLOWANCE_S)
    return WALL_MARGIN_S + SLOWDOWN * (plan_s + SIM_ALLOWANCE_S) / speedup


class UnattendedWatchdog:
    """Ends a run nobody attends: at a hold before the plan's end, or past ``bound_s`` on the
    flight's ``timebase`` (the wall clock's seconds, or virtual ones). ``why``: (outcome,
    reason) once it ended the run, else None; subscribe ``on_snapshot`` and ``on_event`` to
    the flight's bus, ``start`` it with the executor, ``finish`` it after the flight."""

    def __init__(self, bound_s: float, timebase) -> None:
        self.bound_s = bound_s
        self.why: tuple[str, str] | None = None
        self._executor = None
        self._timebase = timebase
        self._done = timebase.Event()
        self._thread = None
        self.pilot_input_lost = False  # ArduSub's pilot-input failsafe fired: no MANUAL_CONTROL for 3 vehicle s

    def start(self, executor) -> None:
        self._executor = executor
        self._thread = self._timebase.Thread(self._bound, "sweep-watchdog")
        self._thread.start()

    def on_snapshot(self, snapshot) -> None:
        if self.why is None and self._executor is not None and snapshot.state.value == "holding" \
                and snapshot.plan_time_s < snapshot.plan_duration_s - 1e-6 and snapshot.reason != "mission complete":
            self.why = ("held", snapshot.reason or "held before the plan's end")
            self._executor.stop()

    def on_event(self, event) -> None:
        if event.kind == "statustext" and event.vehicle == "auv" and "lost manual control" in event.text.lower():
            self.pilot_input_lost = True

    def _bound(self) -> None:
        if not self._done.wait(self.bound_s) and self.why is None:
            clock = "virtual" if self._timebase.virtual else "wall"
            self.why = ("timeout", f"not finished within {self.bound_s:.0f} s of {clock} time")
            self._executor.stop()

    def finish(self) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join(1.0)
