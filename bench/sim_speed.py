"""How much faster than real time the built-in simulator runs, with everything on.

Both vehicles of a scenario, the tether, the current and full telemetry: one ground
station process per vehicle (as in real use, outside the simulator's process) asks
for every data stream at 10 Hz, sets GUIDED and arms (retrying once a second until
the firmware's start-up lets it), and keeps sending heartbeats (1 Hz), pilot input
(50 Hz) and a moving position target (10 Hz), in wall time; the simulator runs
unpaced. The vehicles must still be armed at the end (ArduSub's 3 s pilot-input
failsafe disarms it if the loop outruns the pilot input). The stations count what
arrives by its MAVLink2 framing and decode only HEARTBEAT: on two cores a station that
decoded every message at 100x real time would take a core from the simulator it measures.

It measures the same run with the models added one at a time: ``baseline`` (the
firmware's start-up, attitude physics, flat sea, no estimation error, no faults),
``+estimation`` (the realistic estimation error), ``+waves`` (sea state 3), ``+faults``
(a battery drain, a weakened thruster and a leak in force all the way), and ``all``.
Each figure is simulated seconds per wall second (a ratio to real time), and per second
of the simulator process's CPU time; the cost of each model is its share of the
baseline's wall time per simulated second. In the same run: ``all`` in process, as a
virtual-time flight has it (the scripted ground station of ``tests/sitl/scripted_gcs.py``
on in-memory pipes, no sockets, no other process), and the world alone (physics, tether
and sensors, no MAVLink, the vehicles idle), each 'all' figure with its ratio to the world
alone. The in-process run also times its parts apart: the world's steps there (the vehicles
flying, their controllers and the curved tether busy) cost about twice the idle world's.

    python bench/sim_speed.py [--scenario bop] [--seconds 120] [--only all]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import multiprocessing as mp
import socket
import sys
import time
from pathlib import Path

from coralguide.vehicles import VEHICLES

TARGET_SPEED = 100.0
FAULTS = ("auv:battery:drain=2x", "auv:thruster:6=0.8", "auv:leak")
VARIANTS = {
    "baseline": {},
    "+estimation": {"estimation_error": "realistic"},
    "+waves": {"sea_state": 3.0},
    "+faults": {"faults": FAULTS},
    "all": {"estimation_error": "realistic", "sea_state": 3.0, "faults": FAULTS},
}


def count_packets(datagram: bytes, sysid: int) -> tuple[int, bool | None]:
    """MAVLink2 packets in ``datagram`` (the simulator sends whole packets per datagram), and
    whether the last HEARTBEAT of ``sysid`` among them says armed (None: none among them)."""
    count, armed, at = 0, None, 0
    while at + 12 <= len(datagram) and datagram[at] == 0xFD:
        length, signed = datagram[at + 1], datagram[at + 2] & 1
        msg_id = int.from_bytes(datagram[at + 7 : at + 10], "little")
        if msg_id == 0 and datagram[at + 5] == sysid:  # HEARTBEAT: base_mode is payload byte 6
            base_mode = datagram[at + 16] if length > 6 else 0
            armed = bool(base_mode & 128)  # MAV_MODE_FLAG_SAFETY_ARMED
        at += 12 + length + (13 if signed else 0)
        count += 1
    return count, armed


def ground_station(vehicle: str, port: int, origin: tuple[float, float, float], stop: mp.Event, counts: mp.Queue) -> None:
    """A minimal GCS in its own process: configure, fly a circle, count what arrives."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    sysid = 1 if vehicle == "auv" else 2
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(("127.0.0.1", port))
    sock.settimeout(0.005)

    class _Out:
        def write(self, data: bytes) -> None:
            try:
                sock.send(data)
            except OSError:
                pass

    mav = mavlink2.MAVLink(_Out(), 255, 190)
    received = 0
    armed = False
    # A ground station's usual rates, in wall time: heartbeat 1 Hz, pilot input 50 Hz
    # (keeps ArduSub's 3 s pilot-input failsafe quiet up to 150x), target 10 Hz.
    next_hb = next_pilot = next_target = next_setup = 0.0
    t0 = time.monotonic()
    while not stop.is_set():
        sock.settimeout(0.005)
        while True:
            try:
                datagram = sock.recv(65535)
            except (TimeoutError, BlockingIOError, ConnectionRefusedError):
                break
            n, seen_armed = count_packets(datagram, sysid)
            received += n
            armed = armed if seen_armed is None else seen_armed
            sock.settimeout(0.0)
        now = time.monotonic()
        if now >= next_hb:
            next_hb = now + 1.0
            mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if now >= next_pilot:
            next_pilot = now + 0.02
            mav.manual_control_send(sysid, 0, 0, 500, 0, 0)
        if not armed and now >= next_setup:  # until the firmware's start-up lets it
            next_setup = now + (0.1 if now - t0 < 2.0 else 0.5)
            mav.request_data_stream_send(sysid, 1, mavlink2.MAV_DATA_STREAM_ALL, 10, 1)
            if vehicle == "auv":
                mav.set_gps_global_origin_send(sysid, int(origin[0] * 1e7), int(origin[1] * 1e7), int(origin[2] * 1000))
            mav.command_long_send(sysid, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 1, 4 if vehicle == "auv" else 15, 0, 0, 0, 0, 0)
            mav.command_long_send(sysid, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 2989, 0, 0, 0, 0, 0)
        if now < next_target:
            continue
        next_target = now + 0.1
        phase = (now - t0) * 0.5
        depth = 4.0 if vehicle == "auv" else 0.0
        mask = 0b0000_1111_1111_1000
        mav.set_position_target_local_ned_send(0, sysid, 1, mavlink2.MAV_FRAME_LOCAL_NED, mask,
                                               5.0 * math.cos(phase), 5.0 * math.sin(phase), depth, 0, 0, 0, 0, 0, 0, 0, 0)
    counts.put((vehicle, received))
    sock.close()


def in_process_speed(scenario_name: str, seconds: float, options: dict) -> dict:
    """``options`` in process, as a virtual-time flight runs it: the scripted ground station on
    in-memory pipes, ticked in turn with the simulator (tests/sitl/scripted_gcs.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "sitl"))
    from scripted_gcs import ScriptedFlight

    flight = ScriptedFlight(scenario=scenario_name, seed=1, **options)
    flight.run(45.0)  # both vehicles through the firmware's start-up, armed and in GUIDED
    runner = flight.runner
    armed_before = {v: ap.armed for v, ap in runner.autopilots.items()}
    # Where the CPU goes: the world's step (physics, controllers, tether, sensors) and the
    # autopilots' updates (MAVLink in and out, failsafes, guidance) timed apart.
    spent = {"world": 0.0, "autopilots": 0.0}

    def timed(part: str, step):
        def run(*args):
            start = time.process_time()
            step(*args)
            spent[part] += time.process_time() - start
        return run

    runner.world.step = timed("world", runner.world.step)
    for autopilot in runner.autopilots.values():
        autopilot.update = timed("autopilots", autopilot.update)
    t0, cpu0, sim0 = time.perf_counter(), time.process_time(), runner.time_s
    flight.run(sim0 + seconds)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    armed_after = {v: ap.armed for v, ap in runner.autopilots.items()}
    simulated = runner.time_s - sim0
    flight.close()
    return {"speed": simulated / wall, "cpu_speed": simulated / cpu, "armed": (armed_before, armed_after),
            "errors": sum(ap.handler_errors for ap in runner.autopilots.values()),
            "world_speed": simulated / spent["world"], "autopilots_speed": simulated / spent["autopilots"]}


def world_speed(scenario, seconds: float, **world_options) -> float:
    """Simulated seconds per CPU second of the world alone (no MAVLink; it runs alone, so its
    CPU time is its wall time on an idle machine and the fairer figure on a busy one)."""
    from sitl.world import SimWorld

    world = SimWorld(scenario, current=(0.2, 0.1, 0.0), seed=1, **world_options)
    t0 = time.process_time()
    while world.time_s < seconds:
        world.step(0.02)
        world.asv.truth(), world.asv.sensors(), world.auv.truth(), world.auv.sensors()
    return world.time_s / (time.process_time() - t0)


def run_variant(scenario, seconds: float, options: dict) -> dict:
    """One full run with ground stations; its speed, CPU speed and what the stations saw."""
    from sitl.runner import SimulatorConfig, SimulatorRunner, open_endpoints

    endpoints = open_endpoints({"asv": ["udpin:127.0.0.1:0"], "auv": ["udpin:127.0.0.1:0"]})
    base = dict(current_ned=(0.2, 0.1, 0.0), seed=1, **options)
    runner = SimulatorRunner(scenario, endpoints, SimulatorConfig(speedup=5.0, **base))
    origin = (scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m)
    ctx = mp.get_context("spawn")
    stop, counts = ctx.Event(), ctx.Queue()
    stations = [
        ctx.Process(target=ground_station, args=(v, endpoints[v][0].port, origin, stop, counts), daemon=True)
        for v in VEHICLES
    ]
    for p in stations:
        p.start()
    # Let the stations connect and get both vehicles through the firmware's start-up (at 5x).
    deadline = time.monotonic() + 60.0

    def both_armed() -> bool:
        return all(ap.armed for ap in runner.autopilots.values()) or time.monotonic() > deadline

    runner.run(both_armed)
    runner.config = SimulatorConfig(speedup=0, **base)
    armed_before = {v: ap.armed for v, ap in runner.autopilots.items()}
    t0, cpu0, sim0 = time.perf_counter(), time.process_time(), runner.time_s
    runner.run(lambda: False, duration_s=seconds)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    stop.set()
    received = dict(counts.get(timeout=10) for _ in stations)
    for p in stations:
        p.join(timeout=10)
    armed_after = {v: ap.armed for v, ap in runner.autopilots.items()}
    simulated = runner.time_s - sim0
    runner.close()
    return {"speed": simulated / wall, "cpu_speed": simulated / cpu, "received": received,
            "armed": (armed_before, armed_after), "errors": sum(ap.handler_errors for ap in runner.autopilots.values())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="bop")
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds to run each variant")
    parser.add_argument("--only", choices=tuple(VARIANTS), help="run one variant only")
    args = parser.parse_args()

    from coralguide.scenario import load_scenario
    from sitl.physics.waves import WaveParams

    scenario = load_scenario(args.scenario)
    names = [args.only] if args.only else list(VARIANTS)
    results = {name: run_variant(scenario, args.seconds, VARIANTS[name]) for name in names}
    in_process = in_process_speed(args.scenario, args.seconds, VARIANTS["all"])
    alone = world_speed(scenario, args.seconds)
    alone_waves = world_speed(scenario, args.seconds, waves=WaveParams(sea_state=3.0))
    print(f"scenario {args.scenario}: {args.seconds:.0f} s simulated per variant; wall speed (CPU-time speed of the simulator process)")
    base = results.get("baseline")
    for name, r in results.items():
        cost = ""
        if base is not None and name != "baseline":
            cost = f"  cost {100 * (base['speed'] / r['speed'] - 1):+.0f}% wall, {100 * (base['cpu_speed'] / r['cpu_speed'] - 1):+.0f}% CPU"
        print(f"  {name:16s} {r['speed']:5.0f}x ({r['cpu_speed']:4.0f}x CPU){cost}; {_armed(r)}; handler errors {r['errors']}")
    r = in_process
    print(f"  {'all, in process':16s} {r['speed']:5.0f}x ({r['cpu_speed']:4.0f}x CPU); {_armed(r)}; handler errors {r['errors']}")
    print(f"  world alone (physics, tether, sensors; CPU): {alone:.0f}x flat sea, {alone_waves:.0f}x sea state 3")
    if "all" in results:
        a = results["all"]
        print(f"  'all' over sockets: {a['speed']:.0f}x wall, {a['cpu_speed']:.0f}x CPU = {a['cpu_speed'] / alone_waves:.2f} of the world alone (sea state 3)")
    print(f"  'all' in process: {r['speed']:.0f}x wall, {r['cpu_speed']:.0f}x CPU = {r['cpu_speed'] / alone_waves:.2f} of the world alone (sea state 3); "
          f"its world's steps alone {r['world_speed']:.0f}x, its autopilots' updates alone {r['autopilots_speed']:.0f}x (CPU)")
    print(f"  target: 'all' >= {TARGET_SPEED:.0f}x real time")
    last = results[names[-1]]
    print(f"  messages received by the ground stations ({names[-1]}): {last['received']}")


def _armed(result: dict) -> str:
    before, after = result["armed"]
    return "armed throughout" if all(before.values()) and all(after.values()) else f"ARMED {result['armed']}"


if __name__ == "__main__":
    main()
