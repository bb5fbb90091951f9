"""Setpoint period jitter of the executor at 10, 20 and 50 Hz, and its CPU share.

The built-in simulator runs in a child process at real time (speed-up 1) with both vehicles
streaming their telemetry at up to 50 Hz a message; the executor flies the bop plan and the
bench records, from the ROV link's transmit tap, when each SET_POSITION_TARGET_LOCAL_NED
left. Jitter is |period - 1/rate|. Baseline, in the same process and at the same time: a bare
thread sleeping to the same schedule (the operating system's own timer jitter). CPU share:
this process's CPU seconds (links, executor, bus) over the wall seconds of the measurement.

With ``--tui`` each rate is measured three times in the same run: without a console; with the
operator's console drawing in this process (``mission.tui``: bus feed, standby poller, redraws
at its normal rates, both views, 160 x 48, textual's headless driver: everything but the bytes
to a terminal); and with the console in its own process, as ``coralguide tui`` runs it
(``mission.tui.remote``), so the jitter figures compare like with like.

    python bench/executor_jitter.py [--seconds 12] [--rates 10 20 50] [--tui] [--repeat N]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import threading
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from coralguide.planfile import parse_plan  # noqa: E402
from coralguide.planner import PlannerOptions, plan  # noqa: E402
from coralguide.scenario import load_scenario  # noqa: E402
from mission.events import EventBus  # noqa: E402
from mission.executor.mission_executor import MissionExecutor  # noqa: E402
from mission.executor.options import ExecutorOptions  # noqa: E402
from mission.executor.preflight import PreflightOptions  # noqa: E402
from mission.session import SessionOptions, VehicleSession  # noqa: E402
from sitl.child import SimulatorChild, SimulatorSpec  # noqa: E402

FULL_RATE_HZ = 50.0
FAST = (mavlink2.MAVLINK_MSG_ID_ATTITUDE, mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mavlink2.MAVLINK_MSG_ID_SIM_STATE, mavlink2.MAVLINK_MSG_ID_VFR_HUD, mavlink2.MAVLINK_MSG_ID_SCALED_IMU2,
        mavlink2.MAVLINK_MSG_ID_RAW_IMU, mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE)


def _baseline(rate_hz: float, stop: threading.Event, out: list[float]) -> None:
    period = 1.0 / rate_hz
    next_t = time.perf_counter()
    while not stop.is_set():
        next_t += period
        time.sleep(max(0.0, next_t - time.perf_counter()))
        out.append(time.perf_counter())


def _console_open_for(seconds: float, bus, session, executor, data) -> int:
    """The operator's console on this flight for ``seconds`` (wall); how many view redraws it made."""
    from mission.tui.app import ConsoleApp
    from mission.tui.control import LiveControl
    from mission.tui.feeds import LiveFeed, StandbyFeed
    from mission.tui.gate import OperatorGate
    from mission.tui.model import ConsoleModel
    from mission.tui.run import responsive_threads
    from mission.tui.widgets import PlanView

    model = ConsoleModel(data)
    app = ConsoleApp(model, LiveControl(executor, OperatorGate()))
    LiveFeed(bus, model, nudge=app.nudge)
    standby = StandbyFeed(session.adapters, model).start()
    draws = 0
    render = PlanView.render

    def counted(self):
        nonlocal draws
        draws += 1
        return render(self)

    async def run() -> None:
        async with app.run_test(size=(160, 48)) as pilot:
            await pilot.pause(seconds)
    PlanView.render = counted
    try:
        with responsive_threads():  # as `coralguide tui` runs it
            asyncio.run(run())
    finally:
        PlanView.render = render
        standby.stop()
    return draws


def _console_process_for(seconds: float, bus, session, executor, data) -> int:
    """The console in its own process (headless, 160 x 48) on this flight for ``seconds``."""
    from mission.tui.control import LiveControl
    from mission.tui.gate import OperatorGate
    from mission.tui.remote import ConsoleHost, spawn_console

    proc, sock = spawn_console(headless_s=seconds, size=(160, 48))
    host = ConsoleHost(sock, LiveControl(executor, OperatorGate()), bus, session.adapters, data)
    try:
        proc.wait(seconds + 60)
    finally:
        host.close()
        if proc.poll() is None:
            proc.kill()
    return -1


def measure(rate_hz: float, seconds: float, data, *, tui: str = "") -> dict[str, float]:
    config = {"speedup": 1.0}
    sim = SimulatorChild(SimulatorSpec("bop", None, config, dvl=False, max_wall_s=seconds + 120))
    sim.start()
    sends: list[float] = []
    baseline: list[float] = []
    try:
        options = ExecutorOptions(rate_hz=rate_hz, preflight=PreflightOptions(auv_registration="origin"), on_done="disarm")
        with VehicleSession(SessionOptions(asv=sim.endpoints.asv, auv=sim.endpoints.auv), data.origin) as session:
            for adapter in session.adapters.values():
                for msg_id in FAST:
                    adapter.streams.set_rate(msg_id, FULL_RATE_HZ)
            bus = EventBus()
            running = threading.Event()
            bus.subscribe("bench", on_snapshot=lambda s: running.set() if s.state.value == "running" else None)
            executor = MissionExecutor(session.adapters, data, options=options, bus=bus, confirm=lambda gate, q: True)

            def tap(direction, raw, msg, _ns):
                if direction == "tx" and running.is_set() and msg is not None and msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                    sends.append(time.perf_counter())

            session.adapters["auv"].link.add_tap(tap)
            worker = threading.Thread(target=executor.run, daemon=True)
            worker.start()
            if not running.wait(120):
                raise RuntimeError("the mission never started running")
            stop = threading.Event()
            base_thread = threading.Thread(target=_baseline, args=(rate_hz, stop, baseline), daemon=True)
            rx0 = sum(a.link.stats_snapshot().packets_received for a in session.adapters.values())
            cpu0, wall0 = time.process_time(), time.perf_counter()
            base_thread.start()
            if tui == "in-process":
                draws = _console_open_for(seconds, bus, session, executor, data)
            elif tui == "process":
                draws = _console_process_for(seconds, bus, session, executor, data)
            else:
                draws = 0
                time.sleep(seconds)
            stop.set()
            cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
            rx = sum(a.link.stats_snapshot().packets_received for a in session.adapters.values()) - rx0
            executor.stop()
            worker.join(30)
            bus.close()
    finally:
        sim.stop()
    period = 1.0 / rate_hz
    window = np.array([t for t in sends if wall0 <= t <= wall0 + wall])
    jitter = np.abs(np.diff(window) - period) * 1000.0
    base = np.abs(np.diff(np.array(baseline)) - period) * 1000.0
    return {"n": len(jitter), "p50": float(np.percentile(jitter, 50)), "p99": float(np.percentile(jitter, 99)),
            "base_p50": float(np.percentile(base, 50)), "base_p99": float(np.percentile(base, 99)),
            "cpu_share": cpu / wall, "rx_per_s": rx / wall, "view_draws_per_s": max(draws, 0) / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[10.0, 20.0, 50.0])
    parser.add_argument("--repeat", type=int, default=1, help="measure every configuration this many times, interleaved (a loaded machine)")
    parser.add_argument("--tui", action="store_true", help="measure each rate again with the operator's console open (here, then in its own process)")
    args = parser.parse_args()
    data = parse_plan(plan(load_scenario("bop"), PlannerOptions()).plan, "bop")
    print("rate   console      setpoints   jitter p50 / p99 ms   bare sleep loop p50 / p99 ms   process CPU   telemetry in   view draws")
    for rate in args.rates:
        for tui in (("", "in-process", "process") if args.tui else ("",)) * max(1, args.repeat):
            r = measure(rate, args.seconds, data, tui=tui)
            draws = f"{r['view_draws_per_s']:4.1f}/s" if tui == "in-process" else ("(other process)" if tui else "-")
            print(f"{rate:4.0f} Hz  {tui or '-':11s}  {r['n']:6d}      {r['p50']:6.2f} / {r['p99']:6.2f}        "
                  f"{r['base_p50']:6.2f} / {r['base_p99']:6.2f}               {100 * r['cpu_share']:5.1f} %    {r['rx_per_s']:6.0f} msg/s"
                  f"   {draws}")


if __name__ == "__main__":
    main()
