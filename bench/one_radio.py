"""One radio for the pair against two separate links, both at 57 600 baud, on the built-in simulator.

Flies the same plan (default: open, the boat first, 5x) twice per run: over two links each capped
at 57 600 baud (``--link rate=57600`` per vehicle, ``--link-rate 57600``: each vehicle's telemetry
fitted into its own link) and over one radio of 57 600 baud carrying both (``sitl --radio``, ``run
--link``: both vehicles' telemetry fitted into the one radio). Prints per vehicle, by the
simulator's truth: the mean |deviation| per axis, the worst arrival skew, the setpoint rate on the
vehicle's clock, the telemetry each vehicle got (bytes per vehicle second and its share of the
radio), the fitted factor and the radio's overflow.

    python bench/one_radio.py [--scenario open] [--runs 1] [--speedup 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [ROOT]

import numpy as np  # noqa: E402

from tests.support.campaign import STALL_TOLERANT, vehicle_times_s  # noqa: E402
from tests.support.flight_harness import fly_scenario, planned  # noqa: E402

from coralguide.vehicles import VEHICLES  # noqa: E402


def _figures(flight, log: Path) -> dict:
    running = [s for s in flight.snapshots if s.state.value == "running"]
    t0, t1 = running[0].vehicle_time_s, running[-1].vehicle_time_s
    stamped = [s.vehicle_time_s for s in flight.snapshots if s.vehicle_time_s is not None]
    span_s = stamped[-1] - stamped[0]
    out = {"completed": flight.result.completed,
           "skew_s": max((abs(w["skew_s"]) for w in flight.truth["arrivals"]["waypoints"] if "skew_s" in w), default=0.0)}
    rx = {v: flight.executor.adapters[v].link.stats.bytes_received / span_s for v in VEHICLES}
    for v in VEHICLES:
        stamps = np.array(vehicle_times_s(log, v, "tx", "SET_POSITION_TARGET_LOCAL_NED"))
        inside = stamps[(stamps >= t0 + 2) & (stamps <= t1 - 1)]
        out[v] = {"mean_abs_mm": flight.truth["deviation"][v]["mean_abs_mm"], "setpoints_hz": len(inside) / (t1 - 3 - t0),
                  "telemetry_B_s": rx[v], "share": rx[v] / sum(rx.values())}
    fits = [e.text for e in flight.events if e.kind == "link" and "telemetry at" in e.text]
    out["fits"] = {}
    for text in fits:  # the last factor of each fitter ("asv: ...", "auv: ...", "radio: ...")
        out["fits"][text.split(":")[0]] = float(text.split("telemetry at ")[1].split("x")[0])
    links = flight.sim_summary.get("links", {})
    out["overflow"] = {k: f"{d['down']['overflowed']}/{d['down']['packets']}" for k, d in links.items()}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="open")
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--speedup", type=float, default=5.0)
    args = parser.parse_args()
    data = planned(args.scenario, "asv")
    for run in range(args.runs):
        for mode in ("two links", "one radio"):
            with tempfile.TemporaryDirectory() as scratch:
                log = Path(scratch) / "run.mcap"
                flight = fly_scenario(args.scenario, data=data, speedup=args.speedup, links=("rate=57600",),
                                      session={"link_rate_baud": 57600}, log_path=log, options=STALL_TOLERANT,
                                      stop_on_hold=True, radio=mode == "one radio", timeout_s=300)
                f = _figures(flight, log)
            print(f"run {run} {mode:9s}: completed {f['completed']}, worst skew {f['skew_s']:.2f} s, fitted {f['fits']}, "
                  f"overflow {f['overflow']}")
            for v in VEHICLES:
                g = f[v]
                print(f"    {v}: mean |dev| N/E/D {g['mean_abs_mm']} mm, setpoints {g['setpoints_hz']:.2f}/s, "
                      f"telemetry {g['telemetry_B_s']:.0f} B/s ({100 * g['share']:.0f} % of what reached us)")


if __name__ == "__main__":
    main()
