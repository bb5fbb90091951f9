"""``coralguide run``, ``demo``, ``tui`` and ``upload``: their options and what they do.

``coralguide/cli.py`` (the composition root) registers these parsers and, for ``demo``,
hands in the function that starts the built-in simulator, which ``mission`` never imports.
Exit codes: 0 the mission completed (demo: and no collision, no tether over-stretch), 1 it
did not, 2 bad input.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from coralguide.cli_parsers import add_asv_vehicle_option
from coralguide.vehicles import VEHICLES

# Only argparse at import time: `coralguide plan` builds these parsers too and must stay light.
if TYPE_CHECKING:
    from hardware.signing import SigningKey
    from mission.executor.options import ExecutorOptions
    from mission.flight import FlightOutcome

EXIT_OK, EXIT_INCOMPLETE, EXIT_BAD_INPUT = 0, 1, 2


def _common_flight_options(p: argparse.ArgumentParser, *, yes: bool = True) -> None:
    p.add_argument("--rate", type=float, default=10.0, metavar="HZ", help="setpoint rate in vehicle time, 1-50 Hz (default 10)")
    if yes:
        p.add_argument("--yes", action="store_true",
                       help="confirm everything but a disputed registration (CI): no prompts; a hold nobody resumes aborts after "
                            "30 s; after the mission both hold --hold-s, then are released; Ctrl-C aborts and disarms")
    p.add_argument("--gcs-sysid", type=int, default=255, help="our MAVLink system id, as MAV_GCS_SYSID / SYSID_MYGCS expect (default 255)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink2 signing key file (32 bytes or 64 hex digits): set up on both, required of both")
    p.add_argument("--signing-passphrase", metavar="TEXT", help="MAVLink2 signing key as SHA-256 of a passphrase (as MAVProxy)")
    p.add_argument("--boat-guidance", choices=("velocity", "position"), default="velocity",
                   help="fly the boat by heading and speed with position feedback (default) or by streamed positions")
    p.add_argument("--boat-hold", choices=("LOITER", "HOLD"), default="LOITER",
                   help="the boat's hold mode: LOITER keeps station (default), HOLD stops the motors and drifts")
    p.add_argument("--link-rate", type=float, metavar="BAUD",
                   help="the links' radio rate (e.g. 57600): telemetry intervals are lowered to fit it (default: probed when packets are lost)")
    p.add_argument("--current-reserve", type=float, metavar="M_S",
                   help="keep speed in hand for a water current up to M_S m/s: the plan's clock runs slower so that neither "
                        "vehicle needs more than its max_speed through the water (default 0; demo: its --current)")
    p.add_argument("--no-log", action="store_true", help="do not write a run log")
    p.add_argument("--foxglove", nargs="?", const="", metavar="HOST:PORT",
                   help="also serve the run live to the Foxglove app over WebSocket (default 127.0.0.1:8765)")


def _mission_end_options(p: argparse.ArgumentParser) -> None:
    """Registration and what happens after the mission: ``run`` and ``tui`` alike."""
    p.add_argument("--auv-registration", default="start", metavar="start|origin|N,E|ugps",
                   help="where the ROV is now: at its plan start (default) or at plan N,E metres (both once it is at rest), "
                        "by its EKF origin, or by its UGPS fixes (needs --ugps)")
    p.add_argument("--ugps", metavar="URL", help="the Water Linked UGPS topside, http://HOST[:PORT] (its default 192.168.2.94): "
                   "the ROV's USBL fixes register it (--auv-registration ugps) and keep its map on them in flight")
    p.add_argument("--accept-registration", action="store_true",
                   help="fly on a start/N,E registration that disagrees with the ROV's EKF origin's map by more than 1 m "
                        "(the operator's call; --yes alone does not accept it)")
    p.add_argument("--on-done", choices=("hold", "disarm", "release"), default="hold",
                   help="after the mission: hold both at their goals until released (default; with --yes for --hold-s), "
                        "disarm both, or release them at once (hold modes, then their own failsafes: said before leaving)")
    p.add_argument("--hold-s", type=float, default=60.0, metavar="S",
                   help="with --yes and --on-done hold: seconds of vehicle time both hold at their goals before release (default 60)")


def _asv_vehicle(args: argparse.Namespace, plan) -> str:
    """The surface platform to fly ``plan`` with: the plan's; ``--asv-vehicle`` may only confirm it."""
    given = getattr(args, "asv_vehicle", None)
    if given is not None and given != plan.asv_vehicle:
        raise ValueError(f"--asv-vehicle {given}: {plan.source} was planned for a {plan.asv_vehicle} in the surface role (its limits); "
                         f"plan it again with `coralguide plan SCENARIO --asv-vehicle {given}`")
    return plan.asv_vehicle


def _connection_options(p: argparse.ArgumentParser, *, required: bool = False) -> None:
    """``--asv``/``--auv`` (a link each) or ``--link`` (one radio carrying both), and the system ids that pick
    the vehicles out of one radio; ``_connections(args)`` reads them (docs/radio.md)."""
    p.add_argument("--asv", metavar="CONN", help="boat: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT or /dev/ttyACM0,115200"
                   + (" (or --link)" if not required else ""))
    p.add_argument("--auv", metavar="CONN", help="ROV, as --asv")
    p.add_argument("--link", metavar="CONN", help="one connection carrying both vehicles (the boat's radio and router, e.g. "
                   "udpin:0.0.0.0:14550): each found by its HEARTBEAT, or named by --asv-sysid/--auv-sysid")
    p.add_argument("--asv-sysid", type=int, metavar="ID", help="with --link: the boat's MAVLink system id (default: found by MAV_TYPE)")
    p.add_argument("--auv-sysid", type=int, metavar="ID", help="with --link: the ROV's MAVLink system id (default: found by MAV_TYPE)")


def _connections(args: argparse.Namespace) -> dict[str, Any]:
    """The ``SessionOptions`` fields of the connection options; ValueError naming the options and the fix."""
    link = getattr(args, "link", None)
    if link and (args.asv or args.auv):
        raise ValueError("--link carries both vehicles: give it alone, or --asv and --auv (one link each)")
    if not link and not (args.asv and args.auv):
        raise ValueError("give --link CONN (one radio carrying both vehicles) or both --asv CONN and --auv CONN")
    if not link and (args.asv_sysid is not None or args.auv_sysid is not None):
        raise ValueError("--asv-sysid/--auv-sysid pick the vehicles out of one radio: use them with --link")
    if link:
        return {"link": link, "asv_sysid": args.asv_sysid, "auv_sysid": args.auv_sysid}
    return {"asv": args.asv, "auv": args.auv}


def add_parsers(sub: Any, *, demo_available: bool = True) -> None:
    """Register ``run``, ``demo`` and ``upload`` on an argparse subparsers object."""
    p = sub.add_parser("run", help="fly a plan on both vehicles in GUIDED, synchronized, with the tether watched")
    p.add_argument("plan", nargs="?", help="plan file (JSON) from `coralguide plan` (not with --resume)")
    _connection_options(p)
    p.add_argument("--resume", metavar="RUN.mcap", help="finish the mission of this run log (its executor was killed): reattach, "
                   "re-register the ROV from the log, replan from where both are, fly the rest")
    p.add_argument("--log", metavar="FILE.mcap", help="write the run log here (default runs/<UTC time>-<scenario>.mcap)")
    _mission_end_options(p)
    p.add_argument("--apply-params", action="store_true", help="set the failsafe/speed parameters preflight suggests")
    p.add_argument("--force-arm", action="store_true", help="arm even when the pre-arm checks fail (the operator's call)")
    p.add_argument("--dvl", metavar="HOST:PORT", help="the ROV's Water Linked A50 (e.g. 192.168.2.95:16171): an independent dead reckoning to check its autopilot by")
    _common_flight_options(p)
    add_asv_vehicle_option(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("tui", help="the operator's console (textual): watch and control a mission, or replay a run log")
    p.add_argument("plan", nargs="?", help="plan file (JSON) from `coralguide plan` (not with --replay)")
    _connection_options(p)
    p.add_argument("--replay", metavar="RUN.mcap", help="play a recorded run log in the console instead (no vehicles)")
    p.add_argument("--speed", type=float, default=1.0, metavar="K", help="with --replay: K times the recorded pace (default 1)")
    p.add_argument("--log", metavar="FILE.mcap", help="write the run log here (default runs/<UTC time>-<scenario>.mcap)")
    _mission_end_options(p)
    p.add_argument("--apply-params", action="store_true", help="set the failsafe/speed parameters preflight suggests")
    p.add_argument("--force-arm", action="store_true", help="arm even when the pre-arm checks fail (the operator's call)")
    _common_flight_options(p, yes=False)
    add_asv_vehicle_option(p)
    p.set_defaults(func=cmd_tui)

    p = sub.add_parser("upload", help="upload each vehicle's part of a plan as its own AUTO mission (MAVSDK); not synchronized")
    p.add_argument("plan", help="plan file (JSON)")
    _connection_options(p)
    p.add_argument("--gcs-sysid", type=int, default=255, help="our MAVLink system id (default 255)")
    p.set_defaults(func=cmd_upload)


def add_demo_parser(sub: Any, start_simulator: Callable[..., Any]) -> None:
    p = sub.add_parser("demo", help="plan a scenario and fly it headless on the built-in simulator; prints the deviation table")
    p.add_argument("scenario", nargs="?", default="bop", help="built-in scenario or .toml file (default bop)")
    p.add_argument("--first", choices=VEHICLES, help="vehicle planned first (default: the scenario's)")
    p.add_argument("--seed", type=int, help="randomise starts and goals, as `coralguide plan --seed`")
    p.add_argument("--speedup", type=float, default=10.0, help="simulated seconds per wall second (default 10)")
    p.add_argument("--clock", choices=("wall", "virtual"), default="wall",
                   help="wall (default): the simulator in a process of its own at --speedup, over loopback sockets; virtual: "
                        "simulator and executor on one deterministic clock, as fast as the CPU goes (a sweep's replay)")
    p.add_argument("--current", metavar="N,E,D", help="uniform water current, m/s (default none)")
    p.add_argument("--current-variation", metavar="STD,TIME", help="let the current wander: standard deviation m/s, correlation time s")
    p.add_argument("--sim-seed", type=int, default=0, help="seed of the simulator's sensor noise and current variation (default 0)")
    p.add_argument("--estimation-error", choices=("off", "realistic", "poor", "rtk"), default="off",
                   help="how the simulated autopilots' estimates err (default off: they report the truth)")
    p.add_argument("--sea-state", type=float, default=0.0, metavar="N", help="WMO sea state 0-6 of the waves the boat rides (default 0)")
    p.add_argument("--link", metavar="SPEC", help="both simulated links impaired, as `coralguide sitl --link` (e.g. loss=0.05,delay=0.05)")
    p.add_argument("--uncertainty", metavar="SPEC", help="plan with this uncertainty budget, as `coralguide plan --uncertainty` "
                   "(e.g. realistic, or asv=0.7,auv=0.2,k=2); the executor holds when a vehicle's live uncertainty exceeds it")
    p.add_argument("--fault-at", metavar="NAME@SHARE", help="a fault of a sweep's list (e.g. leak@0.4) when the plan is SHARE through (a sweep's replay)")
    p.add_argument("--ugps", dest="sim_ugps", action="store_true",
                   help="the simulator serves the Water Linked Underwater GPS (over HTTP, or in memory with --clock virtual): the ROV "
                        "registered by its fixes and its map kept on them, as run --ugps URL --auv-registration ugps")
    p.add_argument("--stop-at-hold", action="store_true",
                   help="end the flight as a sweep's run ends (a row's replay): at a hold before the plan's end, at once "
                        "(nobody is there to resume), or past the sweep's time bound")
    p.add_argument("--log", metavar="FILE.mcap", help="write the run log here (default runs/<UTC time>-<scenario>.mcap)")
    p.add_argument("--tui", action="store_true", help="watch and control the flight in the operator's console (keys; no --yes)")
    _common_flight_options(p)
    add_asv_vehicle_option(p)
    p.set_defaults(func=lambda args: cmd_demo(args, start_simulator))


def _signing_key(args: argparse.Namespace) -> "SigningKey | None":
    from hardware.signing import SigningKey, SigningKeyError

    if getattr(args, "signing_key", None) and getattr(args, "signing_passphrase", None):
        raise SigningKeyError("give --signing-key or --signing-passphrase, not both")
    if getattr(args, "signing_key", None):
        return SigningKey.from_file(args.signing_key)
    if getattr(args, "signing_passphrase", None):
        return SigningKey.from_passphrase(args.signing_passphrase)
    return None


def _link_rate(args: argparse.Namespace) -> float | None:
    rate = getattr(args, "link_rate", None)
    if rate is not None and rate <= 0:
        raise ValueError(f"--link-rate {rate:g}: the radio's baud rate, e.g. 57600")
    return rate


def _executor_options(args: argparse.Namespace, *, registration: str, on_done: str, apply_params: bool = False,
                      force_arm: bool = False, unattended: bool = False, current_reserve: float | None = None,
                      done_hold_s: float | None = None, ugps_served: bool = False) -> "ExecutorOptions":
    """``ugps_served``: the simulator serves the UGPS (demo --ugps), no --ugps URL to check."""
    from mission.executor.guidance import BoatGuidanceOptions
    from mission.executor.options import ExecutorOptions
    from mission.executor.preflight import PreflightOptions

    ugps = getattr(args, "ugps", None)
    if ugps:
        from hardware.ugps import normalize_url

        normalize_url(ugps)  # a bad URL is bad input, said before anything connects
    elif registration == "ugps" and not ugps_served:
        raise ValueError("--auv-registration ugps needs --ugps http://HOST[:PORT] (the UGPS topside; Water Linked's default 192.168.2.94)")
    preflight = PreflightOptions(auv_registration=registration, gcs_system_id=args.gcs_sysid, apply_param_suggestions=apply_params)
    return ExecutorOptions(rate_hz=args.rate, preflight=preflight, boat=BoatGuidanceOptions(mode=args.boat_guidance),
                           force_arm=force_arm, on_done=on_done, unattended_hold_s=30.0 if unattended else None, done_hold_s=done_hold_s,
                           current_reserve_m_s=current_reserve if current_reserve is not None else (args.current_reserve or 0.0))


def _report(outcome: "FlightOutcome", out: Callable[[str], None]) -> None:
    r = outcome.result
    out(f"mission {r.state.value}: {r.reason}")
    if r.release:
        out(r.release)
    if r.failsafes:
        out("failsafes: " + "; ".join(dict.fromkeys(r.failsafes)))
    out(f"replans (RFRQ): {r.replans}")
    refused = {v: {k: n for k, n in c.items() if k != "accepted"} for v, c in outcome.executor.envelope.counts().items()}
    if any(refused.values()):
        out("setpoints refused by the envelope: " + "; ".join(f"{v} {sum(c.values())} ({dict(c)})" for v, c in refused.items() if c))
    for vehicle, adapter in outcome.executor.adapters.items():
        link = adapter.link.stats_snapshot()
        if link.screened or link.bad_frames or link.unsigned_rejected:
            out(f"{vehicle}: inbound dropped: {link.bad_frames} bad frames ({link.unsigned_rejected} unsigned or badly signed), "
                f"screened {dict(link.screened or {})}")


def _log_target(args: argparse.Namespace, scenario: str) -> "Path | None":
    if args.no_log:
        return None
    if args.log:
        path = Path(args.log)
        path.parent.mkdir(parents=True, exist_ok=True)
        return path
    from logs.paths import default_run_path

    return default_run_path(scenario or None)


def _live_server(args: argparse.Namespace):
    if args.foxglove is None:
        return None
    from logs.live import LiveServer, parse_endpoint

    host, port = parse_endpoint(args.foxglove)
    if host in ("0.0.0.0", "::"):
        print(f"warning: --foxglove {host}:{port} serves the run to every network interface", file=sys.stderr)
    server = LiveServer(host, port)
    print(f"live view for Foxglove: ws://{host}:{server.port}")
    return server


def cmd_run(args: argparse.Namespace) -> int:
    from coralguide.planfile import load_plan
    from hardware.signing import SigningKeyError
    from mission.flight import fly
    from mission.session import SessionOptions

    prepare, log_metadata, registration = None, {}, args.auv_registration
    try:
        if args.resume:
            from mission.executor.resume import ResumePoint, describe, reattach

            if args.plan:
                raise ValueError("--resume takes the plan from the run log: give no plan file")
            point = ResumePoint.from_log(args.resume)
            if not (args.link or args.asv or args.auv):  # the log's connections: its one radio, or a link each
                args.link = point.endpoints.get("radio")
                args.asv, args.auv = (None, None) if args.link else (point.endpoints.get("asv"), point.endpoints.get("auv"))
            print(describe(point))
            plan, prepare, registration = point.plan, reattach(point), "keep"
            log_metadata = {"resumed_from": str(args.resume), "resumed_plan_id": point.plan_id}
        elif not args.plan:
            raise ValueError("give the plan file to fly, or --resume RUN.mcap")
        if not args.resume:
            plan = load_plan(args.plan)
        options = _executor_options(args, registration=registration, on_done=args.on_done, apply_params=args.apply_params,
                                    force_arm=args.force_arm, unattended=args.yes, done_hold_s=args.hold_s if args.yes else None)
        session = SessionOptions(**_connections(args), gcs_system_id=args.gcs_sysid, signing_key=_signing_key(args),
                                 boat_hold_mode=args.boat_hold, dvl=args.dvl, ugps=args.ugps, link_rate_baud=_link_rate(args),
                                 asv_vehicle=_asv_vehicle(args, plan))
    except (ValueError, SigningKeyError) as exc:
        print(f"coralguide run: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    log_path = _log_target(args, plan.scenario)
    if log_path is not None:
        print(f"run log: {log_path}")
    live = _live_server(args)
    try:
        outcome = fly(plan, session, options, yes=args.yes, log_path=log_path, live=live, prepare=prepare, log_metadata=log_metadata,
                      warn=lambda text: print(f"warning: {text}", file=sys.stderr), accept_registration=args.accept_registration)
    finally:
        if live is not None:
            live.close()
    _report(outcome, print)
    if log_path is not None:
        print(f"run log: {log_path} (coralguide analyze {log_path})")
    return EXIT_OK if outcome.result.completed else EXIT_INCOMPLETE


def cmd_tui(args: argparse.Namespace) -> int:
    """The console on live vehicles, or (``--replay``) on a recorded run."""
    if args.replay:
        if args.plan or args.asv or args.auv or args.link:
            print("coralguide tui: error: --replay plays a run log alone: give no plan, --asv, --auv or --link with it", file=sys.stderr)
            return EXIT_BAD_INPUT
        if not args.speed > 0:
            print(f"coralguide tui: error: --speed {args.speed:g}: must be positive (1 = as recorded)", file=sys.stderr)
            return EXIT_BAD_INPUT
        from mission.tui.run import run_replay

        return run_replay(args.replay, speed=args.speed)
    if not (args.plan and (args.link or (args.asv and args.auv))):
        print("coralguide tui: error: give a plan file and --link CONN, or --asv CONN and --auv CONN (or --replay RUN.mcap)", file=sys.stderr)
        return EXIT_BAD_INPUT
    from coralguide.planfile import load_plan
    from hardware.signing import SigningKeyError
    from mission.session import SessionOptions
    from mission.tui.run import run_live

    plan = load_plan(args.plan)
    try:
        options = _executor_options(args, registration=args.auv_registration, on_done=args.on_done,
                                    apply_params=args.apply_params, force_arm=args.force_arm)
        session = SessionOptions(**_connections(args), gcs_system_id=args.gcs_sysid, signing_key=_signing_key(args),
                                 boat_hold_mode=args.boat_hold, link_rate_baud=_link_rate(args), ugps=args.ugps,
                                 asv_vehicle=_asv_vehicle(args, plan))
    except (ValueError, SigningKeyError) as exc:
        print(f"coralguide tui: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    log_path = _log_target(args, plan.scenario)
    live = _live_server(args)
    try:
        outcome = run_live(plan, session, options, log_path=log_path, live=live,
                           warn=lambda text: print(f"warning: {text}", file=sys.stderr))
    finally:
        if live is not None:
            live.close()
    if outcome is None:
        print("no mission flown (the console closed before preflight)")
        return EXIT_INCOMPLETE
    _report(outcome, print)
    if log_path is not None:
        print(f"run log: {log_path} (coralguide analyze {log_path}; coralguide tui --replay {log_path})")
    return EXIT_OK if outcome.result.completed else EXIT_INCOMPLETE


def cmd_upload(args: argparse.Namespace) -> int:
    from coralguide.planfile import load_plan
    from mission.upload import WARNING, UploadError, upload

    from mission.upload import SYSTEM_IDS

    try:
        connections = _connections(args)
    except ValueError as exc:
        print(f"coralguide upload: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    plan = load_plan(args.plan)
    print(f"warning: {WARNING}", file=sys.stderr)
    link = connections.get("link")
    ids = {**SYSTEM_IDS, **{v: connections[f"{v}_sysid"] for v in VEHICLES if connections.get(f"{v}_sysid") is not None}}
    try:
        reports = upload(plan, {"asv": link or connections["asv"], "auv": link or connections["auv"]}, system_ids=ids,
                         gcs_system_id=args.gcs_sysid)
    except UploadError as exc:
        print(f"coralguide upload: error: {exc}", file=sys.stderr)
        return EXIT_INCOMPLETE
    for report in reports:
        print(f"{report.vehicle} (system {report.system_id}): {report.items} mission items uploaded")
    return EXIT_OK


def _analysis(log_path: Path) -> dict:
    """What `coralguide analyze --json` gives for the run just flown (Table II and more)."""
    from logs.analysis import analyze
    from logs.rundata import load_mcap

    return analyze(load_mcap(log_path)).summary


def _format(summary: dict) -> str:
    from logs.report import format_report

    return format_report(summary)


def cmd_demo(args: argparse.Namespace, start_simulator: Callable[..., Any]) -> int:
    """Plan, start the simulator (a child process, or with ``--clock virtual`` a thread of the
    flight), fly headless, print Table II."""
    from coralguide.planfile import parse_plan, save_plan
    from hardware.timebase import WALL
    from hardware.virtual_time import VirtualTimebase
    from mission.events import EventBus
    from coralguide.planner import PlannerOptions, plan as make_plan
    from coralguide.scenario import load_scenario, randomized
    from mission.flight import fly
    from mission.session import SessionOptions

    try:
        from coralguide.cli_parsers import parse_current, parse_variation
        current = parse_current(args.current)

        variation = parse_variation(args.current_variation)
        if args.speedup <= 0:
            raise ValueError(f"--speedup {args.speedup:g}: must be positive (the executor follows the vehicles' clock)")
        from mission.sweep.world import FaultTrigger, WorldOptions, parse_fault_at

        from coralguide.uncertainty import budget_of_option

        world = WorldOptions(estimation_error=args.estimation_error, sea_state=args.sea_state, link=args.link or "")
        budget = budget_of_option(args.uncertainty)
        fault = parse_fault_at(args.fault_at)
        virtual = getattr(args, "clock", "wall") == "virtual"
        if virtual and args.tui:
            raise ValueError("--tui: the console runs on the wall clock; use --clock wall (the default)")
        if args.stop_at_hold and args.tui:
            raise ValueError("--stop-at-hold: in the console the operator answers a hold; leave out --tui")
        reserve = args.current_reserve
        if reserve is None:  # the demo knows its water: the current, and twice how far it wanders
            reserve = (math.hypot(*current[:2]) if current else 0.0) + (2.0 * variation[0] if variation else 0.0)
        ugps = bool(getattr(args, "sim_ugps", False))
        options = _executor_options(args, registration="ugps" if ugps else "origin", on_done="disarm",
                                    unattended=not args.tui,  # in the console the operator resumes holds
                                    current_reserve=reserve, ugps_served=ugps)
        link_rate = _link_rate(args)
    except ValueError as exc:
        print(f"coralguide demo: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    scenario = load_scenario(args.scenario, asv_vehicle=args.asv_vehicle)
    if args.seed is not None:
        scenario = randomized(scenario, args.seed, budget=budget)
    result = make_plan(scenario, PlannerOptions(first_vehicle=args.first, uncertainty=budget))
    log_path = _log_target(args, scenario.name)
    plan_path = (log_path.with_suffix(".plan.json") if log_path is not None
                 else Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{scenario.name}.plan.json")
    plan_path.parent.mkdir(parents=True, exist_ok=True)
    save_plan(result.plan, plan_path)
    plan = parse_plan(result.plan, str(plan_path))
    print(f"planned '{scenario.name}', {plan.first_vehicle.upper()} first: {plan.t_s[-1]:.1f} s, "
          f"{len(plan.waypoint_t_s)} synchronized waypoints -> {plan_path}")
    config = {"speedup": 1.0 if virtual else args.speedup, "current_ned": current, "current_variation": variation, "seed": args.sim_seed,
              **world.simulator_config()}
    if scenario.asv_vehicle != "blueboat":  # the simulator loads the scenario itself: tell it the platform
        config["asv_vehicle"] = scenario.asv_vehicle
    timebase = VirtualTimebase() if virtual else WALL
    pace = "in virtual time" if virtual else f"at {args.speedup:g}x"

    def flight():
        with start_simulator(args.scenario, args.seed, config, timebase=timebase, **({"ugps": True} if ugps else {})) as sim:
            endpoints = sim.endpoints
            surface = "surface BlueROV2" if scenario.asv_vehicle == "bluerov2" else "boat"
            print(f"simulator {pace}: {surface} {endpoints.asv}, ROV {endpoints.auv}" + (f", current {current} m/s" if current else "")
                  + (f", UGPS {endpoints.ugps_url}" if ugps else ""))
            dvl = f"{endpoints.dvl[0]}:{endpoints.dvl[1]}" if endpoints.dvl else None
            session = SessionOptions(asv=endpoints.asv, auv=endpoints.auv, gcs_system_id=args.gcs_sysid, boat_hold_mode=args.boat_hold,
                                     dvl=dvl, link_rate_baud=link_rate, asv_vehicle=plan.asv_vehicle,
                                     ugps=endpoints.ugps_url if ugps else None)
            if log_path is not None:
                print(f"run log: {log_path}")
            live = _live_server(args)
            metadata = {"simulator": f"built-in, {'virtual time' if virtual else f'speed-up {args.speedup:g}'}", "current_ned": str(current)}
            warn = lambda text: print(f"warning: {text}", file=sys.stderr)  # noqa: E731
            try:
                if args.tui:
                    from mission.tui.run import run_live

                    outcome = run_live(plan, session, options, log_path=log_path, log_metadata=metadata, live=live, warn=warn,
                                       title=f"CoralGuide console - demo '{scenario.name}' on the built-in simulator")
                else:
                    bus = EventBus(timebase=timebase)
                    watch = None
                    if args.stop_at_hold:  # as the sweep's runs end (mission.sweep.watchdog), so that its replay is the run
                        from mission.sweep.watchdog import UnattendedWatchdog, plan_seconds, run_bound_s

                        watch = UnattendedWatchdog(run_bound_s(plan_seconds(plan, reserve), virtual=virtual, speedup=args.speedup), timebase)
                        bus.subscribe("sweep", on_snapshot=watch.on_snapshot, on_event=watch.on_event, maxlen=1000)
                    if fault is not None:
                        print(f"fault: {fault.describe()}")
                        bus.subscribe("fault", on_snapshot=FaultTrigger(fault, sim.inject).on_snapshot, maxlen=1000)
                    outcome = fly(plan, session, options, yes=True, log_path=log_path, live=live, log_metadata=metadata, warn=warn,
                                  bus=bus, timebase=timebase, ugps_transport=getattr(sim, "ugps_transport", None) if ugps else None,
                                  on_executor=(lambda executor, _session: watch.start(executor)) if watch is not None else None,
                                  **({"transport_factory": sim.transport_factory} if sim.transport_factory else {}))
                    if watch is not None:
                        watch.finish()
                        if watch.why is not None:
                            print(f"ended as a sweep's run ends: {watch.why[0]} ({watch.why[1]})")
            finally:
                if live is not None:
                    live.close()
        return outcome, sim

    outcome, sim = timebase.run(flight)
    if outcome is None:
        print("no mission flown (the console closed before preflight)")
        return EXIT_INCOMPLETE
    summary = sim.summary or {}
    _report(outcome, print)
    tether_ok = True
    before_arming = 0  # contacts before either vehicle first armed (drifting while it booted)
    if log_path is not None:
        analysis = _analysis(log_path)
        print(_format(analysis))
        print(f"run log: {log_path} (coralguide analyze {log_path} --plot DIR draws it)")
        ratio = analysis["sources"].get("truth", {}).get("tether", {}).get("ratio_max")
        tether_ok = ratio is not None and ratio <= 1.0
        before_arming = len((analysis.get("contacts") or {}).get("before_arming") or [])
    else:
        print("no run log (--no-log): no deviation table")
    if summary.get("contacts_before_arming") is not None:  # the simulator's own count: no STATUSTEXT it lost on a lossy link
        before_arming = int(summary["contacts_before_arming"])
    contacts = int(summary.get("collisions", 0) + summary.get("seabed_contacts", 0))
    snags = int(summary.get("tether_snags", 0))
    print(f"simulator: {summary.get('sim_s', float('nan')):.0f} s simulated, collisions {contacts}, tether snags {snags}"
          + (f" ({before_arming} of these before arming: not the mission's)" if before_arming else ""))
    ok = outcome.result.completed and contacts + snags - before_arming == 0 and tether_ok
    return EXIT_OK if ok else EXIT_INCOMPLETE
