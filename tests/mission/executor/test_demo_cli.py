"""`coralguide demo`, the README's first command: plan, fly on the built-in simulator, report."""

from __future__ import annotations

import pytest

from coralguide.cli import EXIT_OK, main

pytestmark = [pytest.mark.timeout(180), pytest.mark.flight, pytest.mark.wall_clock]


def test_demo_flies_the_open_scenario_and_reports_it(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # its plan file lands in runs/ of the working folder
    log = tmp_path / "demo.mcap"
    assert main(["demo", "open", "--speedup", "10", "--log", str(log)]) == EXIT_OK
    out = capsys.readouterr().out
    assert log.stat().st_size > 0 and f"run log: {log}" in out
    for heading in ("Deviation from the plan [mm]", "Arrival skew ASV - AUV", "ASV from its goal", "Tether and clearance"):
        assert heading in out, heading
    assert "collisions 0, tether snags 0" in out
