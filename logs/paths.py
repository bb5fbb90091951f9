"""Where a run's log goes by default: ``runs/`` in the working directory."""

from __future__ import annotations

import re
from datetime import datetime, timezone
from pathlib import Path

DEFAULT_RUNS_DIR = "runs"


def default_run_path(scenario: str | None = None, *, directory: str | Path = DEFAULT_RUNS_DIR,
                     now: datetime | None = None) -> Path:  # fmt: skip
    """A new file name ``runs/YYYYMMDD-HHMMSS[-scenario].mcap`` (UTC), made unique with
    ``-2``, ``-3``... when taken; the folder is created. The caller prints it."""
    when = (now or datetime.now(timezone.utc)).astimezone(timezone.utc)
    stem = when.strftime("%Y%m%d-%H%M%S")
    if scenario:
        stem += "-" + (re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(scenario).stem).strip("_.") or "run")
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    candidate = folder / f"{stem}.mcap"
    n = 2
    while candidate.exists():
        candidate = folder / f"{stem}-{n}.mcap"
        n += 1
    return candidate
