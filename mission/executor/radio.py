"""The mission's side of one radio for the pair: its loss is one event, and what each vehicle does then.

Over one radio (``hardware.radio``) the radio lost is both vehicles unreachable at once. The failsafe
monitor (``mission.executor.failsafes``) sees each vehicle's link go silent; ``RadioLossJudge`` turns the two
into one ``link`` trigger for the whole mission ("radio lost: both vehicles unreachable"), naming
what each vehicle's own GCS failsafe will do on its side (read from the parameters preflight read:
``hardware.param_checks``' wording), and keeps a vehicle lost alone over a radio that still
hears the other (a tether cut, a vehicle's own fault) a loss of that vehicle only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping

from coralguide.vehicles import VEHICLES
from hardware.param_checks import ardurover_rules, ardusub_rules
from hardware.radio import ROLE_WORDS as WHO, SharedRadio
from hardware.vehicle import VehicleAdapter
from mission.executor.failsafes import Trigger

if TYPE_CHECKING:
    from mission.executor.vehicle_profile import VehicleProfile

DEFAULT_GCS_TIMEOUT_S = 5.0  # FS_GCS_TIMEOUT's default on ArduSub and ArduRover
# The other vehicle's silence, as a share of the link-loss time, at which one vehicle's loss is taken
# as the radio's: the two vehicles' last frames came over the same radio within a cycle or two.
TOGETHER = 0.5


def _rule_text(rules, name: str, value: float | None) -> str:
    rule = next(r for r in rules if name in r.names)
    if value is None:
        return f"{name} not read"
    return rule.judge(value)[1]


def own_failsafe(vehicle: str, profile: VehicleProfile) -> str:
    """What ``vehicle``'s own GCS failsafe does when its ground station goes silent (its
    firmware's rules, ``profile.gcs_loss``, over the parameters this session read)."""
    return f"{WHO[vehicle]}: {profile.gcs_loss(parameters_of(profile.adapter))}"


def _when(params: Mapping[str, float]) -> str:
    enable = params.get("FS_GCS_ENABLE")
    off = enable is not None and int(enable) == 0
    return "" if off or enable is None else f" after {params.get('FS_GCS_TIMEOUT', DEFAULT_GCS_TIMEOUT_S):g} s"


def sub_gcs_loss(params: Mapping[str, float]) -> str:
    """ArduSub's GCS failsafe (and its pilot-input failsafe) from its ``params``."""
    rules = ardusub_rules(gcs_system_id=255, pilot_input_period_s=1.0, plan_speed_m_s=0.0)
    enable = params.get("FS_GCS_ENABLE")
    text = _rule_text(rules, "FS_GCS_ENABLE", enable)
    pilot = params.get("FS_PILOT_INPUT")
    pilot_text = ""
    if pilot is not None:
        pilot_timeout = params.get("FS_PILOT_TIMEOUT")
        after = f" after {pilot_timeout:g} s" if pilot_timeout is not None and int(pilot) != 0 else ""
        pilot_text = f", {_rule_text(rules, 'FS_PILOT_INPUT', pilot)}{after}"
    return f"{text}{_when(params)} (FS_GCS_ENABLE={_shown(enable)}){pilot_text}"


def rover_gcs_loss(params: Mapping[str, float]) -> str:
    """ArduRover's GCS failsafe (with its ``FS_ACTION``) from its ``params``."""
    rules = ardurover_rules(gcs_system_id=255, plan_speed_m_s=0.0)
    enable = params.get("FS_GCS_ENABLE")
    text = _rule_text(rules, "FS_GCS_ENABLE", enable)
    if enable is not None and int(enable) in (1, 2):
        text = f"GCS loss runs {_rule_text(rules, 'FS_ACTION', params.get('FS_ACTION'))}"
    return f"{text}{_when(params)} (FS_GCS_ENABLE={_shown(enable)}, FS_ACTION={_shown(params.get('FS_ACTION'))})"


def _shown(value: float | None) -> str:
    return "?" if value is None else f"{value:g}"


def parameters_of(adapter: VehicleAdapter) -> dict[str, float]:
    """The parameters this session has read from the vehicle (preflight reads the failsafe ones)."""
    return {name: float(p.value) for name, p in adapter.params.cache.items()}


def radio_missing(radio: SharedRadio, vehicle: str, timeout_s: float) -> str:
    """Why ``vehicle`` was not found on the radio within ``timeout_s``, with what was heard and the fix."""
    heard = ", ".join(a.describe() for a in radio.autopilots.values()) or "no autopilot at all"
    fixed = radio.options.system_ids.get(vehicle)
    wanted = (f"system {fixed} (--{vehicle}-sysid)" if fixed is not None else
              "a boat (MAV_TYPE SURFACE_BOAT or GROUND_ROVER)" if vehicle == "asv" else "a submarine (MAV_TYPE SUBMARINE)")
    return (f"no HEARTBEAT from {wanted} on the radio {radio.spec.text} within {timeout_s:g} s (heard: {heard}); "
            f"check that the boat's router forwards {WHO[vehicle]}, or name it with --{vehicle}-sysid")


class RadioLossJudge:
    """Merges the two vehicles' link losses over one radio into one event (the module docstring)."""

    def __init__(self, radio: SharedRadio, profiles: Mapping[str, VehicleProfile], link_loss_s: float) -> None:
        self.radio = radio
        self.profiles = profiles  # each vehicle's adapter and firmware (mission.executor.vehicle_profile)
        self.link_loss_s = link_loss_s
        self._merged: set[str] = set()  # vehicles whose loss the radio-loss event already reported

    def what_each_does(self) -> str:
        return "; ".join(own_failsafe(v, self.profiles[v]) for v in VEHICLES)

    def judge(self, triggers: list[Trigger], silence_s: Mapping[str, float | None], active_links: set[str]) -> list[Trigger]:
        """``triggers`` with the link losses of this round made one radio loss where they are one.

        ``silence_s``: each vehicle's silence [vehicle s]; ``active_links``: vehicles whose link failsafe
        was already latched before this round."""
        self._merged &= active_links | {t.vehicle for t in triggers if t.kind == "link" and t.vehicle}  # cleared ones forgotten
        lost = [t for t in triggers if t.kind == "link" and t.vehicle in VEHICLES]
        if not lost:
            return triggers
        others = [t for t in triggers if t not in lost]
        out = list(others)
        fresh = [t for t in lost if t.vehicle not in self._merged]
        if not fresh:
            return out  # already told as the radio's loss
        names = {t.vehicle for t in fresh}
        for t in fresh:
            other = "auv" if t.vehicle == "asv" else "asv"
            quiet = silence_s.get(other)
            together = other in names or other in active_links or quiet is None or quiet > TOGETHER * self.link_loss_s
            if together or not self.radio.connected:
                names |= {t.vehicle, other}
        if names == set(VEHICLES):
            self._merged |= names
            silent = ", ".join(f"{v} {silence_s[v]:.1f} s" if silence_s.get(v) is not None else f"{v} never heard" for v in VEHICLES)
            text = (f"radio {self.radio.spec.text} lost: both vehicles unreachable at once (nothing heard: {silent}); "
                    f"each vehicle's own failsafe acts on its side: {self.what_each_does()}; CoralGuide's action, as soon as "
                    "the radio carries it")
            out.append(Trigger("link", None, text, fresh[0].action))
            return out
        for t in fresh:
            heard = "auv" if t.vehicle == "asv" else "asv"
            out.append(Trigger(t.kind, t.vehicle, f"{t.text}; the radio still hears {WHO[heard]}: {WHO[t.vehicle]}'s side "
                               f"(its tether, its router port, the vehicle itself); {own_failsafe(t.vehicle, self.profiles[t.vehicle])}; "
                               "CoralGuide's action",
                               t.action))
        return out
