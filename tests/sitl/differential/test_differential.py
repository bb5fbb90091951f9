"""The built-in simulator against real ArduSub and ArduRover SITL, step by step.

Every judged step of ``scenarios/*.toml`` is one test per real target it runs on: the
built-in simulator's answer and the firmware's must agree (exactly where the firmware is
deterministic, within the step's tolerance where physics differs), or differ exactly as
``differences.toml`` says and why. Each simulator plays all its steps once per session
(``conftest.Runs``); needs ARDUPILOT_SITL_DIR, skipped otherwise, saying so.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from diff_compare import judge, load_differences
from diff_scenarios import load_all

pytestmark = [pytest.mark.timeout(900), pytest.mark.flight, pytest.mark.real_sitl, pytest.mark.wall_clock]

SCENARIOS = load_all()
DIFFERENCES = load_differences()
CASES = [pytest.param(step, target, id=f"{step.id}@{target}")
         for scenario in SCENARIOS for step in scenario.steps if step.judged for target in step.targets]


@pytest.mark.parametrize("step, target", CASES)
def test_step(step, target, diff_runs, tmp_path_factory: pytest.TempPathFactory) -> None:  # type: ignore[no-untyped-def]
    tmp = Path(tmp_path_factory.getbasetemp())
    real = diff_runs.get(target, tmp)  # skips without the binaries, before anything is played
    builtin = diff_runs.get("builtin", tmp)
    verdict = judge(step, target, builtin.answers.get(step.id), real.answers.get(step.id), DIFFERENCES)
    diff_runs.verdicts.append(verdict)
    assert verdict.ok, verdict.explain()
