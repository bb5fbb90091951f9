"""Fixtures of the differential tests: each simulator is started once per session and plays
every step at once (``diff_targets.play_target``); the tests then judge the answers step by
step. ``--diff-report`` prints the table of steps, both answers and the verdicts at the end."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import asdict
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from diff_compare import Verdict, load_differences  # noqa: E402
from diff_report import differences_table, report  # noqa: E402
from diff_scenarios import REAL_TARGETS, SCENARIO_DIR, load_all  # noqa: E402
from diff_targets import TargetRun, play_targets, sitl_dir  # noqa: E402


DUMP_ENV = "CORALGUIDE_DIFF_DUMP"  # a path: every answer of every target written there as JSON


class Runs:
    """Each target's answers, played on first use and kept for the session."""

    def __init__(self) -> None:
        self.scenarios = load_all()
        self.differences = load_differences()
        self._runs: dict[str, TargetRun] = {}
        self._failed: dict[str, str] = {}
        self.verdicts: list[Verdict] = []

    def get(self, target: str, tmp: Path) -> TargetRun:
        """The answers of ``target``; the first call plays every target at once."""
        if target != "builtin" and sitl_dir() is None:
            pytest.skip("needs real ArduPilot SITL: set ARDUPILOT_SITL_DIR (CI does, to ../shared/ardupilot-sitl)")
        if not self._runs and not self._failed:
            targets = ["builtin", *(t for t in REAL_TARGETS if any(t in s.targets for s in self.scenarios))]
            for name, result in play_targets(targets, SCENARIO_DIR, workdir=tmp).items():
                if isinstance(result, Exception):
                    self._failed[name] = f"{type(result).__name__}: {result}"
                else:
                    self._runs[name] = result
            dump = os.environ.get(DUMP_ENV)
            if dump:
                Path(dump).write_text(json.dumps({name: {i: asdict(a) for i, a in run.answers.items()}
                                                  for name, run in self._runs.items()}, indent=1, default=str))
        if target in self._failed:
            pytest.fail(f"{target} could not be played: {self._failed[target]}")
        return self._runs[target]

    @property
    def played(self) -> dict[str, TargetRun]:
        return dict(self._runs)


_RUNS: list[Runs] = []


@pytest.fixture(scope="session")
def diff_runs() -> Runs:
    runs = Runs()
    _RUNS.append(runs)
    return runs


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:  # type: ignore[no-untyped-def]
    if not _RUNS or not config.getoption("--diff-report", default=False):
        return
    runs = _RUNS[0]
    terminalreporter.write_line("")
    terminalreporter.write_line(report(runs.verdicts, runs.played))
    terminalreporter.write_line(differences_table(runs.differences))
