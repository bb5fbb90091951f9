"""The flow a new user follows, judged by the simulator's truth: start the vehicles in a current
(`coralguide sitl`), then `coralguide run` with its defaults a few seconds later.

A ROV drifting while it boots cannot be registered "at its plan start": the run must stop in
preflight, naming the fixes, with nothing armed. Registered by its origin instead (which the
simulator makes exact), the pair flies with no contact, within 0.2 m cross-track, and both are
still within 0.5 m of their goals 20 s after "done", in the current.
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from coralguide.planfile import save_plan
from coralguide.planner import PlannerOptions, plan as make_plan
from coralguide.scenario import load_scenario
from logs.analysis import analyze
from logs.rundata import load_mcap
from tests.support.cli_processes import coralguide, start_sitl

pytestmark = [pytest.mark.timeout(240), pytest.mark.flight, pytest.mark.wall_clock]
# The current sets the pair drifting north and a little west while they boot: at 0.1/0.05 (north-east)
# the boat's drift line passed 1.1 m from the monopile's axis and met it after 7.8 m, which the
# seconds the run takes to start (x10, the simulator's speed-up) reached under load.
SCENARIO, FIRST, CURRENT = "bop_turbine", "auv", "0.1,-0.05,0"


def _start_vehicles() -> tuple[subprocess.Popen, dict[str, str]]:
    sim, urls = start_sitl(SCENARIO, "--speedup", "10", "--current", CURRENT, "--dvl", "off", "--duration", "900")
    assert len(urls) == 2, "coralguide sitl did not print both endpoints"
    return sim, urls


def _fly(plan_path: Path, log: Path, *extra: str) -> tuple[int, str]:
    sim, urls = _start_vehicles()
    try:
        time.sleep(3.0)  # the user types the next command while the vehicles boot and drift
        run = coralguide("run", str(plan_path), "--asv", urls["asv"], "--auv", urls["auv"], "--yes", "--log", str(log), *extra)
        out, _ = run.communicate(timeout=200)
        return run.returncode, out
    finally:
        sim.terminate()
        sim.communicate(timeout=20)


@pytest.fixture(scope="module")
def plan_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    save_plan(make_plan(load_scenario(SCENARIO), PlannerOptions(first_vehicle=FIRST)).plan, path)
    return path


def test_a_drifting_rov_is_not_registered_at_its_start_and_nothing_arms(plan_path, tmp_path):
    code, out = _fly(plan_path, tmp_path / "run.mcap")
    assert code == 1, out
    assert "[FAIL] registration" in out and "still moves over ground" in out, out
    assert "--auv-registration origin" in out, "the failure names the fixes"
    run = load_mcap(tmp_path / "run.mcap")
    assert not any(e.get("kind") == "state" and str(e.get("text", "")).startswith("arming") for e in run.events), "nothing armed"


def test_registered_by_its_origin_the_pair_flies_and_holds_its_goals_in_the_current(plan_path, tmp_path):
    log = tmp_path / "run.mcap"
    code, out = _fly(plan_path, log, "--auv-registration", "origin", "--hold-s", "25")
    summary = analyze(load_mcap(log)).summary
    truth = summary["sources"]["truth"]
    assert code == 0, out
    assert "released: boat: LOITER" in out and "ROV: POSHOLD" in out, "the release says what each vehicle's failsafes do next"
    assert summary["contacts"]["in_flight"] == [], summary["contacts"]
    for v in ("asv", "auv"):
        assert truth["deviation"][v]["cross_mean_mm"] <= 200.0, (v, truth["deviation"][v])
        held = truth["holding"][v]
        assert held is not None and held["hold_s"] >= 20.0, held
        assert held["at_mm"]["20"] <= 500.0, (v, held)
    assert truth["tether"]["ratio_max"] <= 1.0
