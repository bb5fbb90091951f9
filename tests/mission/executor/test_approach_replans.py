"""Replans of a refused approach are bounded: a boat against a monopile holds, it does not replan for ever.

A run of the sea sweep (bop_turbine, seed 43): the boat drifted onto the monopile while it
booted (0.07 m clear of it, inside its own radius). The straight leg to the plan may not bring a
vehicle closer to an obstacle than it is, and every replan starts beyond the monopile's margin,
so each new plan's approach was refused again: the executor replanned without end while no
vehicle second passed (virtual time reported the executor stalled after ten minutes of CPU).
Now it stops at ``max_replans`` (3) and holds both, saying why, in about a second of CPU."""

from __future__ import annotations

import pytest

from coralguide.cli import main

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight]

REPLAY = ("demo bop_turbine --seed 43 --first asv --current=-0.056,-0.05,0 --sim-seed 43 --stop-at-hold --clock virtual "
          "--current-variation 0.05,60 --estimation-error realistic --sea-state 3 --link loss=0.05,delay=0.05,jitter=0.02 "
          "--fault-at dvl-bottom-lock-lost@0.409 --uncertainty realistic")


def test_a_boat_against_the_monopile_holds_after_three_replans_of_its_approach(tmp_path, capsys):
    code = main(REPLAY.split() + ["--log", str(tmp_path / "run.mcap")])
    out = capsys.readouterr().out  # the report (the events go to the log and to logging)
    assert "asv: the straight way to the plan passes within 0.00 m of an obstacle" in out  # the case: against the pile
    assert "Replans (RFRQ): 3" in out
    assert "(3 replans did not clear it)" in out and "ended as a sweep's run ends: held" in out
    assert code == 1  # not completed: held where it is, nothing flown toward the pile
