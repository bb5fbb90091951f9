"""The simulator tells a run's contacts before either vehicle first armed from those after it,
by its own truth (a STATUSTEXT of the contact may be lost on a lossy link; its count is not)."""

from __future__ import annotations

import pytest

from sitl.world import CONTACT_COUNTERS
from tests.sitl.stepped_sim import SteppedSim

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight]

ROVER_HOLD = 4
# The ROV, unpowered, set by a 0.35 m/s current from its start onto the BOP frame (~10 s).
ONTO_THE_BOP = (0.21, 0.28, 0.0)


def _contacts(sim: SteppedSim) -> int:
    counters = sim.runner.world.counters
    return sum(getattr(counters, name) for name in set(CONTACT_COUNTERS.values()))


def test_contacts_while_nobody_armed_are_all_before_arming():
    with SteppedSim("bop", current_ned=ONTO_THE_BOP) as sim:
        sim.keep_gcs_alive()
        sim.run(40.0)
        summary = sim.runner.summary()
        assert _contacts(sim) >= 1 and summary["first_armed_s"] is None
        assert summary["contacts_before_arming"] == _contacts(sim)
        assert summary["collisions"] + summary["seabed_contacts"] + summary["tether_snags"] == _contacts(sim)


def test_contacts_after_the_first_arming_are_not_counted_as_before_it():
    with SteppedSim("bop", current_ned=ONTO_THE_BOP, fast_boot=True) as sim:
        sim.keep_gcs_alive()
        sim.run(1.0)
        sim.ready("asv", ROVER_HOLD)  # the boat armed before the ROV reaches the frame
        armed_by = sim.time_s
        assert _contacts(sim) == 0
        sim.run(40.0)
        summary = sim.runner.summary()
        assert summary["first_armed_s"] is not None and summary["first_armed_s"] <= armed_by
        assert _contacts(sim) >= 1 and summary["contacts_before_arming"] == 0
