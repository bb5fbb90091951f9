"""Real frames from the built-in simulator (MAVLink over TCP on loopback), recorded by
RunRecorder and written to a .tlog at the same time: the ground truth of both readers
lands where the scenario put the vehicles, in the plan frame."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from run_samples import planned  # noqa: E402
from tests.support.sim_fixtures import running_simulator  # noqa: E402

from coralguide.planfile import parse_plan  # noqa: E402
from logs.recorder import RunRecorder  # noqa: E402
from logs.rundata import load_mcap  # noqa: E402
from logs.tlog import load_tlog  # noqa: E402

pytestmark = [pytest.mark.flight, pytest.mark.wall_clock]

SIM_STATE_ID = 108


def test_simulator_ground_truth_through_the_recorder_and_a_tlog(tmp_path: Path) -> None:
    plan = planned("bop")
    mcap_path, tlog_path = tmp_path / "sim.mcap", tmp_path / "sim.tlog"
    counts = {"asv": 0, "auv": 0}
    with running_simulator("bop", speedup=5.0, max_wall_s=120.0) as sim, RunRecorder.open(mcap_path) as rec, open(tlog_path, "wb") as tlog:
        rec.write_plan(plan, time.time_ns())
        links = {v: mavutil.mavlink_connection(url, source_system=255, source_component=190) for v, url in sim.urls.items()}
        sysid = {"auv": 1, "asv": 2}
        for v, link in links.items():
            link.mav.command_long_send(sysid[v], 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, SIM_STATE_ID, 100_000, 0, 0, 0, 0, 0)
        deadline = time.monotonic() + 90.0
        while min(counts.values()) < 20 and time.monotonic() < deadline:
            for v, link in links.items():
                msg = link.recv_match(blocking=True, timeout=0.05)
                if msg is None:
                    continue
                now = time.time_ns()
                raw = bytes(msg.get_msgbuf())
                rec.write_mavlink(v, "rx", raw, now)  # the recorder decodes the frame itself
                tlog.write((now // 1000).to_bytes(8, "big") + raw)
                if msg.get_type() == "SIM_STATE":
                    counts[v] += 1
        for link in links.values():
            link.close()
    assert min(counts.values()) >= 20, counts
    data = parse_plan(plan)
    from_mcap = load_mcap(mcap_path)
    from_tlog = load_tlog(tlog_path, data)
    for v in ("asv", "auv"):
        start = data.position[v][0]
        for run in (from_mcap, from_tlog):
            truth = run.truth[v].position_ned
            assert len(truth) >= 20
            # At rest at its start, to SIM_STATE's resolution (1e-7 degrees: ~1 cm) and a little drift.
            assert np.linalg.norm(truth[:5].mean(axis=0) - start) < 0.05, (v, truth[:5], start)
        np.testing.assert_allclose(from_mcap.truth[v].position_ned[:10], from_tlog.truth[v].position_ned[:10], atol=1e-9)
