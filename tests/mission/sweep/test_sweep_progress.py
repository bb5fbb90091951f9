"""The sweep's progress: runs done of all, failures so far, time left; a bar on a terminal,
a line per run elsewhere; a resumed sweep counts the runs already on file."""

import io

from mission.sweep.progress import SweepProgress

PASS = {"run": 0, "scenario": "open", "first": "asv", "outcome": "completed", "passed": True, "current_speed_m_s": 0.1, "wall_s": 12.0}
FAIL = dict(PASS, run=1, outcome="held", passed=False, reason="link to asv lost", tether_snags=1)
NO_PLAN = dict(PASS, run=2, outcome="plan-failed", passed=False)


def test_the_bar_shows_runs_done_and_failures_so_far():
    stream = io.StringIO()
    progress = SweepProgress(10, already=4, failed_already=1, stream=stream, bar=True)
    progress.update(PASS)
    progress.update(FAIL)
    progress.close()
    text = stream.getvalue()
    assert "6/10" in text and "failures 2" in text


def test_a_line_per_run_says_why_it_failed_and_the_time_left():
    now = [100.0]
    stream = io.StringIO()
    progress = SweepProgress(4, stream=stream, bar=False, clock=lambda: now[0])
    now[0] += 30.0
    progress.update(PASS)
    now[0] += 30.0
    progress.update(FAIL)
    progress.update(NO_PLAN)  # the planner's failure, not the flight's
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("[1/4] run 0 open asv first") and "passed" in lines[0] and "01:30 left" in lines[0]
    assert "FAILED: held (link to asv lost); 1 tether snag(s)" in lines[1] and "failures 1" in lines[1] and "01:00 left" in lines[1]
    assert progress.failures == 1 and progress.eta_s() == 20.0
