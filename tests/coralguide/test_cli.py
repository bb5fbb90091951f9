"""The coralguide command, run in-process: outputs, files and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from scenario_samples import ringed_goal_table, write_scenario

from coralguide.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_VIOLATIONS, main
from coralguide.planfile import load_plan


@pytest.fixture(scope="module")
def bop_plan_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "bop.json"
    assert main(["plan", "bop", "-o", str(path)]) == EXIT_OK
    return path


def _no_traceback(err: str) -> None:
    assert "Traceback" not in err


def test_scenarios_lists_the_five_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == EXIT_OK
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["bop", "bop_turbine", "open", "tank", "turbine"]
    assert all(len(line.split()) > 3 for line in lines), "each name comes with its description"


def test_plan_prints_the_metrics_and_writes_a_plan_that_check_accepts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "open.json"
    assert main(["plan", "open", "--first", "auv", "-o", str(out_file)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "CoralGuide plan for 'open', AUV first" in out
    for key in ("LASV", "LAUV", "NC", "NT", "CASV", "CAUV", "DOBS", "DURATION"):
        assert f"  {key}" in out
    assert f"plan written to {out_file}" in out
    data = load_plan(out_file)
    assert data.first_vehicle == "auv" and data.scenario == "open"
    assert main(["check", str(out_file)]) == EXIT_OK
    out = capsys.readouterr().out
    assert out.startswith(f"{out_file}: OK - {len(data.t_s)} samples")
    assert "closest approach" in out


def test_check_of_a_tampered_plan_says_what_and_when(bop_plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = json.loads(bop_plan_file.read_text(encoding="utf-8"))
    n = len(plan["t"])
    mid = n // 2
    for i in range(mid - 5, mid + 6):
        plan["vehicles"]["auv"]["position"][i] = [0.0, 0.0, 8.0]  # inside the BOP frame
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(plan), encoding="utf-8")
    assert main(["check", str(tampered)]) == EXIT_VIOLATIONS
    err = capsys.readouterr().err
    assert err.startswith(f"{tampered}: ")
    lines = [line.strip() for line in err.splitlines()[1:]]
    collision = [line for line in lines if ": auv: collision: " in line]
    assert collision, err
    # "t=<start>-<end> s" brackets the tampered samples.
    start, end = collision[0].split(" s:")[0].removeprefix("t=").split("-")
    assert float(start) <= plan["t"][mid] <= float(end)
    _no_traceback(err)


def test_bad_scenario_file_exits_2_naming_file_and_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = ringed_goal_table()
    data["asv"]["top_speed"] = 2.0
    path = write_scenario(tmp_path / "mine.toml", data)
    assert main(["plan", str(path)]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    assert f"coralguide plan: error: {path}: asv.top_speed: unknown field" in captured.err
    _no_traceback(captured.err + captured.out)


def test_missing_scenario_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(tmp_path / "nowhere.toml")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "no such file and no built-in scenario" in err and "bop_turbine" in err
    _no_traceback(err)


def test_unreachable_goal_exits_2_naming_the_goal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_scenario(tmp_path / "ring.toml", ringed_goal_table())
    assert main(["plan", str(path), "--first", "asv"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"{path}: asv.goal_ned: unreachable" in err
    _no_traceback(err)


@pytest.mark.parametrize(
    "content, field",
    [
        ('{"format": "coralguide-plan", ', "(syntax)"),
        ('{"format": "gpx"}', "format"),
        (None, "tether.length_m"),
    ],
)
def test_check_of_a_file_that_is_not_a_valid_plan_exits_2(
    bop_plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, field: str
) -> None:
    if content is None:
        plan = json.loads(bop_plan_file.read_text(encoding="utf-8"))
        plan["tether"]["length_m"] = "nine"
        content = json.dumps(plan)
    path = tmp_path / "bad.json"
    path.write_text(content, encoding="utf-8")
    assert main(["check", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"coralguide check: error: {path}: {field}: " in err
    _no_traceback(err)


@pytest.mark.parametrize("fmt, suffix", [("qgc", ".plan"), ("waypoints", ".waypoints")])
def test_export_writes_one_mission_per_vehicle(bop_plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], fmt: str, suffix: str) -> None:
    stem = tmp_path / "missions" / "bop"
    assert main(["export", str(bop_plan_file), "--format", fmt, "-o", str(stem)]) == EXIT_OK
    out = capsys.readouterr().out
    for vehicle in ("asv", "auv"):
        path = stem.with_name(f"bop.{vehicle}{suffix}")
        assert f"wrote {path}" in out
        text = path.read_text(encoding="utf-8")
        if fmt == "qgc":
            assert json.loads(text)["fileType"] == "Plan"
        else:
            assert text.startswith("QGC WPL 110")


def test_export_defaults_to_the_plan_files_stem(bop_plan_file: Path, tmp_path: Path) -> None:
    copy = tmp_path / "mission.json"
    copy.write_bytes(bop_plan_file.read_bytes())
    assert main(["export", str(copy), "--format", "waypoints"]) == EXIT_OK
    assert (tmp_path / "mission.asv.waypoints").is_file() and (tmp_path / "mission.auv.waypoints").is_file()


def test_baseline_with_a_seed(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "turbine", "--seed", "3", "--baseline", "--first", "auv"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "A* baseline plan for 'turbine', AUV first" in out


def test_plot_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "plan.png"
    assert main(["plan", "tank", "--plot", str(png)]) == EXIT_OK
    assert f"plot written to {png}" in capsys.readouterr().out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_evaluate_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "--runs", "1", "--scenarios", "open", "--json"]) == EXIT_OK
    table = json.loads(capsys.readouterr().out)
    assert table["coralguide_failures"] == 0 and table["failures"] == []
    rows = {(r["scenario"], r["first"], r["algorithm"]): r for r in table["rows"]}
    assert set(rows) == {("open", f, a) for f in ("asv", "auv") for a in ("CoralGuide", "A*")}
    for (_, _, algo), row in rows.items():
        assert row["runs"] == 1 and len(row["details"]) == 1
        assert row["details"][0]["seed"] == 0
        if algo == "CoralGuide":
            assert row["NC"] == 0 and row["NT"] == 0
        assert row["LASV"] > 0 and row["CASV"] is not None


def test_evaluate_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "--runs", "1", "--scenarios", "open", "--seed0", "4"]) == EXIT_OK
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert lines[0].split()[:4] == ["SCEN", "FIRST", "ALGO", "RUNS"]
    assert sum(line.startswith("open") for line in lines) == 4
    assert lines[-1].endswith("did not pass the check: 0")
    assert "open asv seed 4 done" in captured.err  # progress goes to stderr


def test_usage_errors_exit_2() -> None:
    with pytest.raises(SystemExit) as info:
        main(["fly"])
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main(["export", "plan.json", "--format", "kml"])
    assert info.value.code == 2


def test_plan_loads_neither_the_simulator_nor_mavlink(tmp_path: Path) -> None:
    # The composition root imports other rooms lazily: planning stays light. (The other rooms'
    # command definitions, sitl.cli, mission.cli, mission.sweep.cli and logs.cli, are plain
    # argparse and load nothing else.)
    code = (
        "import sys; from coralguide.cli import main; rc = main(['plan', 'open']); "
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('sitl', 'mission', 'hardware', 'logs', 'pymavlink', 'mavsdk') "
        "and m not in ('sitl', 'sitl.cli', 'mission', 'mission.cli', 'mission.sweep', 'mission.sweep.cli', 'logs', 'logs.cli')); "
        "print(rc, heavy)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "0 []"


def test_a_current_toward_the_south_or_west_needs_no_equals_sign() -> None:
    from coralguide.cli import joined_signed_values

    assert joined_signed_values(["sitl", "bop", "--current", "-0.1,0.05,0", "--speedup", "4"]) == \
        ["sitl", "bop", "--current=-0.1,0.05,0", "--speedup", "4"]
    assert joined_signed_values(["sitl", "--current", "0.1,-0.2,0"]) == ["sitl", "--current", "0.1,-0.2,0"]
    assert joined_signed_values(["run", "--asv", "-x"]) == ["run", "--asv", "-x"]  # only the signed-list options
