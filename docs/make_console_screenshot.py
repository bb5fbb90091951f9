"""Draw docs/console.svg: the operator's console during a real flight on the built-in simulator.

Plans the bop scenario, starts the simulator (real time, a 0.1 m/s current), opens the console in its
own process, headless at 120 x 36, as `coralguide tui` runs it, flies the plan (the gates
answered yes here, as `--yes` would) and has the console save textual's SVG screenshot
``--after-s`` wall seconds into the plan. Run from the repository root:

    python docs/make_console_screenshot.py [--out docs/console.svg] [--after-s 20]
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from coralguide.planfile import parse_plan  # noqa: E402
from coralguide.planner import PlannerOptions, plan  # noqa: E402
from coralguide.scenario import load_scenario  # noqa: E402
from mission.executor.options import ExecutorOptions  # noqa: E402
from mission.executor.preflight import PreflightOptions  # noqa: E402
from mission.flight import prepared_flight  # noqa: E402
from mission.session import SessionOptions  # noqa: E402
from mission.tui.control import LiveControl  # noqa: E402
from mission.tui.gate import OperatorGate  # noqa: E402
from mission.tui.remote import ConsoleHost, spawn_console  # noqa: E402
from sitl.child import SimulatorChild, SimulatorSpec  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="docs/console.svg")
    parser.add_argument("--after-s", type=float, default=20.0, help="wall seconds after the plan starts running")
    args = parser.parse_args()
    data = parse_plan(plan(load_scenario("bop"), PlannerOptions()).plan, "bop.plan.json")
    sim = SimulatorChild(SimulatorSpec("bop", None, {"speedup": 1.0, "current_ned": (0.1, 0.0, 0.0)}, dvl=False, max_wall_s=400))
    sim.start()
    try:
        options = ExecutorOptions(preflight=PreflightOptions(auv_registration="origin"), on_done="disarm")
        session = SessionOptions(asv=sim.endpoints.asv, auv=sim.endpoints.auv)
        with prepared_flight(data, session, options, confirm=lambda _gate, _q: True) as flight:
            running = threading.Event()
            flight.bus.subscribe("shot", on_snapshot=lambda s: running.set() if s.state.value == "running" else None,
                                 on_event=lambda e: print(e) if e.kind == "state" or e.level in ("error", "critical") else None)
            control = LiveControl(flight.executor, OperatorGate())
            proc, sock = spawn_console(title="CoralGuide console - bop on the built-in simulator", headless_s=600, size=(120, 36))
            host = ConsoleHost(sock, control, flight.bus, flight.session.adapters, data)
            try:
                time.sleep(3.0)  # the console up before the flight begins
                control.preflight()
                if not running.wait(240):
                    raise SystemExit("the plan never started running")
                time.sleep(args.after_s)
                host.screenshot(args.out)
                time.sleep(3.0)
            finally:
                control.stop()
                host.close()
                proc.terminate()
                proc.wait(10)
    finally:
        sim.stop()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
