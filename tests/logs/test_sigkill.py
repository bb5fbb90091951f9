"""A real process recording through RunRecorder, killed with SIGKILL mid-run: the file
is readable up to the kill by the mcap package's reader, and loses at most ~1 s."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader

from logs.reader import LogReader

HERE = Path(__file__).parent


def test_sigkill_loses_at_most_the_last_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), str(HERE.parents[1]), os.environ.get("PYTHONPATH", "")])}
    child = subprocess.Popen([sys.executable, str(HERE / "sigkill_child.py"), str(path)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        started = time.monotonic()
        last_seq = -1
        # Record for a while (several flush intervals), with a generous bound.
        while time.monotonic() - started < 120.0:
            line = child.stdout.readline()
            assert line, "the child stopped before it was killed"
            last_seq = int(line.split()[0])
            if last_seq >= 400 and time.monotonic() - started > 2.5:
                break
        kill_ns = time.time_ns()
        os.kill(child.pid, signal.SIGKILL)
        assert child.wait(timeout=60) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=60)
        child.stdout.close()

    # The mcap package's reader reads the file up to where it stops.
    seqs, times = [], []
    with open(path, "rb") as f:
        reader = NonSeekingReader(f)
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                if channel.topic == "/mission/state":
                    seqs.append(json.loads(message.data)["seq"])
                    times.append(message.log_time)
        except McapError:
            pass  # the end of a file cut short
    assert seqs == list(range(len(seqs))), "messages are missing before the cut"
    assert seqs[-1] >= last_seq - 500  # most of what was reported is there
    lost_s = (kill_ns - max(times)) / 1e9
    print(f"lost {lost_s:.3f} s")
    assert 0.0 <= lost_s <= 1.0, f"lost {lost_s:.2f} s of the run"

    # And the project's own reader reads the same, with a warning that the file is cut short.
    with LogReader(path) as own:
        n = sum(1 for _ in own.messages(["/mission/state"]))
        assert not own.complete and any("cut short" in w for w in own.warnings)
    assert n == len(seqs)
