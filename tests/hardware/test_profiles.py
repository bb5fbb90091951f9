"""Vehicle profiles: lookup, consistency with the planner's defaults and the simulator."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mav

from coralguide.platforms import BLUEBOAT, SURFACE_LIMITS, UNDERWATER_LIMITS
from coralguide.scenario import load_scenario
from hardware.profiles import PROFILES, Firmware, UnknownProfileError, get_profile, profile_names
from sitl.mavlink.param_defaults import ardurover_params, ardusub_params
from sitl.runner import DEFAULT_ENDPOINTS, SYSTEM_IDS


def test_lookup_by_name_is_forgiving_about_case_and_separators() -> None:
    assert get_profile("BlueROV2").name == "bluerov2"
    assert get_profile("bluerov2-heavy").name == "bluerov2_heavy"
    assert get_profile(" BlueROV2 Heavy ").name == "bluerov2_heavy"
    assert get_profile("blueboat").role == "asv"
    assert profile_names() == ["blueboat", "bluerov2", "bluerov2_heavy"]


def test_an_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(UnknownProfileError) as err:
        get_profile("bluerov3")
    assert str(err.value) == "unknown vehicle profile 'bluerov3'; known profiles: blueboat, bluerov2, bluerov2_heavy"
    assert isinstance(err.value, KeyError)


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_planning_limits_are_the_planners_defaults(name: str) -> None:
    profile = get_profile(name)
    defaults = SURFACE_LIMITS[BLUEBOAT] if profile.role == "asv" else UNDERWATER_LIMITS
    assert profile.planner_limits() == defaults
    assert profile.max_speed_m_s < profile.top_speed_m_s / 2  # a planning fraction, not the hardware's top speed


def test_firmware_identity_and_frames() -> None:
    rov, heavy, boat = get_profile("bluerov2"), get_profile("bluerov2_heavy"), get_profile("blueboat")
    assert rov.firmware is heavy.firmware is Firmware.ARDUSUB and boat.firmware is Firmware.ARDUROVER
    assert rov.mav_type == heavy.mav_type == mav.MAV_TYPE_SUBMARINE == 12
    assert boat.mav_type == mav.MAV_TYPE_SURFACE_BOAT == 11
    assert {p.mav_autopilot for p in PROFILES.values()} == {mav.MAV_AUTOPILOT_ARDUPILOTMEGA}
    assert rov.shipped_parameters["FRAME_CONFIG"] == 1 and heavy.shipped_parameters["FRAME_CONFIG"] == 2
    assert boat.shipped_parameters["FRAME_CLASS"] == 2
    assert rov.system_id != boat.system_id


def test_parameter_lookup_knows_the_4_7_names() -> None:
    rov = get_profile("bluerov2")
    assert rov.expected_parameter("SYSID_MYGCS") == rov.expected_parameter("MAV_GCS_SYSID") == 255
    assert rov.expected_parameter("FS_PILOT_TIMEOUT") == 3.0
    assert rov.expected_parameter("NOT_A_PARAM") is None


@pytest.mark.parametrize(("name", "params"), [("bluerov2", ardusub_params), ("blueboat", ardurover_params)])
def test_the_simulator_ships_what_the_profile_expects(name: str, params) -> None:
    profile = get_profile(name)
    simulated = {spec.name: spec.default for spec in params(profile.system_id)}
    compared = [k for k in profile.shipped_parameters if k in simulated]
    assert len(compared) >= 10
    for key in compared:
        assert simulated[key] == pytest.approx(profile.shipped_parameters[key]), key


def test_endpoints_and_tether_attachment_match_the_defaults() -> None:
    rov, boat = get_profile("bluerov2"), get_profile("blueboat")
    assert rov.endpoints.blueos == boat.endpoints.blueos == "udpin:0.0.0.0:14550"
    assert rov.endpoints.vehicle_host == "192.168.2.2"
    assert rov.endpoints.sitl == DEFAULT_ENDPOINTS["auv"].replace("tcpin", "tcp")
    assert boat.endpoints.sitl == DEFAULT_ENDPOINTS["asv"].replace("tcpin", "tcp")
    assert (rov.system_id, boat.system_id) == (SYSTEM_IDS["auv"], SYSTEM_IDS["asv"])
    assert rov.endpoints.dvl_port == 16171 and boat.endpoints.dvl_host is None
    tether = load_scenario("bop").tether
    assert rov.tether_attachment.as_tuple() == pytest.approx(tether.auv_attach_ned)
    assert boat.tether_attachment.as_tuple() == pytest.approx(tether.asv_attach_ned)
