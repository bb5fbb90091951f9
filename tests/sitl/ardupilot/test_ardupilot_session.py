"""ArduPilot SITL sessions without ArduPilot (fake binaries): this project's world and bridge
behind the binaries, where the ROV boots, failures, and ``coralguide sitl --ardupilot``."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import pytest

from coralguide.obstacles import Box
from coralguide.scenario import load_scenario
from sitl.ardupilot.launcher import PairOptions, SitlLaunchError
from sitl.ardupilot.params import Physics
from sitl.ardupilot.session import dive_obstruction_m, start_ardupilot, surface_boot

from fake_sitl import argv_of, fake_sitl_dir, flag_value

pytestmark = pytest.mark.timeout(30)


def test_the_rov_boots_on_the_surface_above_its_start_and_nothing_else_moves() -> None:
    scenario = load_scenario("bop")
    booted = surface_boot(scenario)
    assert booted.auv.start_ned == (scenario.auv.start_ned[0], scenario.auv.start_ned[1], 0.0)
    assert booted.auv.goal_ned == scenario.auv.goal_ned and booted.asv == scenario.asv
    assert booted.world is scenario.world and booted.tether == scenario.tether


def test_an_obstacle_over_the_rovs_start_is_found_on_the_way_down() -> None:
    scenario = load_scenario("bop")
    assert dive_obstruction_m(scenario) is None
    north, east, down = scenario.auv.start_ned
    ledge = Box((north - 1.0, east - 1.0, 3.0), (north + 1.0, east + 1.0, 3.5))
    world = replace(scenario.world, obstacles=[*scenario.world.obstacles, ledge])
    blocked = dive_obstruction_m(replace(scenario, world=world))
    assert blocked is not None and 3.0 - scenario.auv.radius_m - 0.25 <= blocked <= 3.0


def test_session_with_this_projects_physics(tmp_path: Path) -> None:
    scenario = load_scenario("bop")
    session = start_ardupilot(fake_sitl_dir(tmp_path / "ap"), scenario, physics=Physics.JSON, current=(0.1, 0.0, 0.0),
                              workdir=tmp_path / "run", options=PairOptions(ready_timeout_s=15.0))
    with session:
        assert session.bridge is not None and session.world is not None
        sub, boat = argv_of(session.pair.auv.workdir), argv_of(session.pair.asv.workdir)
        assert flag_value(sub, "--model") == flag_value(boat, "--model") == "JSON:127.0.0.1"
        assert int(flag_value(sub, "--sim-port-out")) == session.bridge.port("auv")
        assert int(flag_value(boat, "--sim-port-out")) == session.bridge.port("asv")
        assert "SERVO1_FUNCTION 73\n" in Path(flag_value(boat, "--defaults").split(",")[-1]).read_text()
        # JSON binaries have their home at the scenario origin: the bridge reports NED from it
        assert flag_value(sub, "--home").startswith(f"{scenario.origin.lat_deg:.9f},{scenario.origin.lon_deg:.9f},")
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            links = session.bridge.status().links
            if min(link.counters.frames for link in links.values()) >= 20:
                break
            time.sleep(0.05)
        assert all(link.counters.frames >= 20 and link.present for link in links.values())
        assert session.bridge.world_time_s > 0.0
        session.serve(duration_s=0.1)  # both alive: returns
        text = session.describe()
        assert session.auv_url in text and session.asv_url in text and "coralguide" in text
        assert f"JSON physics UDP {session.bridge.port('asv')}" in text and "sysid 2" in text
        # the ROV boots on the surface above its start, the boat at its start (the current of
        # 0.1 m/s has only just begun to carry them)
        north, east, down = scenario.auv.start_ned
        with session.bridge.lock:
            rov = session.world.auv.truth().position_ned  # type: ignore[union-attr]
            boat = session.world.asv.truth().position_ned  # type: ignore[union-attr]
        assert tuple(rov) == pytest.approx((north, east, 0.0), abs=0.1) and rov[2] == 0.0
        assert tuple(boat) == pytest.approx(scenario.asv.start_ned, abs=0.1)
        assert session.auv_boot_ned == (north, east, 0.0) and session.auv_start_ned == (north, east, down)
        assert "boots on the surface" in text and f"depth {down:.2f} m" in text
    assert session.pair.auv.returncode == 0 and session.pair.asv.returncode == 0
    assert session.bridge.poll(0.0) == 0  # bridge closed with the session


def test_session_with_builtin_physics_and_a_binary_that_exits(tmp_path: Path) -> None:
    session = start_ardupilot(fake_sitl_dir(tmp_path / "ap", mode="exit_soon"), load_scenario("bop"),
                              workdir=tmp_path / "run", options=PairOptions(ready_timeout_s=10.0))
    with session:
        assert session.bridge is None and "model vectored" in session.describe()
        assert "boots on the surface" in session.describe()  # the vectored model starts at its home
        assert session.auv_boot_ned == (*load_scenario("bop").auv.start_ned[:2], 0.0)
        with pytest.raises(SitlLaunchError, match="exited with code 5"):
            session.serve(duration_s=10.0, poll_s=0.05)


def test_a_wrong_folder_fails_before_anything_starts(tmp_path: Path) -> None:
    with pytest.raises(SitlLaunchError, match="does not exist"):
        start_ardupilot(tmp_path / "missing", load_scenario("bop"), physics=Physics.JSON)


# ----------------------------------------------------------------------------- the command


def test_coralguide_sitl_ardupilot_runs_the_pair_and_stops(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from coralguide.cli import main

    code = main(["sitl", "tank", "--ardupilot", str(fake_sitl_dir(tmp_path / "ap")), "--duration", "1"])
    out = capsys.readouterr().out
    assert code == 0
    assert "ardusub -I 0, sysid 1" in out and "ardurover -I 1, sysid 2" in out


def test_coralguide_sitl_ardupilot_reports_a_binary_that_exits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from coralguide.cli import main

    code = main(["sitl", "tank", "--ardupilot", str(fake_sitl_dir(tmp_path / "ap", mode="exit_soon")), "--duration", "10"])
    err = capsys.readouterr().err
    assert code == 2 and "exited with code 5" in err and "Traceback" not in err
