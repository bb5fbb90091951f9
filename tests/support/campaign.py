"""Shared pieces of the fault campaign's tests: the figure of each row, and what a run log holds.

``record(row, text)`` keeps one line per row; ``tests/mission/conftest.py`` prints them at the
end of the test session ("fault campaign" section), so every CI run shows the figures.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from tests.support.flight_harness import DEFAULT_OPTIONS
from logs.reader import LogReader
from mission.executor.failsafes import FailsafeOptions
from logs.topics import decoded_topic, raw_topic

FIGURES: list[tuple[str, str]] = []
# Simulated seconds per wall second of the campaign's flights (a loaded machine may ask for less).
SPEEDUP = float(os.environ.get("CORALGUIDE_CAMPAIGN_SPEEDUP", 10.0))
# For the rows that are not about losing a link: a stall of the (loaded) test machine is not taken for one.
STALL_TOLERANT = replace(DEFAULT_OPTIONS, failsafes=FailsafeOptions(link_loss_min_wall_s=1.0))


def record(row: str, text: str) -> None:
    """Keep ``text`` as the figure of campaign row ``row`` (printed at the end of the session)."""
    FIGURES.append((row, text))
    print(f"[campaign] {row}: {text}")


def count_frames(path: Path, vehicle: str, direction: str = "rx", *, since_ns: int = 0) -> int:
    """Raw MAVLink frames of ``vehicle`` in ``direction`` the run log holds, logged at or after ``since_ns``."""
    with LogReader(path) as reader:
        return sum(1 for m in reader.messages([raw_topic(vehicle, direction)]) if m.log_time_ns >= since_ns)


def vehicle_times_s(path: Path, vehicle: str, direction: str, msg_type: str) -> list[float]:
    """The vehicle-clock stamps (publish time, s) of every ``msg_type`` logged for ``vehicle``, sorted."""
    with LogReader(path) as reader:
        return sorted(m.publish_time_ns / 1e9 for m in reader.messages([decoded_topic(vehicle, direction, msg_type)]))


def setpoint_rates(flight, log: Path) -> dict[str, float]:
    """Position setpoints sent per vehicle second to each vehicle while the plan ran (from the run
    log), leaving out its first 2 s and last 1 s."""
    running = [s for s in flight.snapshots if s.state.value == "running"]
    t0, t1 = running[0].vehicle_time_s, running[-1].vehicle_time_s
    rates = {}
    for vehicle in ("asv", "auv"):
        stamps = np.array(vehicle_times_s(log, vehicle, "tx", "SET_POSITION_TARGET_LOCAL_NED"))
        inside = stamps[(stamps >= t0 + 2) & (stamps <= t1 - 1)]
        rates[vehicle] = len(inside) / (t1 - 3 - t0)
    return rates


def mean_abs_m(flight, vehicle: str) -> list[float]:
    """Mean |deviation| from the plan per axis (N, E, D) in metres, by the simulator's truth."""
    return [round(mm / 1000.0, 3) for mm in flight.truth["deviation"][vehicle]["mean_abs_mm"]]
