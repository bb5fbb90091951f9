"""How much faster than real time the built-in simulator runs, with everything on.

Both vehicles of a scenario, the tether, the current and full telemetry: one ground
station process per vehicle (as in real use, outside the simulator's process) asks
for every data stream at 10 Hz, sets GUIDED, arms, and keeps sending heartbeats
(1 Hz), pilot input (50 Hz) and a moving position target (10 Hz), in wall time; the
simulator runs unpaced. The vehicles must still be armed at the end (ArduSub's 3 s
pilot-input failsafe disarms it if the loop outruns the pilot input). The figure is
simulated seconds per wall second (a ratio to real time), with the world alone
(physics, tether and sensors, no MAVLink) measured in the same run for comparison.

    python bench/sim_speed.py [--scenario bop] [--seconds 120]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import multiprocessing as mp
import threading
import time

TARGET_SPEED = 50.0


def ground_station(vehicle: str, url: str, origin: tuple[float, float, float], stop: mp.Event, counts: mp.Queue) -> None:
    """A minimal GCS in its own process: configure, fly a circle, count what arrives."""
    from pymavlink import mavutil

    sysid = 1 if vehicle == "auv" else 2
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    received = 0
    # A ground station's usual rates, in wall time: heartbeat 1 Hz, pilot input 50 Hz
    # (keeps ArduSub's 3 s pilot-input failsafe quiet up to 150x), target 10 Hz.
    next_hb = next_pilot = next_target = 0.0
    t0 = time.monotonic()
    while not stop.is_set():
        msg = conn.recv_match(blocking=True, timeout=0.005)
        while msg is not None:
            received += 1
            msg = conn.recv_match(blocking=False)
        now = time.monotonic()
        if now >= next_hb:
            next_hb = now + 1.0
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if now >= next_pilot:
            next_pilot = now + 0.02
            conn.mav.manual_control_send(sysid, 0, 0, 500, 0, 0)
        if now < next_target:
            continue
        next_target = now + 0.1
        if now - t0 < 3.0:
            conn.mav.request_data_stream_send(sysid, 1, mavutil.mavlink.MAV_DATA_STREAM_ALL, 10, 1)
            if vehicle == "auv":
                conn.mav.set_gps_global_origin_send(sysid, int(origin[0] * 1e7), int(origin[1] * 1e7), int(origin[2] * 1000))
            conn.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4 if vehicle == "auv" else 15, 0, 0, 0, 0, 0)
            conn.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 2989, 0, 0, 0, 0, 0)
        phase = (now - t0) * 0.5
        depth = 4.0 if vehicle == "auv" else 0.0
        mask = 0b0000_1111_1111_1000
        conn.mav.set_position_target_local_ned_send(0, sysid, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, mask,
                                                    5.0 * math.cos(phase), 5.0 * math.sin(phase), depth, 0, 0, 0, 0, 0, 0, 0, 0)
    counts.put((vehicle, received))
    conn.close()


def world_speed(scenario, seconds: float) -> float:
    """Simulated seconds per wall second of the world alone (no MAVLink)."""
    from sitl.world import SimWorld

    world = SimWorld(scenario, current=(0.2, 0.1, 0.0), seed=1)
    t0 = time.perf_counter()
    while world.time_s < seconds:
        world.step(0.02)
        world.asv.truth(), world.asv.sensors(), world.auv.truth(), world.auv.sensors()
    return world.time_s / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="bop")
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds to run")
    args = parser.parse_args()

    from coralguide.scenario import load_scenario
    from sitl.runner import SimulatorConfig, SimulatorRunner, open_endpoints

    scenario = load_scenario(args.scenario)
    endpoints = open_endpoints({"asv": ["udpin:127.0.0.1:0"], "auv": ["udpin:127.0.0.1:0"]})
    runner = SimulatorRunner(scenario, endpoints, SimulatorConfig(speedup=0, current_ned=(0.2, 0.1, 0.0), seed=1))
    origin = (scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m)
    ctx = mp.get_context("spawn")
    stop, counts = ctx.Event(), ctx.Queue()
    stations = [
        ctx.Process(target=ground_station, args=(v, f"udpout:127.0.0.1:{endpoints[v][0].port}", origin, stop, counts), daemon=True)
        for v in ("asv", "auv")
    ]
    for p in stations:
        p.start()
    # Let the stations connect and configure the vehicles at real-time pace first.
    warmup = threading.Event()
    threading.Timer(4.0, warmup.set).start()
    runner.config = SimulatorConfig(speedup=1.0, current_ned=(0.2, 0.1, 0.0), seed=1)
    runner.run(warmup.is_set)
    runner.config = SimulatorConfig(speedup=0, current_ned=(0.2, 0.1, 0.0), seed=1)
    armed_before = {v: ap.armed for v, ap in runner.autopilots.items()}
    t0, sim0 = time.perf_counter(), runner.time_s
    runner.run(lambda: False, duration_s=args.seconds)
    wall = time.perf_counter() - t0
    stop.set()
    received = dict(counts.get(timeout=10) for _ in stations)
    for p in stations:
        p.join(timeout=10)
    armed_after = {v: ap.armed for v, ap in runner.autopilots.items()}
    tether = runner.world.tether_status()
    runner.close()
    speed = (runner.time_s - sim0) / wall
    alone = world_speed(scenario, args.seconds)
    print(f"scenario {args.scenario}: {runner.time_s - sim0:.0f} s simulated in {wall:.2f} s wall")
    print(f"  full simulator (2 vehicles, tether, current, MAVLink telemetry): {speed:.0f}x real time (target >= {TARGET_SPEED:.0f}x)")
    print(f"  world alone (physics, tether, sensors):                         {alone:.0f}x real time")
    print(f"  MAVLink share of the loop: {100 * (1 - speed / alone):.0f}%")
    print(f"  messages received by the ground stations: {received}; armed before/after {armed_before}/{armed_after}")
    print(f"  tether at the end: chord {tether.chord_m:.2f} m of {tether.length_m:.1f} m, taut {tether.taut}")


if __name__ == "__main__":
    main()
