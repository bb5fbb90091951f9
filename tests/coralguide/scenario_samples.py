"""Scenario tables for tests: TOML writing, and a world whose boat goal is walled in."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as a TOML value")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def to_toml(data: dict[str, Any]) -> str:
    """Just enough TOML writing for scenario files (scalars, arrays, tables, arrays of tables)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict) and not _is_table_array(v)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def write_scenario(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(to_toml(data), encoding="utf-8")
    return path


def ringed_goal_table() -> dict[str, Any]:
    """A 16 x 16 m world whose ASV goal is enclosed by four surface-piercing walls 3 m deep.

    Every start and goal is valid on its own and the AUV and the tether reach the goal
    under the walls; the boat cannot get in. A coarse lattice keeps the search small.
    """
    walls = [
        ([6.5, 2.2, -1.0], [6.8, 7.8, 3.0]),
        ([3.2, 2.2, -1.0], [3.5, 7.8, 3.0]),
        ([3.2, 2.2, -1.0], [6.8, 2.5, 3.0]),
        ([3.2, 7.5, -1.0], [6.8, 7.8, 3.0]),
    ]
    return {
        "name": "ring",
        "resolution_m": 1.0,
        "bounds": {"north_m": [-6.0, 10.0], "east_m": [-6.0, 10.0]},
        "seabed": {"depth_m": 10.0},
        "tether": {"length_m": 9.0},
        "obstacles": [{"type": "box", "min": lo, "max": hi} for lo, hi in walls],
        "asv": {"start_ned": [-4.0, -3.0, 0.0], "goal_ned": [5.0, 5.0, 0.0]},
        "auv": {"start_ned": [-3.0, -4.0, 4.0], "goal_ned": [5.5, 5.0, 6.0]},
    }
