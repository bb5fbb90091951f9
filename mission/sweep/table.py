"""The sweep's table: one CSV row per run, written as each run finishes, read back typed.

CSV (the standard library's) rather than Parquet: pyarrow is not a dependency and a
sweep's table is small (a row per run). Every row is flushed at once, so a sweep that is
interrupted or killed leaves every finished run on disk; ``read_rows`` reads it back with
each column's type, and a resumed sweep appends to it.

Units are in the column names: ``_mm`` millimetres, ``_m`` metres, ``_s`` seconds,
``_m_s`` metres per second; the current is NED (north, east, down). Deviation columns are
by the simulator's ground truth, per vehicle and axis: ``asv_mean_abs_n_mm`` is the boat's
mean absolute north deviation from the plan over the flight; ``asv_believed_mean_abs_n_mm`` the
same as the boat believed it (its autopilot's estimate); ``auv_start_error_n_mm`` the ROV's
estimate less its truth when the plan started (the registration it flew with). ``fault``: the
fault the run met (``mission.sweep.world``) and ``fault_at_plan_s`` when. ``safe``: nothing
touched anything from arming on and the tether stayed within its length; ``passed``: safe, and
completed, or held after its fault (the safe thing to do). ``collisions``,
``seabed_contacts`` and ``tether_snags`` are the simulator's counts over the whole run;
``contacts_before_arming`` how many of them happened before either vehicle first armed
(a vehicle drifting in the current while it boots: the simulator's count; a simulator that
gives none, the STATUSTEXTs the log holds from before the executor began arming, ``logs.contacts``). ``pilot_input_lost``: the ROV
said "Lost manual control" (ArduSub's pilot-input failsafe: the ground station sent no
MANUAL_CONTROL for 3 vehicle seconds: 3/K wall seconds at speed-up K). ``ugps``: the run flew with the
Water Linked UGPS (``--ugps``: registered by its fixes, the map kept on them); ``ugps_fixes`` the fixes
its feed delivered, ``ugps_corrections`` the map's corrections and ``ugps_restarts`` its restarts in
flight (empty without the UGPS, or when no registration by it came).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Iterable

from coralguide.vehicles import VEHICLES

_INT, _FLOAT, _STR, _BOOL = int, float, str, bool
_DEVIATION = [(f"{v}_{kind}_abs_{a}_mm", _FLOAT) for v in VEHICLES for kind in ("mean", "max") for a in ("n", "e", "d")]
_BELIEVED = [(f"{v}_believed_{kind}_abs_{a}_mm", _FLOAT) for v in VEHICLES for kind in ("mean", "max") for a in ("n", "e", "d")]
_START_ERROR = [(f"{v}_start_error_{a}_mm", _FLOAT) for v in VEHICLES for a in ("n", "e", "d")]
COLUMN_TYPES: dict[str, type] = dict([
    ("run", _INT), ("seed", _INT), ("scenario", _STR), ("first", _STR),
    ("current_n_m_s", _FLOAT), ("current_e_m_s", _FLOAT), ("current_d_m_s", _FLOAT), ("current_speed_m_s", _FLOAT),
    ("current_variation", _STR), ("speedup", _FLOAT), ("clock", _STR),
    ("estimation_error", _STR), ("sea_state", _FLOAT), ("link", _STR), ("fault", _STR), ("fault_at_plan_s", _FLOAT), ("ugps", _BOOL),
    ("budget", _STR), ("budget_held", _BOOL),
    ("outcome", _STR), ("passed", _BOOL), ("safe", _BOOL), ("reason", _STR),
    ("collisions", _INT), ("seabed_contacts", _INT), ("tether_snags", _INT), ("contacts_before_arming", _INT),
    ("tether_ratio_max", _FLOAT), ("tether_slack_min_m", _FLOAT), ("tether_obstacle_min_m", _FLOAT),
    *_DEVIATION, ("asv_max_3d_mm", _FLOAT), ("auv_max_3d_mm", _FLOAT), *_BELIEVED, *_START_ERROR,
    ("skew_max_abs_s", _FLOAT), ("skew_mean_abs_s", _FLOAT), ("arrivals_with_both", _INT), ("arrivals_both_moving", _INT),
    ("waypoints", _INT),
    ("ugps_fixes", _INT), ("ugps_corrections", _INT), ("ugps_restarts", _INT),
    ("replans", _INT), ("failsafes", _STR), ("plan_duration_s", _FLOAT), ("flown_s", _FLOAT), ("sim_s", _FLOAT),
    ("wall_s", _FLOAT), ("log_dropped", _INT), ("pilot_input_lost", _BOOL), ("log", _STR), ("replay", _STR),
])
COLUMNS = tuple(COLUMN_TYPES)


class TableError(ValueError):
    """A table that is not this sweep's (names the file and what to do)."""


class RunTable:
    """Append-only CSV of the sweep's rows at ``path`` (the header is written once)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fresh = not self.path.exists() or self.path.stat().st_size == 0
        if not fresh:
            with self.path.open(newline="") as f:
                header = next(csv.reader(f), [])
            if tuple(header) != COLUMNS:
                raise TableError(f"{self.path}: its columns are not this version's; give another --out")
        self._file = self.path.open("a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=COLUMNS, extrasaction="ignore")
        if fresh:
            self._writer.writeheader()
            self._file.flush()

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow({k: _cell(row.get(k)) for k in COLUMNS})
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "RunTable":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """The table's rows with typed values (None for an empty cell), in file order."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return [{k: _parse(k, v) for k, v in raw.items() if k in COLUMN_TYPES} for raw in csv.DictReader(f)]


def write_rows(path: str | Path, rows: Iterable[dict[str, Any]]) -> None:
    """A fresh table with ``rows`` (replacing any file at ``path``)."""
    Path(path).unlink(missing_ok=True)
    with RunTable(path) as table:
        for row in rows:
            table.append(row)


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, str):
        return value.replace("\r", " ").replace("\n", " | ")
    return value


def _parse(column: str, text: str | None) -> Any:
    if text is None or text == "":
        return "" if COLUMN_TYPES[column] is _STR else None
    kind = COLUMN_TYPES[column]
    if kind is _BOOL:
        return text == "True"
    if kind is _INT:
        return int(float(text))
    return kind(text)
