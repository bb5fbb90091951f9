"""Thruster order and direction through the JSON bridge, as the real firmware drives them.

ArduSub (vectored frame: motors 1-6 on SERVO1-6, AP_Motors6DOF's factors) and ArduRover
(skid steering: SERVO1 ThrottleLeft, SERVO3 ThrottleRight) are flown in MANUAL with one
held pilot input per axis; each input must move this project's vehicles along that axis,
the right way round, and (for the ROV's translations) little along the others. A motor on
the wrong servo or spinning the wrong way turns a surge into a sway or a yaw, or reverses it.
``bench/ardupilot_fidelity.py --steps`` prints the same steps' top speeds and rise times
against the firmware's own ``vectored`` and ``motorboat`` models.

Runs only when ARDUPILOT_SITL_DIR points at the binaries; skipped otherwise, saying so.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from coralguide.scenario import load_scenario
from manual_steps import QUANTITIES, StepResponse, run_both, slack_tether
from sitl.ardupilot.launcher import SITL_DIR_ENV, SKIP_REASON, PairOptions
from sitl.ardupilot.params import Physics
from sitl.ardupilot.session import start_ardupilot

pytestmark = [pytest.mark.timeout(300), pytest.mark.flight, pytest.mark.real_sitl, pytest.mark.wall_clock]

SPEEDUP = 8.0
CROSS_MAX = 0.3  # another translation may reach this fraction of the main one (the ROV rises by itself)


@pytest.fixture(scope="module")
def responses(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, StepResponse]]:
    folder = os.environ.get(SITL_DIR_ENV)
    if not folder:
        pytest.skip(SKIP_REASON)
    scenario = slack_tether(load_scenario("open"))
    o = scenario.origin
    with start_ardupilot(Path(folder), scenario, physics=Physics.JSON, workdir=tmp_path_factory.mktemp("steps"),
                         options=PairOptions(speedup=SPEEDUP)) as session:
        results = run_both({"auv": session.auv_url, "asv": session.asv_url}, (o.lat_deg, o.lon_deg, o.alt_m),
                           rest_s=3.0, hold_s=5.0, timeout_s=240.0)
        session.check()
    return {vehicle: {r.step.name: r for r in steps} for vehicle, steps in results.items()}


def _describe(response: StepResponse) -> str:
    return ", ".join(f"{q} {response.steady(q):+.3f}" for q in QUANTITIES)


@pytest.mark.parametrize("step, least", [
    ("heave down, 50 %", 0.1),
    ("surge, 50 %", 0.2),
    ("sway right, 50 %", 0.2),
    ("yaw right, 50 %", 0.2),
])
def test_each_rov_axis_moves_the_rov_along_it_the_right_way(responses, step: str, least: float) -> None:  # type: ignore[no-untyped-def]
    response = responses["auv"][step]
    assert response.top > least, f"{step}: {_describe(response)}"
    translations = ("forward", "right", "down")
    if response.step.main in translations:
        # in MANUAL nothing holds the depth: the buoyant ROV rises during a surge or a sway
        others = [q for q in translations if q != response.step.main and not (q == "down" and response.step.main != "down")]
        for other in others:
            assert abs(response.steady(other)) < CROSS_MAX * response.top, f"{step}: {_describe(response)}"
        assert abs(response.steady("yaw_rate")) < 0.1, f"{step} turns the ROV: {_describe(response)}"
    else:
        for other in ("forward", "right"):
            assert abs(response.steady(other)) < 0.1, f"{step} moves the ROV: {_describe(response)}"


def test_the_rov_floats_up_without_thrust(responses) -> None:  # type: ignore[no-untyped-def]
    response = responses["auv"]["rise, no thrust"]
    assert 0.02 < response.top < 0.5, _describe(response)


def test_the_boat_goes_ahead_and_turns_right_as_commanded(responses) -> None:  # type: ignore[no-untyped-def]
    surge, turn = responses["asv"]["surge, 50 %"], responses["asv"]["turn right at 50 %"]
    assert surge.top > 0.3 and abs(surge.steady("yaw_rate")) < 0.05, _describe(surge)
    assert turn.top > 0.2 and turn.steady("forward") > 0.3, _describe(turn)
