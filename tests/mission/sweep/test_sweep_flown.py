"""`coralguide evaluate --fly`, flown in virtual time: 20 runs on a process pool and the same 20 on a
Dask LocalCluster (the same table), and Ctrl-C (twice: the runs in flight dropped, what finished kept, nothing left running)
followed by --resume. Short missions (a small open pond), low currents;
judged by the table and the summary, which must be the table's own figures."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coralguide.cli import build_parser
from mission.sweep.cli import cmd_fly
from mission.sweep.flight import base_row
from mission.sweep.spec import SweepOptions, draw_runs
from mission.sweep.summary import summarise
from mission.sweep.table import read_rows
from tests.support.sweep_helpers import POND, start_test_simulator

pytestmark = [pytest.mark.timeout(420), pytest.mark.flight]
CURRENT_MAX = "0.1"
DRAWN = ("run", "seed", "scenario", "first", "current_n_m_s", "current_e_m_s", "current_d_m_s", "replay")


def _args(out: Path, runs: int, *extra: str) -> list[str]:
    return ["evaluate", "--fly", "--runs", str(runs), "--scenarios", POND, "--current-max", CURRENT_MAX,
            "--out", str(out), *extra]


def _check(out: Path, runs: int, code: int) -> list[dict]:
    rows = read_rows(out / "runs.csv")
    assert sorted(r["run"] for r in rows) == list(range(runs)), "every run once"
    specs = {s.index: base_row(s) for s in draw_runs(SweepOptions(scenarios=(POND,), runs=runs, current_max_m_s=float(CURRENT_MAX)))}
    for row in rows:
        assert {k: row[k] for k in DRAWN} == {k: specs[row["run"]][k] for k in DRAWN}, "the run its seed draws"
    summary = json.loads((out / "summary.json").read_text())
    this = summary.pop("this_session")
    assert summary == json.loads(json.dumps(summarise(rows))), "the summary is the table's"
    assert this["runs"] == runs and this["missions_per_minute"] > 0
    failing = [r for r in rows if not r["passed"]]
    for row in rows:
        if row["passed"]:
            assert not row["log"]
        else:
            assert Path(row["log"]).exists(), f"run {row['run']} failed and keeps its log"
    assert sorted(p.name for p in (out / "logs").glob("*.mcap")) == sorted(Path(r["log"]).name for r in failing)
    why = "; ".join(f"run {r['run']}: {r['outcome']} {r['reason']}" for r in failing)
    # The table's machinery is judged here; how well a plan is flown is test_e2e's. In this small
    # pond (5 m tether, the boat turning at its 0.8 m radius) the boat strays up to 1-2 m: the
    # true tether chord can reach its length by a centimetre in one run of twenty or so.
    assert summary["collisions"]["total"] == 0 and summary["tether"]["snags"] == 0, why
    assert summary["tether"]["violations"] <= 2, why
    assert summary["completed"] >= 0.7 * summary["flown"], why
    for row in rows:
        if row["outcome"] == "completed":
            # the run's arrivals were analysed (how well they match is test_e2e's)
            assert row["sim_s"] > row["plan_duration_s"] and 0 <= row["arrivals_with_both"] <= row["arrivals_both_moving"]
            assert all(row[f"{v}_max_abs_{a}_mm"] is not None for v in ("asv", "auv") for a in "ne")
    assert code == (0 if not failing else 1)
    return rows


def test_twenty_runs_on_a_process_pool_then_on_a_dask_cluster_give_the_same_table(tmp_path, capsys):
    """In virtual time the seed decides the whole flight: the same twenty runs flown on a process
    pool and again on a Dask LocalCluster (other processes, another order of finishing) give the
    same table, row for row and column for column."""
    code = cmd_fly(build_parser().parse_args(_args(tmp_path / "pool", 20, "--workers", "2")), start_test_simulator)
    pool_rows = _check(tmp_path / "pool", 20, code)
    out = capsys.readouterr()
    assert "process pool of 2 workers" in out.err and "missions per minute" in out.err and "virtual time" in out.err
    assert f"[20/20]" in out.err, "a progress line per finished run (not a terminal)"
    print(f"pool: {sum(r['passed'] for r in pool_rows)}/20 passed")

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        code = cmd_fly(build_parser().parse_args(_args(tmp_path / "dask", 20, "--dask", cluster.scheduler_address)), start_test_simulator)
    dask_rows = _check(tmp_path / "dask", 20, code)
    assert "Dask cluster at tcp://127.0.0.1:" in capsys.readouterr().err

    def table(rows):  # the logs' folders differ by --out; the computer's time is not in a virtual table
        return sorted(({k: (Path(v).name if k == "log" and v else v) for k, v in r.items()} for r in rows), key=lambda r: r["run"])
    assert all(r["wall_s"] is None and r["clock"] == "virtual" for r in pool_rows)
    assert table(pool_rows) == table(dask_rows)


SCRIPT = """
import sys
sys.path.insert(0, sys.argv[1])
from coralguide.cli import build_parser
from mission.sweep.cli import cmd_fly
from tests.support.sweep_helpers import start_test_simulator
sys.exit(cmd_fly(build_parser().parse_args(sys.argv[2:]), start_test_simulator))
"""


def _sweep_process(argv: list[str], err: Path) -> subprocess.Popen:
    root = Path(__file__).resolve().parents[3]  # the repository: tests.support is a package in it
    return subprocess.Popen([sys.executable, "-c", SCRIPT, str(root), *argv], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=err.open("w"), start_new_session=True)


def _group_gone(pgid: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


def test_ctrl_c_twice_keeps_what_finished_and_resume_flies_the_rest(tmp_path):
    out, runs = tmp_path / "sweep", 3
    argv = _args(out, runs, "--workers", "2")
    proc = _sweep_process(argv, tmp_path / "first.err")
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and len(read_rows(out / "runs.csv")) < 1:
            assert proc.poll() is None, (tmp_path / "first.err").read_text()
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole process group
        time.sleep(0.5)
        assert proc.poll() is None, "one Ctrl-C lets the runs in flight finish"
        os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    err = (tmp_path / "first.err").read_text()
    assert code == 130, err
    assert "stopping:" in err and "--resume" in err
    assert _group_gone(proc.pid, 30), "no worker or simulator outlives the sweep"
    kept = read_rows(out / "runs.csv")
    assert 1 <= len(kept) < runs and len({r["run"] for r in kept}) == len(kept)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == len(kept) and summary["this_session"]["interrupted"]
    assert summary["this_session"]["dropped_runs"]

    again = _sweep_process(argv + ["--resume"], tmp_path / "second.err")
    code = again.wait(timeout=300)
    err = (tmp_path / "second.err").read_text()
    assert f"{runs - len(kept)} run(s) to fly of {runs} ({len(kept)} on file)" in err
    _check_resumed = read_rows(out / "runs.csv")
    assert sorted(r["run"] for r in _check_resumed) == list(range(runs))
    assert code in (0, 1), err
    assert json.loads((out / "summary.json").read_text())["runs"] == runs
