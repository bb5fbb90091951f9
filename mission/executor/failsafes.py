"""What can go wrong during a mission, watched every cycle, each with a configurable action.

``FailsafeMonitor.check`` looks at both vehicles and the tether and returns the failsafes
that have just started (each latches until its condition clears, so it fires once):

- ``link``: nothing heard from a vehicle for ``link_loss_s`` of vehicle time;
- ``mode`` / ``disarmed``: a vehicle left GUIDED or disarmed without being told to;
- ``tether``: the tether at its limit ratio (beyond the ``near`` ratio the plan clock already waits);
- ``estimator``: for ``estimator_s``, the autopilot's EKF unhealthy (variances above 0.8, no absolute
  position) or its position diverging from the independent filter beside it (``mission.executor.estimation``);
- ``geofence``: a vehicle outside the plan's bounds by more than ``geofence_margin_m``;
- ``leak``: the firmware's "Leak Detected" STATUSTEXT;
- ``battery``: below ``low_battery_pct``;
- ``uncertainty``: for ``uncertainty_s``, a vehicle's live position uncertainty (its independent
  filter's 1-sigma, or the UGPS map's) above the 1-sigma the plan was budgeted for (the plan
  file's ``uncertainty``): the plan's margins no longer cover where the vehicle may really be.

Actions: ``warn`` (an event only), ``hold`` (both vehicles hold), ``surface`` (the ROV surfaces,
the boat holds), ``abort`` (both hold, then disarm once the operator confirms).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from coralguide.world import Bounds
from hardware.telemetry import VehicleState
from mission.events import Kinematics, TetherSnapshot


class Action(str, Enum):
    WARN = "warn"
    HOLD = "hold"
    SURFACE = "surface"
    ABORT = "abort"


@dataclass(frozen=True)
class FailsafeOptions:
    link_loss_s: float = 1.5  # vehicle seconds of silence, and at least ...
    link_loss_min_wall_s: float = 0.4  # ... this many wall seconds (a simulator far faster than real time)
    estimator_s: float = 2.0
    geofence_margin_m: float = 1.0
    low_battery_pct: float = 20.0
    uncertainty_s: float = 5.0
    actions: dict[str, Action] = field(default_factory=lambda: {
        "link": Action.HOLD, "mode": Action.HOLD, "disarmed": Action.HOLD, "tether": Action.HOLD,
        "estimator": Action.HOLD, "geofence": Action.HOLD, "leak": Action.SURFACE, "battery": Action.HOLD,
        "uncertainty": Action.HOLD,
    })

    def action(self, kind: str) -> Action:
        return self.actions.get(kind, Action.HOLD)


@dataclass(frozen=True)
class Trigger:
    kind: str
    vehicle: str | None
    text: str
    action: Action


@dataclass
class VehicleWatch:
    """What the monitor needs of one vehicle this cycle."""

    state: VehicleState
    estimate: Kinematics | None
    silence_s: float | None  # vehicle seconds since anything was heard
    expect_guided: bool
    expect_armed: bool
    silence_wall_s: float | None = None  # wall seconds since anything was heard
    divergence: str | None = None  # why the independent filter disagrees with the autopilot, if it does
    uncertainty: "Uncertainty | None" = None  # its live position uncertainty against the plan's budget


@dataclass(frozen=True)
class Uncertainty:
    """A vehicle's live horizontal 1-sigma per axis (m), where it comes from, and the plan's budget (m)."""

    sigma_m: float
    source: str
    budget_m: float

    @property
    def exceeded(self) -> bool:
        return self.sigma_m > self.budget_m


class FailsafeMonitor:
    """Edge-triggered failsafes over both vehicles."""

    def __init__(self, bounds: Bounds, options: FailsafeOptions = FailsafeOptions()) -> None:
        self.bounds = bounds
        self.options = options
        self._active: set[tuple[str, str | None]] = set()
        self._ekf_bad_since: dict[str, float] = {}
        self._uncertain_since: dict[str, float] = {}
        self._leaks: set[str] = set()
        self.cleared: list[tuple[str, str | None]] = []

    def note_text(self, vehicle: str, text: str) -> None:
        if "leak" in text.lower() and "clear" not in text.lower():
            self._leaks.add(vehicle)

    def is_active(self, kind: str, vehicle: str | None = None) -> bool:
        """This failsafe fired on this vehicle and has not cleared (the radio's loss judge asks)."""
        return (kind, vehicle) in self._active

    @property
    def active(self) -> frozenset[tuple[str, str | None]]:
        return frozenset(self._active)

    def reset(self, kinds: set[str] | None = None) -> None:
        """Forget latched failsafes (after the operator resumed), so they can fire again."""
        self._active = {k for k in self._active if kinds is not None and k[0] not in kinds}

    def check(self, vehicles: dict[str, VehicleWatch], tether: TetherSnapshot | None, vehicle_time_s: float) -> list[Trigger]:
        now_true: dict[tuple[str, str | None], str] = {}
        o = self.options
        for name, w in vehicles.items():
            wall_ok = w.silence_wall_s is None or w.silence_wall_s > o.link_loss_min_wall_s
            if w.silence_s is None or (w.silence_s > o.link_loss_s and wall_ok):
                silent = "never heard" if w.silence_s is None else f"nothing heard for {w.silence_s:.1f} s"
                now_true[("link", name)] = f"link to {name} lost ({silent})"
                continue  # the rest of its state is stale
            s = w.state
            if w.expect_armed and not s.armed:
                now_true[("disarmed", name)] = f"{name} disarmed unexpectedly"
            elif w.expect_guided and s.mode_name and s.mode_name != "GUIDED":
                now_true[("mode", name)] = f"{name} left GUIDED (now {s.mode_name})"
            if (s.ekf is not None and not s.ekf.healthy) or w.divergence:
                since = self._ekf_bad_since.setdefault(name, vehicle_time_s)
                if vehicle_time_s - since >= o.estimator_s:
                    if w.divergence:
                        why = w.divergence
                    else:
                        why = (f"variances vel {s.ekf.velocity_variance:.2f} pos {s.ekf.pos_horiz_variance:.2f}; "
                               + ", ".join(s.ekf.flag_names()))
                    now_true[("estimator", name)] = f"{name} estimator unhealthy for {vehicle_time_s - since:.1f} s ({why})"
            else:
                self._ekf_bad_since.pop(name, None)
            u = w.uncertainty
            if u is not None and u.exceeded:
                since = self._uncertain_since.setdefault(name, vehicle_time_s)
                if vehicle_time_s - since >= o.uncertainty_s:
                    now_true[("uncertainty", name)] = (f"{name} position uncertainty {u.sigma_m:.2f} m ({u.source}) above the plan's "
                                                       f"budget of {u.budget_m:.2f} m for {vehicle_time_s - since:.1f} s")
            else:
                self._uncertain_since.pop(name, None)
            if w.estimate is not None and w.estimate.position_ned is not None:
                p = np.asarray(w.estimate.position_ned)
                m = o.geofence_margin_m
                b = self.bounds
                if not (b.north_m[0] - m <= p[0] <= b.north_m[1] + m and b.east_m[0] - m <= p[1] <= b.east_m[1] + m):
                    now_true[("geofence", name)] = f"{name} outside the plan's bounds by more than {m:g} m at {np.round(p, 1).tolist()}"
            if name in self._leaks:
                now_true[("leak", name)] = f"{name} reports a leak"
            if s.battery_remaining_pct is not None and s.battery_remaining_pct < o.low_battery_pct:
                now_true[("battery", name)] = f"{name} battery {s.battery_remaining_pct:.0f} % (below {o.low_battery_pct:g} %)"
        if tether is not None and tether.level in ("limit", "over"):
            now_true[("tether", None)] = f"tether at {100 * tether.ratio:.0f} % of its length"
        triggers = [Trigger(kind, vehicle, text, o.action(kind)) for (kind, vehicle), text in now_true.items()
                    if (kind, vehicle) not in self._active]
        self.cleared = [key for key in self._active if key not in now_true]
        self._active = set(now_true)
        return triggers
