"""`coralguide evaluate --fly --ugps`: each run's simulator serves the Water Linked UGPS (in memory,
in virtual time) and the ROV is registered by its fixes and kept on them in flight. Two runs in a
small pond with the autopilots' ``realistic`` estimation error, flown twice: the same table, judged
by the truth (SIM_STATE-derived columns)."""

from __future__ import annotations

from pathlib import Path

import pytest

from coralguide.cli import build_parser
from mission.sweep.cli import cmd_fly
from mission.sweep.spec import SweepOptions, draw_runs
from mission.sweep.table import read_rows
from tests.support.sweep_helpers import POND, start_test_simulator

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight]


def _sweep(out: Path) -> tuple[int, list[dict]]:
    args = build_parser().parse_args(["evaluate", "--fly", "--ugps", "--runs", "2", "--scenarios", POND, "--current-max", "0.1",
                                      "--estimation-error", "realistic", "--workers", "1", "--out", str(out)])
    code = cmd_fly(args, start_test_simulator)
    return code, read_rows(out / "runs.csv")


def test_a_ugps_sweep_registers_and_keeps_the_rov_on_its_fixes_and_flies_the_same_twice(tmp_path):
    code, rows = _sweep(tmp_path / "a")
    _, again = _sweep(tmp_path / "b")
    same = lambda rs: [{k: v for k, v in r.items() if k != "log"} for r in rs]  # noqa: E731 - a failing run's log is in its own --out
    assert same(again) == same(rows), "virtual time: the same seed, the same flight, UGPS and all"
    why = "; ".join(f"run {r['run']}: {r['outcome']} {r['reason']}" for r in rows)
    assert code == 0 and [r["outcome"] for r in rows] == ["completed", "completed"], why
    for row in rows:
        assert row["ugps"] and row["replay"].endswith("--ugps --uncertainty realistic")
        assert row["ugps_fixes"] > 100 and row["ugps_corrections"] > 0 and row["ugps_restarts"] == 0, row
        # By the truth: nothing touched, the tether within its length, and the ROV where the USBL put it at the
        # plan's start (its topside's GNSS is the model's plain receiver, 0.3 m per axis: within 1 m).
        assert row["collisions"] == row["seabed_contacts"] == row["tether_snags"] == 0 and row["tether_ratio_max"] <= 1.0
        assert abs(row["auv_start_error_n_mm"]) < 1000 and abs(row["auv_start_error_e_mm"]) < 1000, row
        assert row["auv_mean_abs_n_mm"] < 1000 and row["auv_mean_abs_e_mm"] < 1000, row
    print("ugps sweep: " + "; ".join(f"run {r['run']} fixes {r['ugps_fixes']} corrections {r['ugps_corrections']} ROV true mean "
                                     f"N/E {r['auv_mean_abs_n_mm']:.0f}/{r['auv_mean_abs_e_mm']:.0f} mm" for r in rows))


class _Started(Exception):
    pass


def test_the_ugps_is_in_the_run_spec_its_replay_and_the_sweep_options(tmp_path):
    """The replay command (`coralguide demo ... --ugps`) asks for the run's simulator with its UGPS."""
    from mission.cli import cmd_demo

    options = SweepOptions(scenarios=(POND,), runs=1, ugps=True)
    spec = draw_runs(options)[0]
    assert spec.ugps and "--ugps" in spec.replay_command().split()
    assert options.to_dict()["ugps"] is True and "ugps" not in SweepOptions(scenarios=(POND,), runs=1).to_dict()
    replay = build_parser().parse_args(spec.replay_command().split()[1:] + ["--log", str(tmp_path / "run.mcap")])
    assert replay.command == "demo" and replay.sim_ugps and replay.clock == "virtual"
    asked = []

    def start_simulator(scenario, seed, config, **wiring):
        asked.append((scenario, seed, config, wiring.get("ugps")))
        raise _Started

    with pytest.raises(_Started):
        cmd_demo(replay, start_simulator)
    assert asked == [(spec.scenario, spec.seed, spec.simulator_config(), True)]
