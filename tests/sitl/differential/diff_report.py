"""The differential report: one row per judged field of every step, both answers, the verdict.

``report(verdicts, runs)`` returns the text ``pytest tests/sitl/differential --diff-report``
prints at the end of the run (and ``differences_table`` the deliberate differences with
their reasons).
"""

from __future__ import annotations

from typing import Any, Iterable

from diff_compare import Difference, Verdict

_WIDTH = 44


def _short(value: Any, width: int = _WIDTH) -> str:
    if isinstance(value, float):
        text = f"{value:g}"
    elif isinstance(value, list) and value and all(isinstance(v, float) for v in value):
        text = "[" + ", ".join(f"{v:.2f}" for v in value) + "]"
    elif isinstance(value, dict):
        text = ", ".join(f"{k} {_short(v, 12)}" for k, v in value.items())
    else:
        text = str(value)
    return text if len(text) <= width else text[: width - 1] + "~"


def report(verdicts: Iterable[Verdict], runs: dict[str, Any] | None = None) -> str:
    """The table of steps (see the module docstring), then a count per verdict."""
    verdicts = list(verdicts)
    lines = ["differential steps: built-in simulator vs real ArduPilot SITL (4.7.0-dev)"]
    for name, run in (runs or {}).items():
        clock = ", ".join(f"{v} {t:.0f} s" for v, t in sorted(run.vehicle_s.items()))
        lines.append(f"  {name}: {len(run.answers)} steps played in {run.wall_s:.0f} s wall ({clock} simulated)")
    header = f"{'step':<46} {'target':<9} {'field':<18} {'built-in':<{_WIDTH}} {'real':<{_WIDTH}} verdict"
    lines += [header, "-" * len(header)]
    counts: dict[str, int] = {}
    for v in verdicts:
        counts[v.label] = counts.get(v.label, 0) + 1
        if v.problem:
            lines.append(f"{v.step.id:<46} {v.target:<9} {'-':<18} {v.problem}")
        for f in v.fields:
            mark = "ok" if f.ok else "DIFFERS"
            if f.ok and f.rule.startswith("deliberate"):
                mark = "deliberate " + f.rule.split(":")[0].split()[1]
            lines.append(f"{v.step.id:<46} {v.target:<9} {f.name:<18} {_short(f.builtin):<{_WIDTH}} "
                         f"{_short(f.real):<{_WIDTH}} {mark}")
    lines.append("-" * len(header))
    lines.append("steps: " + ", ".join(f"{n} {label}" for label, n in sorted(counts.items())))
    return "\n".join(lines)


def differences_table(differences: list[Difference]) -> str:
    """The deliberate differences: id, title, the steps they show in, the reason."""
    lines = ["deliberate differences (tests/sitl/differential/differences.toml)"]
    for d in differences:
        steps = sorted({c.step for c in d.cases})
        lines.append(f"  {d.id}: {d.title} ({len(steps)} steps)")
        lines.append(f"      {d.reason}")
    return "\n".join(lines)
