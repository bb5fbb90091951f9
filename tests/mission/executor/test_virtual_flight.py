"""One mission in virtual time (``hardware.virtual_time``): the same bytes every time, and the
same flight, within the wall clock's jitter, as over loopback sockets at a speed-up.

Judged by the run log: every topic's messages (MAVLink frames in and out, the executor's
state and events, the simulator's truth) with their log times, and the analysis of the
truth; and by the simulator's own contact counters.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.flight_harness import fly_scenario, planned
from tests.support.log_digest import topic_digests

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight]
CURRENT = (0.06, 0.1, 0.0)


def test_the_same_flight_twice_in_virtual_time_is_the_same_log_byte_for_byte(tmp_path):
    data = planned("bop", "auv")
    first = fly_scenario("bop", data=data, current=CURRENT, clock="virtual", log_path=tmp_path / "a.mcap")
    second = fly_scenario("bop", data=data, current=CURRENT, clock="virtual", log_path=tmp_path / "b.mcap")
    assert first.result.completed, first.result.reason
    first.assert_no_contact_in_flight()
    a, b = topic_digests(tmp_path / "a.mcap"), topic_digests(tmp_path / "b.mcap")
    assert {"/mavlink/auv/rx", "/mavlink/auv/tx", "/mavlink/asv/rx", "/mavlink/asv/tx"} <= set(a)
    assert a["/mavlink/auv/tx"][0] > 100, "setpoints were streamed"
    assert a == b, [t for t in a if a[t] != b.get(t)]
    assert {k: v for k, v in first.analysis.items() if k != "file"} == {k: v for k, v in second.analysis.items() if k != "file"}
    assert first.sim_summary["sim_s"] == second.sim_summary["sim_s"]


@pytest.mark.wall_clock
def test_virtual_time_flies_as_the_wall_clock_does_within_its_jitter():
    """The same plan, current and simulator seed, flown on loopback sockets at a speed-up of 5:
    both complete with nothing touched, and the truth's mean deviation per vehicle and axis agrees
    within 120 mm. Virtual time has no transport latency and no scheduling delay (at a speed-up
    of 5 each wall millisecond the executor is late is 5 ms of the vehicles' time), so its
    flight is the better one: measured boat 64/84 mm virtual against 148/150 mm on the wall clock
    on a loaded 2-core machine, the ROV within 20 mm. A link's latency is flown in virtual time
    with the simulator's ``links`` (``--link delay=...``)."""
    data = planned("bop", "auv")
    virtual = fly_scenario("bop", data=data, current=CURRENT, clock="virtual")
    wall = fly_scenario("bop", data=data, current=CURRENT, clock="wall", speedup=5.0)
    assert virtual.result.completed and wall.result.completed, (virtual.result.reason, wall.result.reason)
    virtual.assert_no_contact_in_flight()
    wall.assert_no_contact_in_flight()
    for vehicle in ("asv", "auv"):
        v = np.asarray(virtual.truth["deviation"][vehicle]["mean_abs_mm"], dtype=float)
        w = np.asarray(wall.truth["deviation"][vehicle]["mean_abs_mm"], dtype=float)
        print(f"{vehicle}: virtual {v} mm, wall {w} mm")
        assert np.all(np.abs(v - w) <= 120.0), (vehicle, v, w)
        assert np.all(v <= w + 20.0), "no latency, no scheduling delay: virtual time flies at least as well"
