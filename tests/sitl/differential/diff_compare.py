"""Judging one step: the built-in simulator's answer against real SITL's, field by field.

Each field a step compares is judged by its rule: exact (ACK codes, modes, arming, texts,
values) unless the step gives a tolerance (``moved_ned``: metres per axis; ``rates_hz``: a
fraction of the larger rate, plus 0.3 Hz for counting over a short window, and a message
that streams on one side must stream on the other; ``time_s``: seconds). Where the built-in
simulator differs on purpose, ``differences.toml`` (one table: an id, the reason, and per
step the exact answer of each side) says what each side must answer instead, and the
verdict checks exactly that: a listed difference that is gone fails too, so the table never
goes stale. A dict answer (parameter values, rates) can be listed key by key
(``"value.ARMING_CHECK"``); the keys not listed are compared as usual.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from diff_scenarios import ANSWER_FIELDS, REAL_TARGETS, ScenarioError, Step
from diff_steps import Answer

DIFFERENCES_PATH = Path(__file__).parent / "differences.toml"
ABSENT = "absent"
RATE_SLACK_HZ = 0.3
FLOAT_EXACT = 1e-3
DEFAULT_TOL = {"moved_ned": 0.25, "rates_hz": 0.2, "time_s": 0.0}  # m per axis, fraction, s


@dataclass(frozen=True)
class Case:
    """One step's part of a deliberate difference: per field (or ``field.key``) the pair
    (built-in answer, real answer); ``targets`` the real targets it applies to."""

    step: str
    answers: dict[str, tuple[Any, Any]]
    targets: tuple[str, ...]


@dataclass(frozen=True)
class Difference:
    """A deliberate difference: id, title, the reason, the steps it shows in."""

    id: str
    title: str
    reason: str
    firmware: str
    cases: tuple[Case, ...]


@dataclass
class FieldVerdict:
    """One field of one step: both answers, the rule applied, and whether it held."""

    name: str
    builtin: Any
    real: Any
    rule: str
    ok: bool


@dataclass
class Verdict:
    """One step on one real target."""

    step: Step
    target: str
    builtin: Answer | None
    real: Answer | None
    fields: list[FieldVerdict] = field(default_factory=list)
    differences: list[str] = field(default_factory=list)  # ids applied
    problem: str | None = None  # a side that did not answer

    @property
    def ok(self) -> bool:
        return self.problem is None and all(f.ok for f in self.fields)

    @property
    def label(self) -> str:
        if not self.ok:
            return "DIFFERS"
        return "deliberate" if self.differences else "same"

    def explain(self) -> str:
        """What failed, for an assertion message."""
        lines = [f"{self.step.id} on {self.target} ({self.step.title}): {self.label}"]
        if self.problem:
            lines.append(f"  {self.problem}")
        for f in self.fields:
            mark = "ok " if f.ok else "BAD"
            lines.append(f"  {mark} {f.name}: built-in {f.builtin!r} vs {self.target} {f.real!r} [{f.rule}]")
        for side, answer in (("built-in", self.builtin), (self.target, self.real)):
            if answer is not None:
                lines.append(f"  {side} texts: {answer.all_texts[:10]}")
        return "\n".join(lines)


# ---------------------------------------------------------------------- the table


def load_differences(path: Path = DIFFERENCES_PATH) -> list[Difference]:
    """The deliberate-difference table (``ScenarioError`` naming the entry and field)."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    out = []
    for i, raw in enumerate(data.get("difference", [])):
        where = f"{path.name}: difference {i + 1} ({raw.get('id', 'no id')})"
        for need in ("id", "title", "reason", "steps"):
            if need not in raw:
                raise ScenarioError(f"{where}: has no '{need}'")
        cases = []
        for j, case in enumerate(raw["steps"]):
            if "step" not in case:
                raise ScenarioError(f"{where}: steps[{j}] has no 'step'")
            targets = tuple(case.get("targets", REAL_TARGETS))
            answers = {}
            for key, pair in case.items():
                if key in ("step", "targets"):
                    continue
                if key.split(".")[0] not in ANSWER_FIELDS or not isinstance(pair, list) or len(pair) != 2:
                    raise ScenarioError(f"{where}: steps[{j}] {key} = {pair!r}: give a field of {ANSWER_FIELDS} "
                                        f"(or field.key) and [built-in answer, real answer]")
                answers[key] = (_absent(pair[0]), _absent(pair[1]))
            if not answers:
                raise ScenarioError(f"{where}: steps[{j}] ({case['step']}) lists no answers")
            cases.append(Case(str(case["step"]), answers, targets))
        out.append(Difference(str(raw["id"]), str(raw["title"]), str(raw["reason"]), str(raw.get("firmware", "")),
                              tuple(cases)))
    ids = [d.id for d in out]
    if len(ids) != len(set(ids)):
        raise ScenarioError(f"{path.name}: difference ids must be unique: {ids}")
    return out


def _absent(value: Any) -> Any:
    """TOML has no null: "absent" in the table stands for an answer that never came (None)."""
    if value == ABSENT:
        return None
    if isinstance(value, list):
        return [_absent(v) for v in value]
    return value


def cases_for(differences: list[Difference], step_id: str, target: str) -> list[tuple[str, Case]]:
    return [(d.id, c) for d in differences for c in d.cases if c.step == step_id and target in c.targets]


# ---------------------------------------------------------------------- rules


def _same(a: Any, b: Any) -> bool:
    """Exact equality, floats within FLOAT_EXACT (parameter values come as float32)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b or a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=FLOAT_EXACT, abs_tol=FLOAT_EXACT)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _rate_ok(a: float | None, b: float | None, tol: float) -> bool:
    a, b = a or 0.0, b or 0.0
    if (a > 0) != (b > 0):
        return False
    return abs(a - b) <= tol * max(a, b) + RATE_SLACK_HZ


def _judge(name: str, a: Any, b: Any, tol: float | None) -> tuple[bool, str]:
    """(ok, rule) for one field or key: ``a`` built-in, ``b`` real (or the listed answers).

    A listed answer may be a range, ``{between = [low, high]}``, for what varies from run to
    run on one side (real SITL's boot timing)."""
    base = name.split(".")[0]
    if isinstance(b, dict) and set(b) == {"between"}:
        low, high = b["between"]
        return a is not None and low <= a <= high, f"in [{low:g}, {high:g}]"
    if a is None or b is None:
        return (a is None and b is None), "both absent"
    if base == "moved_ned" and tol is not None:
        ok = len(a) == len(b) and all(abs(x - y) <= tol for x, y in zip(a, b))
        return ok, f"within {tol:g} m per axis"
    if base == "rates_hz":
        t = 0.2 if tol is None else tol
        if isinstance(a, dict):
            keys = sorted(set(a) | set(b))
            return all(_rate_ok(a.get(k), b.get(k), t) for k in keys), f"rates within {t:.0%} + {RATE_SLACK_HZ} Hz"
        return _rate_ok(a, b, t), f"rate within {t:.0%} + {RATE_SLACK_HZ} Hz"
    if base == "time_s" and tol is not None:
        return abs(a - b) <= tol, f"within {tol:g} s"
    return _same(a, b), "exact"


def _get(answer: Answer, name: str) -> Any:
    base, _, key = name.partition(".")
    value = getattr(answer, base)
    if key:
        return None if not isinstance(value, dict) else value.get(key)
    return value


def judge(step: Step, target: str, builtin: Answer | None, real: Answer | None,
          differences: list[Difference]) -> Verdict:
    """The verdict of ``step`` on ``target`` (see the module docstring)."""
    verdict = Verdict(step, target, builtin, real)
    for side, answer in (("built-in simulator", builtin), (target, real)):
        if answer is None:
            verdict.problem = f"the {side} has no answer for this step (its sequence stopped before it)"
            return verdict
        if answer.error:
            verdict.problem = f"the {side} could not play it: {answer.error}"
            return verdict
    assert builtin is not None and real is not None
    listed: dict[str, tuple[str, Any, Any]] = {}
    for diff_id, case in cases_for(differences, step.id, target):
        for name, (a, b) in case.answers.items():
            listed[name] = (diff_id, a, b)
            if diff_id not in verdict.differences:
                verdict.differences.append(diff_id)
    for name in step.compare:
        tol = step.tol.get(name, DEFAULT_TOL.get(name))
        a, b = _get(builtin, name), _get(real, name)
        keyed = {k: v for k, v in listed.items() if k.startswith(name + ".")}
        if name in listed:
            diff_id, want_a, want_b = listed[name]
            ok_a, rule = _judge(name, a, want_a, tol)
            ok_b, _ = _judge(name, b, want_b, tol)
            verdict.fields.append(FieldVerdict(name, a, b, f"deliberate {diff_id}: built-in {want_a!r}, "
                                               f"real {want_b!r} ({rule})", ok_a and ok_b))
            continue
        if keyed and isinstance(a, dict) and isinstance(b, dict):
            a, b = dict(a), dict(b)
            for full, (diff_id, want_a, want_b) in keyed.items():
                key = full.split(".", 1)[1]
                got_a, got_b = a.pop(key, None), b.pop(key, None)
                ok_a, rule = _judge(full, got_a, want_a, tol)
                ok_b, _ = _judge(full, got_b, want_b, tol)
                verdict.fields.append(FieldVerdict(full, got_a, got_b, f"deliberate {diff_id}: built-in {want_a!r}, "
                                                   f"real {want_b!r} ({rule})", ok_a and ok_b))
        ok, rule = _judge(name, a, b, tol)
        verdict.fields.append(FieldVerdict(name, a, b, rule, ok))
    unused = [k for k in listed if k.split(".")[0] not in step.compare]
    if unused:
        verdict.problem = f"differences.toml lists {unused} for this step, which does not compare them"
    return verdict
