"""`coralguide sitl` as a user runs it: a process that prints its endpoints and stops cleanly on a signal."""

from __future__ import annotations

import json
import os
import re
import socket
import signal
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

pytestmark = pytest.mark.timeout(60)


def _start(*args: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "coralguide.cli", "sitl", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def _read_urls(proc: subprocess.Popen, expected: int = 3) -> dict[str, str]:
    urls: dict[str, str] = {}
    deadline = time.monotonic() + 20
    while len(urls) < expected and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        found = re.match(r"\s+(AUV|ASV) (ArduSub|ArduRover).*: (tcp:127\.0\.0\.1:\d+)", line)
        if found:
            urls[found.group(1).lower()] = found.group(3)
        found = re.match(r"\s+AUV DVL .*: (127\.0\.0\.1):(\d+)", line)
        if found:
            urls["dvl"] = f"{found.group(1)}:{found.group(2)}"
    return urls


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sitl_prints_where_to_connect_serves_mavlink_and_stops_on_a_signal(sig):
    proc = _start("tank", "--asv", "tcpin:127.0.0.1:0", "--auv", "tcpin:127.0.0.1:0", "--dvl", "127.0.0.1:0", "--speedup", "2")
    try:
        urls = _read_urls(proc)
        assert set(urls) == {"asv", "auv", "dvl"}, "the endpoints were not printed"
        host, port = urls["dvl"].split(":")
        with socket.create_connection((host, int(port)), timeout=10) as dvl:
            reports = (json.loads(line) for line in dvl.makefile("rb"))
            report = next(r for r in reports if r.get("type") == "velocity")
            assert "altitude" in report and "velocity_valid" in report
        for vehicle, sysid in (("auv", 1), ("asv", 2)):
            conn = mavutil.mavlink_connection(urls[vehicle], source_system=255, autoreconnect=False)
            hb = conn.wait_heartbeat(timeout=10)
            assert hb is not None and hb.get_srcSystem() == sysid
            conn.close()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "stopped after" in out and "collisions 0" in out
    assert "Traceback" not in err


def test_sitl_refuses_a_bad_endpoint_with_exit_code_2():
    proc = _start("tank", "--auv", "serial:/dev/ttyACM0", "--dvl", "off", "--duration", "1")
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert "--auv serial:/dev/ttyACM0" in err and "Traceback" not in err


def test_sitl_refuses_an_unknown_scenario_with_exit_code_2():
    proc = _start("no-such-scenario", "--dvl", "off", "--duration", "1")
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "no-such-scenario" in err and "Traceback" not in err


def test_sitl_injects_faults_from_the_command_line_and_says_so():
    proc = _start("open", "--asv", "tcpin:127.0.0.1:0", "--auv", "tcpin:127.0.0.1:0", "--dvl", "off", "--speedup", "0",
                  "--duration", "6", "--fast-boot", "--estimation-error", "realistic", "--sea-state", "2",
                  "--fault", "auv:leak@2", "--fault", "gps-loss@3+1")  # fmt: skip
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "fast boot, estimation error realistic, sea state 2; faults: auv:leak@2, gps-loss@3+1" in out
    assert "fault auv:leak started at 2.0 s" in out
    assert "fault asv:gps-loss started at 3.0 s" in out and "fault asv:gps-loss ended at 4.0 s" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--fault", "asv:leak@3"], "--fault 'asv:leak@3': the boat has no leak detector"),
        (["--fault", "battery:drain=half"], "battery takes drain=Nx"),
        (["--estimation-error", "perfect"], "--estimation-error: estimation error preset 'perfect'"),
        (["--sea-state", "9"], "--sea-state: sea state 9 is outside 0..6"),
        (["--ardupilot", "/nonexistent", "--fault", "leak@1"], "--fault: for the built-in simulator"),
        (["--link", "loss=1.5"], "--link 'loss=1.5': loss=1.5: a probability between 0 and 1"),
        (["--link", "rov:loss=0.1"], "vehicle 'rov' is not auv"),
        (["--ardupilot", "/nonexistent", "--link", "loss=0.1"], "--link: for the built-in simulator"),
    ],
)
def test_sitl_refuses_bad_simulator_options_with_exit_code_2(args, message):
    proc = _start("tank", "--dvl", "off", "--duration", "1", *args)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, (out, err)
    assert message in err and "Traceback" not in err


def test_sitl_impairs_the_links_it_is_told_to_and_warns_of_every_interface():
    proc = _start("open", "--asv", "tcpin:0.0.0.0:0", "--auv", "tcpin:127.0.0.1:0", "--dvl", "off", "--speedup", "0",
                  "--duration", "2", "--fast-boot", "--link", "loss=0.2,delay=100ms", "--link", "auv:rate=57600")  # fmt: skip
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "warning: --asv tcpin:0.0.0.0:0 listens on every network interface" in out
    assert "--auv tcpin:127.0.0.1:0 listens" not in out
    assert re.search(r"ASV ArduRover.*link loss 20%, delay 100 ms", out), out
    assert re.search(r"AUV ArduSub.*link 57600 baud \(5760 B/s", out), out
