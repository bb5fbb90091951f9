"""A sweep's row replays exactly: its ``coralguide demo`` command flies the run again, byte for byte.

A run of the sea world that its fault held (bop, seed 15: the ROV's link cut for 8 s at 45 % of
the plan), flown by ``coralguide evaluate --fly`` and then by the row's replay command,
both in virtual time through the composition root: every MAVLink frame and mission state in
the two run logs is the same, at the same log time, and ``coralguide analyze`` of the two
gives the same figures (the events name the plan by its file, which differs)."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from coralguide.cli import main
from logs.analysis import analyze
from logs.rundata import load_mcap
from mission.sweep.table import read_rows
from tests.support.log_digest import topic_digests

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight]

NAMED_BY_FILE = {"/mission/events", "/mission/log", "/plan"}  # they name the plan by its file


def test_the_replay_command_of_a_held_sea_run_flies_the_run_again_byte_for_byte(tmp_path, capsys):
    out = tmp_path / "sweep"
    main(["evaluate", "--fly", "--world", "sea", "--runs", "1", "--seed0", "15", "--scenarios", "bop", "--workers", "1",
          "--keep-logs", "--out", str(out)])
    (row,) = read_rows(out / "runs.csv")
    assert row["outcome"] == "held" and row["fault"].startswith("rov-link-cut"), row
    assert "--stop-at-hold" in row["replay"] and "--fault-at rov-link-cut@" in row["replay"]
    replayed = tmp_path / "replay.mcap"
    argv = shlex.split(row["replay"])
    assert argv[:2] == ["coralguide", "demo"]
    main(argv[1:] + ["--log", str(replayed)])
    assert "ended as a sweep's run ends: held (link to auv lost" in capsys.readouterr().out

    flown, again = topic_digests(Path(row["log"])), topic_digests(replayed)
    assert set(flown) == set(again)
    differ = sorted(t for t in flown if flown[t] != again[t])
    assert set(differ) <= NAMED_BY_FILE, f"the replay differs in {differ}"
    assert sum(n for t, (n, _) in flown.items() if t.startswith("/mavlink/")) > 10_000
    summary = lambda p: {k: v for k, v in analyze(load_mcap(p)).summary.items() if k != "file"}  # noqa: E731
    assert summary(Path(row["log"])) == summary(replayed)
