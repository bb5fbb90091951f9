"""Differential scenarios as data: TOML files of steps, loaded and checked.

A scenario file (``scenarios/*.toml``) names its vehicle (``auv``: ArduSub, ``asv``:
ArduRover), the real-SITL targets it runs on besides the built-in simulator (``sitl``:
the binaries' own physics; ``sitl-json``: this project's world through the JSON bridge),
its place in the vehicle's sequence (``order``: the steps of one vehicle run one after
another on one session) and its ``[[steps]]``. A step has an ``id`` (unique across all
files), a ``do`` (one of ``STEP_KINDS``, played by ``diff_steps``), the kind's own fields,
``window_s`` (simulated seconds it watches after acting), ``texts`` (regular expressions
of the STATUSTEXTs it records), and ``compare``: the answers judged, each exact unless
``tol`` gives a tolerance (``moved_ned``: metres per axis; ``rates_hz``: a ratio;
``time_s``: seconds). ``setup = true`` steps only bring the vehicle to a state and are not
judged. Errors name the file, the step and the field.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

SCENARIO_DIR = Path(__file__).parent / "scenarios"
VEHICLES = ("auv", "asv")
REAL_TARGETS = ("sitl", "sitl-json")
TARGETS = ("builtin", *REAL_TARGETS)

# kind -> (fields it needs, fields it may have, answers compared by default)
STEP_KINDS: dict[str, tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]] = {
    "connect": ((), (), ("value", "mode", "armed")),
    "sleep": (("for_s",), (), ()),
    "set_origin": ((), (), ("value", "texts")),
    "wait_position": ((), ("timeout_s",), ("time_s",)),
    "set_mode": (("mode",), (), ("ack", "mode", "armed", "texts")),
    "arm": ((), ("force",), ("ack", "armed", "texts")),
    "disarm": ((), ("force",), ("ack", "armed", "texts")),
    "command": (("command",), ("params", "int_frame", "expect_message"), ("ack", "texts")),
    "param_read": (("names",), (), ("value",)),
    "param_set": (("name", "value"), (), ("value",)),
    "target": (("message", "frame", "mask"), ("offset_ned", "velocity_ned", "accel_ned", "yaw_deg", "yaw_rate_deg_s",
                                              "repeat_hz", "alt_from"), ("moved_ned", "mode", "armed", "texts")),
    "streams": (("messages",), (), ("rates_hz",)),
    "message_interval": (("message", "interval_us"), (), ("ack", "rates_hz")),
    "data_stream": (("stream", "rate_hz", "messages"), (), ("rates_hz",)),
    "mission_upload": (("items",), ("use_int",), ("value",)),
    "mission_download": ((), ("home",), ("value",)),
    "mission_clear": ((), (), ("value",)),
    "silence": ((), ("heartbeat", "pilot"), ("mode", "armed", "texts")),
    "disconnect": (("for_s",), (), ("mode", "armed", "texts")),
    "pilot": (("input",), (), ("moved_ned", "mode", "armed")),
}
COMMON_FIELDS = ("id", "do", "title", "window_s", "texts", "compare", "tol", "setup", "targets", "why")
ANSWER_FIELDS = ("ack", "mode", "armed", "texts", "moved_ned", "rates_hz", "value", "time_s")
DEFAULT_WINDOW_S = 2.0


class ScenarioError(ValueError):
    """A scenario file that cannot be played: which file, step and field, and what to change."""


@dataclass(frozen=True)
class Step:
    """One step of a scenario (see the module docstring). ``spec`` holds the kind's own fields."""

    id: str
    do: str
    title: str
    vehicle: str
    scenario: str
    window_s: float
    texts: tuple[str, ...]
    compare: tuple[str, ...]
    tol: Mapping[str, float]
    setup: bool
    targets: tuple[str, ...]
    spec: Mapping[str, Any] = field(default_factory=dict)
    why: str = ""  # why the tolerances are what they are

    def get(self, name: str, default: Any = None) -> Any:
        return self.spec.get(name, default)

    @property
    def judged(self) -> bool:
        """True for the steps the differential test compares (not setup)."""
        return not self.setup and bool(self.compare)


@dataclass(frozen=True)
class Scenario:
    """A scenario file: its vehicle, real targets, order in the vehicle's sequence, steps."""

    name: str
    path: Path
    vehicle: str
    title: str
    order: int
    targets: tuple[str, ...]
    steps: tuple[Step, ...]


def _fail(path: Path, where: str, what: str) -> ScenarioError:
    return ScenarioError(f"{path.name}: {where}: {what}")


def _load_step(path: Path, index: int, raw: Mapping[str, Any], scenario: str, vehicle: str,
               targets: tuple[str, ...]) -> Step:
    where = f"step {index + 1} ({raw.get('id', 'no id')})"
    for need in ("id", "do"):
        if need not in raw:
            raise _fail(path, where, f"has no '{need}'; every step needs an id and a do")
    kind = str(raw["do"])
    if kind not in STEP_KINDS:
        raise _fail(path, where, f"do = {kind!r} is not a step kind; use one of {', '.join(STEP_KINDS)}")
    needs, may, default_compare = STEP_KINDS[kind]
    unknown = sorted(set(raw) - set(COMMON_FIELDS) - set(needs) - set(may))
    if unknown:
        raise _fail(path, where, f"unknown field(s) {unknown} for do = {kind!r}; it takes {sorted(needs + may)}")
    missing = [n for n in needs if n not in raw]
    if missing:
        raise _fail(path, where, f"do = {kind!r} needs {missing}")
    compare = tuple(raw.get("compare", default_compare))
    bad = [c for c in compare if c not in ANSWER_FIELDS]
    if bad:
        raise _fail(path, where, f"compare {bad} not among the answers {ANSWER_FIELDS}")
    texts = tuple(str(t) for t in raw.get("texts", ()))
    for pattern in texts:
        try:
            re.compile(pattern)
        except re.error as exc:
            raise _fail(path, where, f"texts pattern {pattern!r} is not a regular expression: {exc}") from exc
    tol = {str(k): float(v) for k, v in dict(raw.get("tol", {})).items()}
    if set(tol) - set(compare):
        raise _fail(path, where, f"tol for {sorted(set(tol) - set(compare))} which it does not compare")
    step_targets = tuple(raw.get("targets", targets))
    if set(step_targets) - set(REAL_TARGETS):
        raise _fail(path, where, f"targets {step_targets}: use {REAL_TARGETS}")
    window = float(raw.get("window_s", DEFAULT_WINDOW_S))
    if not window >= 0:
        raise _fail(path, where, f"window_s {window} must be >= 0")
    spec = {k: v for k, v in raw.items() if k not in COMMON_FIELDS}
    if kind == "mission_download" and spec.get("home", "either") != "either":
        raise _fail(path, where, f"home = {spec['home']!r}: the only choice is \"either\" (item 0 not judged)")
    if kind == "mission_download" and "home" in spec and "why" not in raw:
        raise _fail(path, where, "judges no home item without saying why (add why = \"...\")")
    title = str(raw.get("title", raw["id"]))
    if tol and "why" not in raw:
        raise _fail(path, where, "gives a tolerance without saying why (add why = \"...\")")
    return Step(str(raw["id"]), kind, title, vehicle, scenario, window, texts, compare, tol,
                bool(raw.get("setup", False)), step_targets, spec, str(raw.get("why", "")))


def load_scenario_file(path: Path) -> Scenario:
    """One scenario file, checked (``ScenarioError`` naming the file, step and field)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path.name}: not valid TOML: {exc}") from exc
    vehicle = data.get("vehicle")
    if vehicle not in VEHICLES:
        raise _fail(path, "top level", f"vehicle = {vehicle!r}; use 'auv' (ArduSub) or 'asv' (ArduRover)")
    targets = tuple(data.get("targets", ("sitl",)))
    if not targets or set(targets) - set(REAL_TARGETS):
        raise _fail(path, "top level", f"targets = {list(targets)}; use a non-empty subset of {list(REAL_TARGETS)}")
    raw_steps = data.get("steps", [])
    if not raw_steps:
        raise _fail(path, "top level", "has no [[steps]]")
    steps = tuple(_load_step(path, i, s, path.stem, vehicle, targets) for i, s in enumerate(raw_steps))
    return Scenario(path.stem, path, vehicle, str(data.get("title", path.stem)), int(data.get("order", 100)),
                    targets, steps)


def load_all(folder: Path = SCENARIO_DIR) -> list[Scenario]:
    """Every scenario file of ``folder``, by vehicle then order; step ids unique across them."""
    scenarios = sorted((load_scenario_file(p) for p in sorted(folder.glob("*.toml"))),
                       key=lambda s: (s.vehicle, s.order, s.name))
    seen: dict[str, str] = {}
    for scenario in scenarios:
        for step in scenario.steps:
            if step.id in seen:
                raise ScenarioError(f"{scenario.path.name}: step id {step.id!r} is also in {seen[step.id]}; ids must be unique")
            seen[step.id] = scenario.path.name
    return scenarios


def sequence(scenarios: list[Scenario], vehicle: str, target: str) -> list[Step]:
    """The steps ``vehicle`` plays on ``target``, in order (the built-in simulator plays
    every step a real target plays; a real target the steps listing it)."""
    out: list[Step] = []
    for scenario in scenarios:
        if scenario.vehicle != vehicle:
            continue
        for step in scenario.steps:
            if target == "builtin" or target in step.targets:
                out.append(step)
    return out
