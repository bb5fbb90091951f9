"""ROV registration that cannot be silently wrong (mission.executor.registration, through the executor).

Flown against the built-in simulator at rest in still water: a registration that disagrees
with the ROV's EKF origin by more than 1 m is refused unless the operator accepts it at the
``registration`` gate; one that agrees is recorded with its 1-sigma and re-checked against
the ROV's own track before arming and before the plan starts.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tests.support.flight_harness import DEFAULT_OPTIONS, fly_scenario, planned
from mission.events import MissionState
from mission.flight import unattended_confirm
from mission.executor.preflight import PreflightOptions
from mission.executor.release import boat_after_release, rov_after_release

pytestmark = [pytest.mark.timeout(240), pytest.mark.flight]


def _options(registration: str):
    return replace(DEFAULT_OPTIONS, preflight=PreflightOptions(auv_registration=registration))


def _start(plan) -> np.ndarray:
    return np.asarray(plan.position["auv"][0], dtype=float)


def test_a_registration_two_meters_from_the_origins_map_is_refused_unless_the_operator_accepts_it():
    plan = planned("open", "auv")
    start = _start(plan)
    wrong = f"{start[0] + 2.0:.3f},{start[1]:.3f}"  # the ROV is at its start: this N,E is 2 m off
    asked: list[str] = []
    declined = fly_scenario("open", data=plan, options=_options(wrong), confirm=lambda gate, q: asked.append(gate) or gate != "registration")
    assert declined.result.state is MissionState.FAILED
    assert "One of them is wrong" in declined.result.reason and "--auv-registration origin" in declined.result.reason
    assert asked[0] == "registration" and "arm" not in asked, "nothing is armed on a refused registration"

    accepted = fly_scenario("open", data=plan, options=_options(wrong))
    item = next(i for i in accepted.result.preflight.items if i.name == "registration")
    assert item.passed and "accepted by the operator" in item.reason and "±0.25 m" in item.reason
    # the operator was right to be warned: flown 2 m off, by the truth
    assert accepted.truth["deviation"]["auv"]["mean_abs_mm"][0] > 1500.0


def test_an_agreeing_start_registration_is_recorded_with_its_sigma_and_checked_before_arming_and_the_plan():
    flight = fly_scenario("open", first="auv", options=_options("start"))
    assert flight.result.state is MissionState.DONE, flight.result.reason
    registered = [e for e in flight.events if e.kind == "registration"]
    assert registered[0].data["how"] == "start" and registered[0].data["sigma_m"] == pytest.approx(0.25)
    checks = {e.data["check"]: e.data for e in registered if "check" in e.data}
    assert set(checks) == {"right before arming", "right before the plan starts"}
    assert all(c["ok"] and c["gap_m"] < 0.2 for c in checks.values()), checks


def test_yes_does_not_answer_the_registration_gate():
    assert unattended_confirm(False)("arm", "?") and not unattended_confirm(False)("registration", "?")
    assert unattended_confirm(True)("registration", "?")


def test_the_release_says_what_each_vehicles_failsafes_do_next():
    rov = rov_after_release({"FS_GCS_ENABLE": 2, "FS_GCS_TIMEOUT": 5, "FS_PILOT_INPUT": 2, "FS_PILOT_TIMEOUT": 3}, "POSHOLD")
    assert rov.startswith("ROV: POSHOLD; in 3 s its pilot-input failsafe") and "in 5 s its GCS failsafe (FS_GCS_ENABLE 2) disarms" in rov
    assert "holds until its battery" in rov_after_release({"FS_GCS_ENABLE": 0, "FS_PILOT_INPUT": 0}, "POSHOLD")
    boat = boat_after_release({"FS_GCS_ENABLE": 1, "FS_ACTION": 2, "LOIT_RADIUS": 2.0}, "LOITER")
    assert "LOITER keeps station" in boat and "in 5 s its GCS failsafe puts it in HOLD" in boat
    assert "drifts with the current" in boat_after_release({"FS_GCS_ENABLE": 0}, "HOLD")


def test_a_contact_after_arming_makes_the_outcome_a_failure(tmp_path):
    """A plan made without the BOP (a world model that misses it) flown where the BOP stands."""
    from importlib import resources

    text = (resources.files("coralguide") / "scenarios" / "bop.toml").read_text()
    blind = tmp_path / "bop_unseen.toml"
    blind.write_text(text.split("# The BOP stack")[0].replace('name = "bop"', 'name = "bop_unseen"') + text[text.index("[asv]"):])
    plan = planned(str(blind), "auv")
    flight = fly_scenario("bop", data=plan, options=_options("origin"))
    contacts = [e for e in flight.events if e.kind == "contact"]
    assert contacts and all(e.level == "error" for e in contacts), flight.texts("statustext")
    assert flight.result.state is not MissionState.DONE and not flight.result.completed
    assert flight.result.contacts == len(contacts) and "contact" in flight.result.reason and "after arming" in flight.result.reason


class _Telemetry:
    def __init__(self) -> None:
        self.listeners = []

    def on_update(self, listener) -> None:
        self.listeners.append(listener)


class _Rov:
    """Stands in for the ROV's adapter: LOCAL_POSITION_NED by hand, mapped by the registration's map."""

    def __init__(self, frame_map) -> None:
        from hardware.telemetry import VehicleState

        self.telemetry = _Telemetry()
        self.frame_map = frame_map
        self._state = VehicleState(local_position_ned=np.zeros(3), local_velocity_ned=np.zeros(3), local_time_s=0.0)

    def state(self):
        return self._state

    def report(self, t: float, north: float, v_north: float) -> None:
        from dataclasses import replace as copy

        local = np.array([north, 0.0, 5.0])
        self._state = copy(self._state, local_time_s=t, local_position_ned=local, local_velocity_ned=np.array([v_north, 0.0, 0.0]),
                           position_plan_ned=self.frame_map.to_plan(local))
        for listener in self.telemetry.listeners:
            listener("LOCAL_POSITION_NED")


def _watched():
    from hardware.frames import FrameMap
    from mission.executor.registration import (
        Registration,
        RegistrationOptions,
        TrackWatch,
    )

    frame_map = FrameMap((10.0, 20.0, 0.0), "registration")
    rov = _Rov(frame_map)
    registration = Registration("start", frame_map, 0.25, np.array([0.0, 0.0, 5.0]), np.array([10.0, 20.0, 5.0]), 0.0, 0.1, "test")
    return rov, TrackWatch(rov, registration, RegistrationOptions())


def test_the_track_check_passes_a_steady_drift_and_catches_a_reset_and_a_reboot():
    rov, watch = _watched()
    for k in range(1, 51):  # 0.2 m/s for 5 s, the position nudged 1 cm a step beyond it (a fix being fused)
        rov.report(0.1 * k, 0.03 * k, 0.2)
    steady = watch.agreement()
    assert steady.ok and steady.jumps == 0 and steady.gap_m < 1e-9, steady
    rov.report(5.1, 1.5 + 0.02 + 1.0, 0.2)  # the EKF reset: its position jumped 1 m in one step
    reset = watch.agreement()
    assert not reset.ok and reset.jumps == 1 and reset.gap_m == pytest.approx(1.0, abs=0.01), reset
    assert "DISAGREE" in reset.text("right before arming")
    rov.report(0.5, 2.55, 0.2)  # its clock ran backwards: it rebooted
    rebooted = watch.agreement()
    assert rebooted.rebooted and not rebooted.ok and "rebooted" in rebooted.text("right before the plan starts")


def test_the_release_of_a_bluerov2_in_the_surface_role_speaks_of_its_own_failsafes():
    from mission.executor.release import release_statement, surface_rov_after_release

    params = {v: {"FS_GCS_ENABLE": 2, "FS_GCS_TIMEOUT": 5, "FS_PILOT_INPUT": 0} for v in ("asv", "auv")}
    text = release_statement(surface_rov_after_release(params["asv"], "POSHOLD"), rov_after_release(params["auv"], "POSHOLD"))
    assert text.startswith("released: surface BlueROV2: POSHOLD; in 5 s its GCS failsafe") and "boat" not in text
