"""The vehicle parameters a tethered mission depends on, read and judged before it starts.

Each ``ParamRule`` names a parameter (with its pre-4.7 name where ArduPilot renamed it),
says what a mission needs of it and, where a safer value exists, what CoralGuide would set.
``check_params`` reads them over the link and returns one ``ParamFinding`` per rule; it
changes nothing unless ``apply=True`` and the rule has a suggested value (the operator's
decision, never a default). A parameter the firmware does not have is reported as such.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from hardware.params import ParamClient

OK, WARN, BLOCK = "ok", "warning", "blocking"


@dataclass(frozen=True)
class ParamRule:
    """``judge(value) -> (level, why)``; ``suggest`` the value CoralGuide would set (or None)."""

    names: tuple[str, ...]
    judge: Callable[[float], tuple[str, str]]
    suggest: float | None = None
    missing_level: str = WARN


@dataclass(frozen=True)
class ParamFinding:
    name: str
    value: float | None
    level: str
    reason: str
    suggested: float | None = None
    changed: bool = False

    @property
    def blocking(self) -> bool:
        return self.level == BLOCK

    def __str__(self) -> str:
        shown = "missing" if self.value is None else f"{self.value:g}"
        change = f" (CoralGuide would set {self.suggested:g})" if self.suggested is not None and self.level != OK else ""
        done = " - changed" if self.changed else ""
        return f"{self.name} = {shown}: {self.reason}{change}{done}"


def _gcs_sysid_rule(gcs_system_id: int) -> ParamRule:
    def judge(value: float) -> tuple[str, str]:
        if int(value) == gcs_system_id:
            return OK, f"our GCS system id {gcs_system_id}: heartbeats and pilot input count"
        return BLOCK, (f"the vehicle listens to GCS {int(value)}, we are {gcs_system_id}: its GCS and pilot-input failsafes "
                       f"would ignore us; set it to {gcs_system_id} or run with --gcs-sysid {int(value)}")
    return ParamRule(("MAV_GCS_SYSID", "SYSID_MYGCS"), judge, suggest=float(gcs_system_id))


def _speed_rule(names: tuple[str, ...], need_m_s: float, unit_per_m_s: float, what: str) -> ParamRule:
    def judge(value: float) -> tuple[str, str]:
        speed = value / unit_per_m_s
        if speed + 1e-6 >= need_m_s:
            return OK, f"{what} {speed:.2f} m/s covers the plan's {need_m_s:.2f} m/s"
        return BLOCK, f"{what} {speed:.2f} m/s is below the plan's {need_m_s:.2f} m/s: the vehicle could not keep up"
    return ParamRule(names, judge, suggest=round(need_m_s * 1.5 * unit_per_m_s, 2))


def _choice(ok_values: dict[int, str], warn_values: dict[int, str]) -> Callable[[float], tuple[str, str]]:
    def judge(value: float) -> tuple[str, str]:
        v = int(value)
        if v in ok_values:
            return OK, ok_values[v]
        return WARN, warn_values.get(v, f"value {v} is not one this mission expects")
    return judge


def ardusub_rules(*, gcs_system_id: int, pilot_input_period_s: float, plan_speed_m_s: float) -> list[ParamRule]:
    """What an ArduSub ROV must have for a CoralGuide mission."""
    def pilot_timeout(value: float) -> tuple[str, str]:
        if value > 2.0 * pilot_input_period_s:
            return OK, f"{value:g} s > twice our {pilot_input_period_s:g} s pilot-input period"
        return BLOCK, f"{value:g} s is too short for our {pilot_input_period_s:g} s pilot-input period: the ROV would disarm"

    def frame(value: float) -> tuple[str, str]:
        if int(value) in (1, 2):
            return OK, "BlueROV2 vectored frame" + (" (Heavy, 6DOF)" if int(value) == 2 else "")
        return WARN, f"FRAME_CONFIG {int(value)} is not a BlueROV2 frame (1 vectored, 2 vectored 6DOF)"

    return [
        _gcs_sysid_rule(gcs_system_id),
        ParamRule(("FS_GCS_ENABLE",), _choice({2: "GCS loss disarms", 3: "GCS loss holds depth", 4: "GCS loss surfaces"},
                                              {0: "GCS failsafe off: a lost ground station leaves the ROV running its last target",
                                               1: "GCS failsafe only warns"}), suggest=3.0),
        ParamRule(("FS_PILOT_INPUT",), _choice({1: "pilot-input loss warns", 2: "pilot-input loss disarms"},
                                               {0: "pilot-input failsafe off"})),
        ParamRule(("FS_PILOT_TIMEOUT",), pilot_timeout, missing_level=OK),
        ParamRule(("FS_LEAK_ENABLE",), _choice({1: "a leak warns", 2: "a leak surfaces the ROV"}, {0: "leak detection ignored"}), suggest=2.0),
        ParamRule(("BATT_FS_LOW_ACT",), _choice({1: "low battery warns", 2: "low battery disarms", 3: "low battery surfaces"},
                                                {0: "low battery does nothing"}), suggest=3.0),
        ParamRule(("FS_EKF_ACTION",), _choice({1: "a bad EKF warns", 2: "a bad EKF disarms"}, {0: "EKF failsafe off"}), suggest=1.0),
        ParamRule(("FRAME_CONFIG",), frame),
        _speed_rule(("WPNAV_SPEED",), plan_speed_m_s, 100.0, "WPNAV_SPEED"),
    ]


def ardurover_rules(*, gcs_system_id: int, plan_speed_m_s: float) -> list[ParamRule]:
    """What an ArduRover boat must have for a CoralGuide mission."""
    def frame_class(value: float) -> tuple[str, str]:
        return (OK, "boat") if int(value) == 2 else (BLOCK, f"FRAME_CLASS {int(value)} is not a boat: set 2 and reboot")

    return [
        _gcs_sysid_rule(gcs_system_id),
        ParamRule(("FRAME_CLASS",), frame_class),
        ParamRule(("FS_GCS_ENABLE",), _choice({1: "GCS loss runs FS_ACTION", 2: "GCS loss runs FS_ACTION (continues in AUTO)"},
                                              {0: "GCS failsafe off (ArduRover's default): a lost ground station leaves the boat on its last target"}),
                  suggest=1.0),
        ParamRule(("FS_ACTION",), _choice({2: "failsafe action Hold", 1: "failsafe action RTL", 4: "failsafe action SmartRTL or Hold",
                                           3: "failsafe action SmartRTL or RTL"}, {0: "failsafe action Nothing"}), suggest=2.0),
        ParamRule(("FS_EKF_ACTION",), _choice({1: "a bad EKF holds", 2: "a bad EKF is reported"}, {0: "EKF failsafe off"})),
        ParamRule(("BATT_FS_LOW_ACT",), _choice({1: "low battery RTL", 2: "low battery Hold", 3: "low battery SmartRTL or RTL",
                                                 4: "low battery SmartRTL or Hold"}, {0: "low battery does nothing"}), suggest=2.0),
        _speed_rule(("WP_SPEED",), plan_speed_m_s, 1.0, "WP_SPEED"),
        _speed_rule(("CRUISE_SPEED",), plan_speed_m_s, 1.0, "CRUISE_SPEED"),
    ]


def check_params(params: ParamClient, rules: list[ParamRule], *, apply: bool = False) -> list[ParamFinding]:
    """Read every rule's parameter and judge it; with ``apply``, set the suggested values of
    those that are not OK (and say so)."""
    findings = []
    values = params.read_many([name for rule in rules for name in rule.names])
    for rule in rules:
        value = next((values[name] for name in rule.names if values.get(name) is not None), None)
        if value is None:
            findings.append(ParamFinding(rule.names[0], None, rule.missing_level, f"not on this firmware (tried {', '.join(rule.names)})"))
            continue
        level, why = rule.judge(value.value)
        changed = False
        if apply and level != OK and rule.suggest is not None:
            changed = params.set(value.name, rule.suggest)
            if changed:
                level, why = rule.judge(rule.suggest)
        findings.append(ParamFinding(value.name, value.value, level, why, rule.suggest, changed))
    return findings
