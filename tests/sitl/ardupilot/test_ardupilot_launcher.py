"""ArduPilot SITL launcher without ArduPilot: discovery, command lines, parameter files, ports,
and runs of the pair against small fake binaries that behave like SITL on its sockets."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import pymap3d
import pytest

from coralguide.geodesy import GeoPoint
from coralguide.scenario import load_scenario
from sitl.ardupilot.launcher import (
    ArduPilotPair,
    PairOptions,
    SitlHome,
    SitlInstanceSpec,
    SitlLaunchError,
    SitlPorts,
    build_command,
    documented_ports,
    find_binaries,
    free_ports,
    home_for_start,
)
from sitl.ardupilot.params import BlueBoatParams, BlueRov2Params, Physics, write_param_file

from fake_sitl import argv_of, bindable, fake_sitl_dir, flag_value

pytestmark = pytest.mark.timeout(30)


# ----------------------------------------------------------------------------- discovery


@pytest.mark.parametrize("sub", ["", "bin", "build/sitl/bin"])
def test_binaries_are_found_where_waf_puts_them(tmp_path: Path, sub: str) -> None:
    fake_sitl_dir(tmp_path, sub=sub)
    found = find_binaries(tmp_path)
    assert found.ardusub == (tmp_path / sub / "ardusub").resolve()
    assert found.ardurover == (tmp_path / sub / "ardurover").resolve()


def test_a_missing_binary_is_named_with_the_folder_and_the_paths_tried(tmp_path: Path) -> None:
    (tmp_path / "bin").mkdir()
    sub = tmp_path / "bin" / "ardusub"
    sub.write_text("#!/bin/sh\n")
    sub.chmod(0o755)
    with pytest.raises(SitlLaunchError) as err:
        find_binaries(tmp_path)
    text = str(err.value)
    assert "ardurover" in text and str(tmp_path) in text
    assert str(tmp_path / "build" / "sitl" / "bin" / "ardurover") in text and "waf" in text


def test_a_binary_that_is_not_executable_is_reported(tmp_path: Path) -> None:
    fake_sitl_dir(tmp_path)
    (tmp_path / "ardurover").chmod(0o644)
    with pytest.raises(SitlLaunchError, match="not an executable"):
        find_binaries(tmp_path)


def test_a_folder_that_does_not_exist_is_reported(tmp_path: Path) -> None:
    with pytest.raises(SitlLaunchError, match="does not exist"):
        find_binaries(tmp_path / "nowhere")


# ----------------------------------------------------------------------------- command lines


def _spec(model: str, **kw: object) -> SitlInstanceSpec:
    base = dict(
        binary=Path("/opt/ap/ardusub"), instance=1, model=model,
        home=SitlHome(56.55, 2.25, 0.0, 270.0), defaults=(Path("/w/a.parm"), Path("/w/b.parm")),
        ports=SitlPorts(40000, 40100, 40200), speedup=5.0,
    )
    base.update(kw)
    return SitlInstanceSpec(**base)  # type: ignore[arg-type]


def test_command_for_the_builtin_model() -> None:
    argv = build_command(_spec("vectored"))
    assert argv == [
        "/opt/ap/ardusub", "-I", "1", "--base-port", "40000", "--rc-in-port", "40100",
        "--model", "vectored", "--speedup", "5", "--home", "56.550000000,2.250000000,0.000,270.00",
        "--uartA", "tcp:0", "--defaults", "/w/a.parm,/w/b.parm", "-w",
    ]


def test_command_for_json_physics_names_the_physics_port_after_the_instance() -> None:
    argv = build_command(_spec("JSON:127.0.0.1", wipe_eeprom=False, defaults=()))
    assert flag_value(argv, "--model") == "JSON:127.0.0.1"
    assert flag_value(argv, "--sim-port-out") == "40200"
    # -I shifts only ports still at their defaults: the explicit ones must come after it
    assert argv.index("-I") < min(argv.index(f) for f in ("--base-port", "--rc-in-port", "--sim-port-out"))
    assert "-w" not in argv and "--defaults" not in argv


def test_command_refuses_nonsense() -> None:
    with pytest.raises(ValueError):
        build_command(_spec("vectored", speedup=0.0))
    with pytest.raises(ValueError):
        build_command(_spec("vectored", instance=-1))


# ----------------------------------------------------------------------------- parameters


def test_bluerov2_parameters() -> None:
    values = BlueRov2Params().values()
    assert values["FRAME_CONFIG"] == 1  # vectored
    assert values["SYSID_THISMAV"] == values["MAV_SYSID"] == 1
    assert values["SYSID_MYGCS"] == values["MAV_GCS_SYSID"] == 255
    assert values["INS_ACCSCAL_X"] == 1.001 and values["COMPASS_OFS_Z"] == -18
    heavy = BlueRov2Params(sysid=7, frame_config=2, fs_gcs_enable=0, extra={"PILOT_SPEED_UP": 100}).values()
    assert (heavy["FRAME_CONFIG"], heavy["MAV_SYSID"], heavy["FS_GCS_ENABLE"], heavy["PILOT_SPEED_UP"]) == (2, 7, 0, 100)
    with pytest.raises(ValueError):
        BlueRov2Params(sysid=0).values()


def test_bluerov2_depth_sensor_reads_sitls_sea_water_with_a_bar30s_noise() -> None:
    for physics in Physics:
        values = BlueRov2Params().values(physics)
        # SITL's water is 1024 kg/m^3; ArduSub divides by 9800 Pa/m * BARO_SPEC_GRAV
        assert 1024 * 9.80665 / (9800 * values["BARO_SPEC_GRAV"]) == pytest.approx(1.0, abs=1e-3)
        # uniform +-a has a standard deviation of a / sqrt(3): the built-in simulator's 2 mm Bar30
        assert values["SIM_BARO_RND"] == values["SIM_BAR2_RND"]
        assert values["SIM_BARO_RND"] / math.sqrt(3) == pytest.approx(20.0 / (1000 * 9.80665), rel=0.01)
    # one physics frame per ArduSub loop, with JSON physics only (the built-in models keep SITL's rate)
    assert BlueRov2Params().values(Physics.JSON)["SIM_RATE_HZ"] == 400
    assert "SIM_RATE_HZ" not in BlueRov2Params().values(Physics.BUILTIN)


def test_blueboat_parameters_skid_steer_with_json_physics_only() -> None:
    json_values = BlueBoatParams().values(Physics.JSON)
    assert json_values["FRAME_CLASS"] == 2
    assert (json_values["SERVO1_FUNCTION"], json_values["SERVO3_FUNCTION"]) == (73, 74)
    assert json_values["SYSID_THISMAV"] == json_values["MAV_SYSID"] == 2
    assert json_values["SERVO1_TRIM"] == json_values["SERVO3_TRIM"] == 1500
    builtin = BlueBoatParams().values(Physics.BUILTIN)
    assert "SERVO1_FUNCTION" not in builtin and builtin["FRAME_CLASS"] == 2
    assert BlueBoatParams(skid_steering=True).values(Physics.BUILTIN)["SERVO3_FUNCTION"] == 74
    with pytest.raises(ValueError):
        BlueBoatParams(gcs_sysid=256).values()


def test_blueboat_speed_and_steering_tuning_fit_the_hull_being_driven() -> None:
    from sitl.physics.boat_control import BoatControlParams

    hull = BoatControlParams()  # what the built-in simulator's ArduRover uses on this project's hull
    ours = BlueBoatParams().values(Physics.JSON)
    assert (ours["CRUISE_SPEED"], ours["CRUISE_THROTTLE"]) == (hull.cruise_speed_m_s, round(100 * hull.cruise_throttle))
    assert ours["ATC_STR_RAT_FF"] == hull.steer_rate_ff
    assert ours["ATC_STR_RAT_MAX"] == pytest.approx(math.degrees(hull.steer_rate_max_rad_s))
    assert ours["SIM_RATE_HZ"] == 400
    # ArduPilot's motorboat: (pwm - 1500) * 0.1 N against 0.5 v^2 N, i.e. 10 * sqrt(throttle) m/s
    motorboat = BlueBoatParams().values(Physics.BUILTIN)
    assert 10 * math.sqrt(motorboat["CRUISE_THROTTLE"] / 100) == pytest.approx(motorboat["CRUISE_SPEED"], rel=0.15)
    assert "SIM_RATE_HZ" not in motorboat
    mine = BlueBoatParams(cruise_speed_m_s=2.0, cruise_throttle_pct=50).values(Physics.JSON)
    assert (mine["CRUISE_SPEED"], mine["CRUISE_THROTTLE"]) == (2.0, 50)


def test_param_file_format(tmp_path: Path) -> None:
    path = write_param_file(tmp_path / "x.parm", {"FRAME_CLASS": 2, "CRUISE_SPEED": 2.5, "INS_ACCOFFS_X": 0.001})
    assert path.read_text() == "FRAME_CLASS 2\nCRUISE_SPEED 2.5\nINS_ACCOFFS_X 0.001\n"
    with pytest.raises(ValueError):
        write_param_file(tmp_path / "y.parm", {"BAD NAME": 1})
    with pytest.raises(ValueError):
        write_param_file(tmp_path / "z.parm", {"A_PARAMETER_NAME_TOO_LONG": 1})
    with pytest.raises(ValueError):
        write_param_file(tmp_path / "w.parm", {"CRUISE_SPEED": math.nan})


# ----------------------------------------------------------------------------- ports and homes


def test_documented_ports_are_ardupilots_instance_layout() -> None:
    assert documented_ports(0) == SitlPorts(5760, 5501, 9002)
    one = documented_ports(1)
    assert one == SitlPorts(5770, 5511, 9012) and (one.serial1_tcp, one.serial2_tcp) == (5772, 5773)
    assert one.mavlink_url() == "tcp:127.0.0.1:5770"


def test_free_ports_are_free() -> None:
    ports = free_ports()
    for port in (ports.serial0_tcp, ports.serial1_tcp, ports.serial2_tcp):
        assert bindable(port, socket.SOCK_STREAM)
    for port in (ports.rc_in_udp, ports.sim_out_udp):
        assert bindable(port, socket.SOCK_DGRAM)


def test_home_is_on_the_surface_above_the_start() -> None:
    origin = GeoPoint(56.55, 2.25, 0.0)
    home = home_for_start(origin, (30.0, -40.0, 7.5), -math.pi / 2)
    n, e, d = pymap3d.geodetic2ned(home.lat_deg, home.lon_deg, home.alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
    assert (n, e) == pytest.approx((30.0, -40.0), abs=1e-3) and abs(d) < 0.01
    assert home.yaw_deg == pytest.approx(270.0)
    assert home.arg().count(",") == 3


# ----------------------------------------------------------------------------- runs with fake binaries


def test_pair_with_builtin_physics_starts_talks_tcp_and_stops(tmp_path: Path) -> None:
    sitl_dir = fake_sitl_dir(tmp_path / "ap")
    scenario = load_scenario("bop")
    pair = ArduPilotPair.from_scenario(sitl_dir, scenario, workdir=tmp_path / "run",
                                       options=PairOptions(speedup=2.0, ready_timeout_s=15.0))
    with pair:
        assert pair.auv.running and pair.asv.running
        for process in pair.processes:
            host, port = process.mavlink_url.removeprefix("tcp:").rsplit(":", 1)
            with socket.create_connection((host, int(port)), timeout=2.0):
                pass
        sub, boat = argv_of(pair.auv.workdir), argv_of(pair.asv.workdir)
        assert (flag_value(sub, "-I"), flag_value(sub, "--model")) == ("0", "vectored")
        assert (flag_value(boat, "-I"), flag_value(boat, "--model")) == ("1", "motorboat")
        assert "--sim-port-out" not in sub and flag_value(sub, "--speedup") == "2"
        assert flag_value(sub, "--base-port") != flag_value(boat, "--base-port")
        sub_params = Path(flag_value(sub, "--defaults").split(",")[-1]).read_text()
        boat_params = Path(flag_value(boat, "--defaults").split(",")[-1]).read_text()
        assert "FRAME_CONFIG 1\n" in sub_params and "SYSID_THISMAV 1\n" in sub_params
        assert "FRAME_CLASS 2\n" in boat_params and "SYSID_THISMAV 2\n" in boat_params
        assert "SERVO1_FUNCTION" not in boat_params  # motorboat: rudder and throttle
        # built-in models start at their home: on the surface above the scenario's start
        lat, lon = (float(x) for x in flag_value(sub, "--home").split(",")[:2])
        n, e, _ = pymap3d.geodetic2ned(lat, lon, 0.0, scenario.origin.lat_deg, scenario.origin.lon_deg, 0.0)
        assert (n, e) == pytest.approx(scenario.auv.start_ned[:2], abs=1e-3)
        assert pair.auv.log_path.read_text().startswith("fake SITL")
    assert pair.auv.returncode == 0 and pair.asv.returncode == 0


def test_a_binary_that_dies_at_boot_is_reported_with_its_log(tmp_path: Path) -> None:
    pair = ArduPilotPair.from_scenario(fake_sitl_dir(tmp_path / "ap", mode="crash"), load_scenario("bop"),
                                       workdir=tmp_path / "run", options=PairOptions(ready_timeout_s=10.0))
    with pytest.raises(SitlLaunchError) as err:
        pair.start()
    assert "exited with code 3" in str(err.value) and "Vehicle model not found" in str(err.value)
    assert pair.auv.returncode is not None and pair.asv.returncode is not None


def test_a_binary_that_ignores_sigterm_is_killed(tmp_path: Path) -> None:
    pair = ArduPilotPair.from_scenario(fake_sitl_dir(tmp_path / "ap", mode="stubborn"), load_scenario("bop"),
                                       workdir=tmp_path / "run", options=PairOptions(ready_timeout_s=10.0, stop_timeout_s=0.3))
    pair.start()
    started = time.monotonic()
    pair.stop()
    assert time.monotonic() - started < 5.0
    assert pair.auv.returncode == -9 and pair.asv.returncode == -9
    pair.stop()  # idempotent
