"""The executor's failsafe round, every cycle: what fired, reported, and the first that acts.

``FailsafeWatch.check`` puts together what ``mission.executor.failsafes.FailsafeMonitor`` judges for
each vehicle (its state and estimate, how long its link has been silent, whether it should be
in GUIDED and armed, how far its autopilot's estimate diverges from the independent filter),
reports every failsafe that has just fired or cleared as a ``failsafe`` event, and adds the
setpoint envelope's own trigger (``mission.executor.envelope``: targets refused for too long). While
the vehicles already hold, failsafes are reported and none acts. Over one radio for the pair
(``hardware.radio``) both vehicles going silent together is one event, the radio's loss, saying
what each vehicle's own failsafe will do (``mission.executor.radio``).
"""

from __future__ import annotations

from typing import Callable, Mapping

from hardware.radio import radio_of
from coralguide.vehicles import VEHICLES
from hardware.vehicle import VehicleAdapter
from mission.executor.envelope import EnvelopeGuards
from mission.executor.estimation import VehicleEstimates
from mission.events import TetherSnapshot
from mission.executor.failsafes import Action, FailsafeMonitor, Trigger, Uncertainty, VehicleWatch
from mission.executor.radio import RadioLossJudge
from mission.executor.vehicle_profile import VehicleProfile

# event(kind, text, level, vehicle, **data): the executor's event publisher
Report = Callable[..., None]


class FailsafeWatch:
    """Runs the failsafe round for the executor; ``triggered`` lists every trigger's text."""

    def __init__(self, adapters: Mapping[str, VehicleAdapter], profiles: Mapping[str, VehicleProfile], monitor: FailsafeMonitor,
                 envelope: EnvelopeGuards, estimates: VehicleEstimates, expect: dict[str, dict[str, bool]], report: Report,
                 budget_m: Mapping[str, float] | None = None) -> None:
        """``profiles``: each vehicle's firmware (``mission.executor.vehicle_profile``: what its own
        failsafes do, for the radio's loss); ``budget_m``: each vehicle's 1-sigma the plan was made
        for (its ``uncertainty``), or None."""
        self.adapters = adapters
        self.budget_m = dict(budget_m or {})
        self.monitor = monitor
        self.envelope = envelope
        self.estimates = estimates
        self.expect = expect  # per vehicle: should it be in GUIDED, armed (VehicleControl keeps it)
        self._report = report
        self.triggered: list[str] = []
        radio = radio_of(a.link for a in adapters.values())
        self.radio = RadioLossJudge(radio, profiles, monitor.options.link_loss_s) if radio is not None else None

    def check(self, states, estimates, tether: TetherSnapshot | None, now_v: float, *, approach: bool = False,
              holding: bool = False) -> Trigger | None:
        """The failsafes that just fired, each an event; the first that acts (None while holding:
        they are reported, the vehicles already hold). On the approach the geofence and the tether
        are not judged: the vehicles are on their way back from wherever they drifted, on legs
        already checked clear."""
        watches = {}
        for v in VEHICLES:
            link = self.adapters[v].link
            live = self.estimates.uncertainty(v) if v in self.budget_m else None
            uncertainty = Uncertainty(live[0], live[1], self.budget_m[v]) if live is not None else None
            watches[v] = VehicleWatch(states[v], estimates[v], link.silence_vehicle_s(), self.expect[v]["guided"] and not holding,
                                      self.expect[v]["armed"], link.silence_wall_s(), self.estimates.divergence(v), uncertainty)
        first_acting = None
        lost_before = {v for v in VEHICLES if self.monitor.is_active("link", v)}
        triggers = self.monitor.check(watches, tether, now_v)
        if self.radio is not None:
            triggers = self.radio.judge(triggers, {v: w.silence_s for v, w in watches.items()}, lost_before)
        for trigger in triggers:
            if approach and trigger.kind in ("geofence", "tether"):
                continue
            self.triggered.append(trigger.text)
            if holding:
                self._report("failsafe", f"{trigger.text} (while holding)", "warning", trigger.vehicle, failsafe=trigger.kind)
                if trigger.kind == "disarmed":  # its own failsafe disarmed it: resuming will ask to re-arm
                    self.expect[trigger.vehicle]["armed"] = False
                continue
            self._report("failsafe", f"{trigger.text}: {trigger.action.value}", "warning" if trigger.action is Action.WARN else "critical",
                         trigger.vehicle, failsafe=trigger.kind, action=trigger.action.value)
            if trigger.action is not Action.WARN and first_acting is None:
                first_acting = trigger
        for kind, vehicle in self.monitor.cleared:
            self._report("failsafe", f"{kind} failsafe cleared" + (f" on {vehicle}" if vehicle else ""), "info", vehicle, failsafe=kind, cleared=True)
        if first_acting is None and not holding and (first_acting := self.envelope.trigger()) is not None:
            self.triggered.append(first_acting.text)
            self._report("failsafe", f"{first_acting.text}: {first_acting.action.value}", "critical", first_acting.vehicle,
                         failsafe="envelope", action=first_acting.action.value)
        return first_acting
