"""`coralguide sitl` and `coralguide run` as a user types them: child processes running this
repository's code, their output read line by line (the new user's flow, its test and its bench)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ENDPOINT = re.compile(r"\s+(AUV|ASV) (ArduSub|ArduRover).*: (tcp:127\.0\.0\.1:\d+)")


def coralguide(*args: str) -> subprocess.Popen:
    """``coralguide ARGS`` in a child process, its stdout and stderr together, unbuffered."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "coralguide.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env)


def start_sitl(scenario: str, *options: str, timeout_s: float = 30.0) -> tuple[subprocess.Popen, dict[str, str]]:
    """``coralguide sitl SCENARIO OPTIONS`` with both vehicles on TCP at free loopback ports: the
    process and the URL it printed for each vehicle (fewer than two if it printed them not within
    ``timeout_s`` or ended first)."""
    sim = coralguide("sitl", scenario, *options, "--asv", "tcpin:127.0.0.1:0", "--auv", "tcpin:127.0.0.1:0")
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout_s
    while len(urls) < 2 and time.monotonic() < deadline:
        line = sim.stdout.readline()
        if not line:
            break
        found = ENDPOINT.match(line)
        if found:
            urls[found.group(1).lower()] = found.group(3)
    return sim, urls
