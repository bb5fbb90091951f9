"""Run-log speed: recording rate, and the time and memory to analyse a long log.

1. Recording: ``RunRecorder.write_mavlink`` with a realistic mix of decoded frames
   (pymavlink messages, as the executor hands them over), and with raw frames only (the
   recorder decodes). Figures: calls/s and MCAP messages/s (each frame is a raw and a
   decoded message, SIM_STATE and the boat's GLOBAL_POSITION_INT add a Foxglove one),
   against the ``mcap`` package's Writer alone writing the same messages (zstd chunks)
   in the same run. Target >= 50 000 messages/s.
2. Analysis: a synthetic two-vehicle run written through the recorder (telemetry at
   ArduPilot's rates, state at 10 Hz, plans flown back to back with a replan every
   plan), of 15 minutes and of one hour (~3.3 million messages); ``coralguide analyze``
   on each in a fresh process: wall time and peak memory (flat as the log grows: the
   reader decompresses only the chunks of the analysed topics). Target <= 10 s for the
   hour. Baseline in the same run: the ``mcap`` package's reader iterating every
   message of the 15-minute log.

    python bench/log_throughput.py [--minutes 15 60] [--calls 200000] [--keep DIR]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TARGET_RECORD_MSG_S = 50_000
TARGET_ANALYSE_S = 10.0
# Telemetry per vehicle (Hz): ArduPilot's streams at a GCS's usual request, plus the executor's own sends.
RX_RATES = {"ATTITUDE": 50, "RAW_IMU": 50, "SIM_STATE": 25, "VFR_HUD": 10, "AHRS2": 10, "SERVO_OUTPUT_RAW": 10,
            "SCALED_PRESSURE": 10, "GLOBAL_POSITION_INT": 5, "LOCAL_POSITION_NED": 5, "SYS_STATUS": 2, "HEARTBEAT": 1}  # fmt: skip
TX_RATES = {"SET_POSITION_TARGET_LOCAL_NED": 10, "MANUAL_CONTROL": 10, "HEARTBEAT": 1}
STATE_HZ = 10.0
SYSID = {"auv": 1, "asv": 2}


def _templates():
    """One decoded message and its frame per type and vehicle (the bench's fixed telemetry)."""
    from pymavlink.dialects.v20 import ardupilotmega as m

    def make(kind: str, sysid: int, tx: bool):
        args = {
            "ATTITUDE": (1000, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03),
            "RAW_IMU": (1000000, 1, 2, -1000, 3, 4, 5, 100, 200, 300, 0, 20),
            "VFR_HUD": (0.3, 0.3, 90, 20, -1.5, 0.0),
            "AHRS2": (0.1, 0.2, 0.3, -1.5, 565500000, 22500000),
            "SERVO_OUTPUT_RAW": (1000000, 0, *([1500] * 8)),
            "SCALED_PRESSURE": (1000, 1013.2, 0.1, 2000, 0),
            "LOCAL_POSITION_NED": (1000, 1.0, 2.0, 3.0, 0.1, 0.2, 0.0),
            "SYS_STATUS": (0, 0, 0, 500, 16100, -1, 95, 0, 0, 0, 0, 0, 0),
            "HEARTBEAT": (12, 3, 0x81, 19, 4, 3) if not tx else (6, 8, 0, 0, 4, 3),
            "SET_POSITION_TARGET_LOCAL_NED": (1000, sysid, 1, 1, 0x0DC0, 1.0, 2.0, 3.0, 0.1, 0.0, 0.0, 0, 0, 0, 0, 0),
            "MANUAL_CONTROL": (sysid, 0, 0, 500, 0, 0),
            "GLOBAL_POSITION_INT": (1000, 565500000, 22500000, -1000, 1000, 10, 0, 0, 65535),
            "SIM_STATE": (1, 0, 0, 0, 0, 0, 0.3, 0, 0, -9.8, 0, 0, 0, 56.55, 2.25, -1.0, 0, 0, 0.1, 0.1, 0.0, 565500000, 22500000),
        }[kind]
        msg = getattr(m, f"MAVLink_{kind.lower()}_message")(*args)
        mav = m.MAVLink(None, srcSystem=255 if tx else sysid, srcComponent=190 if tx else 1)
        return bytes(msg.pack(mav)), msg

    return {(v, d, k): make(k, s, d == "tx") for v, s in SYSID.items() for d, rates in (("rx", RX_RATES), ("tx", TX_RATES)) for k in rates}


# -- 1. recording rate ------------------------------------------------------------------
def bench_recording(calls: int, folder: Path) -> None:
    from mcap.writer import CompressionType, Writer

    from logs.mavlink_codec import message_json
    from logs.recorder import RunRecorder

    templates = _templates()
    keys = [k for k in templates if k[2] != "SIM_STATE"]
    weights = np.array([RX_RATES.get(k[2], 0) if k[1] == "rx" else TX_RATES[k[2]] for k in keys], float)
    rng = np.random.default_rng(0)
    order = rng.choice(len(keys), size=calls, p=weights / weights.sum())
    t0 = time.time_ns()
    for decoded in (True, False):
        path = folder / f"record-{'decoded' if decoded else 'raw'}.mcap"
        rec = RunRecorder.open(path, {"bench": "recording"})
        start = time.perf_counter()
        for i, k in enumerate(order):
            v, d, kind = keys[k]
            raw, msg = templates[(v, d, kind)]
            rec.write_mavlink(v, d, raw, t0 + i * 1000, msg=msg if decoded else None)
        rec.close()
        elapsed = time.perf_counter() - start
        written = rec.messages_written
        label = "frames with their pymavlink message" if decoded else "raw frames (the recorder decodes)"
        print(f"recorder, {label}: {calls / elapsed:,.0f} calls/s, {written / elapsed:,.0f} MCAP messages/s "
              f"({written:,} messages, {path.stat().st_size / 1e6:.1f} MB)")  # fmt: skip
        if decoded:
            recorder_rate = written / elapsed
    # Baseline: the mcap Writer alone, the same messages already encoded.
    payloads = []
    for k in order:
        v, d, kind = keys[k]
        raw, msg = templates[(v, d, kind)]
        payloads.append((f"/mavlink/{v}/{d}", raw))
        payloads.append((f"/mavlink/{v}/{d}/{kind}", message_json(msg)))
    path = folder / "baseline.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start()
        schema = writer.register_schema("x", "jsonschema", b"{}")
        ids: dict[str, int] = {}
        start = time.perf_counter()
        for i, (topic, data) in enumerate(payloads):
            cid = ids.get(topic)
            if cid is None:
                cid = ids[topic] = writer.register_channel(topic, "json", schema)
            writer.add_message(cid, t0 + i * 500, data, t0 + i * 500)
        writer.finish()
        baseline = len(payloads) / (time.perf_counter() - start)
    print(f"baseline, mcap Writer alone (zstd, same messages pre-encoded): {baseline:,.0f} messages/s")
    print(f"recording: {recorder_rate:,.0f} MCAP messages/s = {recorder_rate / baseline:.2f} x the mcap Writer alone; "
          f"target {TARGET_RECORD_MSG_S:,} ({recorder_rate / TARGET_RECORD_MSG_S:.2f} x target)")  # fmt: skip


# -- 2. a long synthetic run ----------------------------------------------------------
def write_long_run(path: Path, minutes: float) -> dict[str, float]:
    """Plans flown back to back (a replan after each), telemetry at RX/TX_RATES, state at 10 Hz."""
    from pymavlink.dialects.v20 import ardupilotmega as m

    from coralguide.geodesy import plan_to_geodetic_exact
    from coralguide.planfile import parse_plan, to_json_safe
    from coralguide.planner import plan as make_plan
    from coralguide.scenario import load_scenario
    from logs.recorder import RunRecorder

    base = to_json_safe(make_plan(load_scenario("bop")).plan)
    data = parse_plan(base)
    duration = float(data.t_s[-1])
    origin = data.origin
    templates = _templates()
    total_s = minutes * 60.0
    t0 = 1_765_780_000 * 10**9
    rng = np.random.default_rng(1)
    # Event times per stream, merged by a heap-free sort of (time, stream) pairs.
    streams = [(v, d, k, hz) for v in SYSID for d, rates in (("rx", RX_RATES), ("tx", TX_RATES)) for k, hz in rates.items()]
    times, ids = [], []
    for s, (_, _, _, hz) in enumerate(streams):
        t = np.arange(0.0, total_s, 1.0 / hz) + (s * 0.0013) % (1.0 / hz)
        times.append(t)
        ids.append(np.full(len(t), s))
    st = np.arange(0.0, total_s, 1.0 / STATE_HZ)
    times.append(st)
    ids.append(np.full(len(st), -1))
    t_all = np.concatenate(times)
    id_all = np.concatenate(ids)
    order = np.argsort(t_all, kind="stable")
    t_all, id_all = t_all[order], id_all[order]
    packers = {v: m.MAVLink(None, srcSystem=sid, srcComponent=1) for v, sid in SYSID.items()}

    def truth(v: str, t: float) -> np.ndarray:
        tau = min(t % duration, duration)
        pos = data.position[v]
        i = min(int(tau / 0.1), len(pos) - 2)
        f = (tau - data.t_s[i]) / (data.t_s[i + 1] - data.t_s[i])
        return pos[i] + f * (pos[i + 1] - pos[i]) + (0.05 * math.sin(t), 0.03 * math.cos(t), 0.01)

    start = time.perf_counter()
    with RunRecorder.open(path, {"bench": f"{minutes:g} minutes"}) as rec:
        plan_id = -1
        for t, s in zip(t_all.tolist(), id_all.tolist()):
            log_ns = t0 + int(t * 1e9)
            k = int(t // duration)
            if k != plan_id:
                plan_id = k
                rec.write_plan(base, log_ns - 1, plan_id=plan_id)
                if k:
                    rec.write_event({"kind": "replan", "level": "info", "vehicle": None, "text": "next leg", "data": {}}, log_ns - 1)
            if s < 0:
                tau = t - k * duration
                vehicles = {v: {"estimate": {"position_ned": (truth(v, t) + rng.normal(0, 0.02, 3)).tolist(), "velocity_ned": [0.1, 0.1, 0.0], "yaw_rad": 0.3},
                                "plan": {"position_ned": truth(v, t).tolist(), "velocity_ned": [0.1, 0.1, 0.0]}} for v in SYSID}  # fmt: skip
                rec.write_state({"log_time_s": log_ns / 1e9, "vehicle_time_s": 100.0 + t, "plan_id": plan_id, "plan_time_s": tau,
                                 "plan_duration_s": duration, "state": "running", "replans": plan_id, "vehicles": vehicles,
                                 "tether": {"distance_m": 8.0, "length_m": 9.0, "ratio": 0.89, "points_ned": [[0, 0, 0.15 * i] for i in range(8)]}}, log_ns)  # fmt: skip
                continue
            v, d, kind, _ = streams[s]
            if kind == "SIM_STATE":
                n, e, dn = truth(v, t)
                lat, lon, alt = (float(x[0]) for x in plan_to_geodetic_exact([n, e, dn], origin))
                msg = m.MAVLink_sim_state_message(1, 0, 0, 0, 0, 0, 0.3, 0, 0, -9.8, 0, 0, 0, lat, lon, alt, 0, 0, 0.1, 0.1, 0.0,
                                                  int(round(lat * 1e7)), int(round(lon * 1e7)))  # fmt: skip
                rec.write_mavlink(v, d, bytes(msg.pack(packers[v])), log_ns, msg=msg)
            else:
                raw, msg = templates[(v, d, kind)]
                rec.write_mavlink(v, d, raw, log_ns, msg=msg)
        written = rec.messages_written
    return {"messages": written, "write_s": time.perf_counter() - start, "mb": path.stat().st_size / 1e6}


def _peak_rss_mb() -> float:
    """This process's peak resident memory (VmHWM: unlike ru_maxrss, not inherited across exec)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _analyse_child(path: str, queue) -> None:
    start = time.perf_counter()
    from logs.analysis import analyze
    from logs.report import format_report
    from logs.rundata import load_mcap

    summary = analyze(load_mcap(path)).summary
    format_report(summary)
    elapsed = time.perf_counter() - start
    queue.put((elapsed, _peak_rss_mb(), summary["replans"]["RFRQ"],
               summary["sources"]["truth"]["deviation"]["auv"]["samples"]))  # fmt: skip


def _iterate_child(path: str, queue) -> None:
    from mcap.reader import make_reader

    start = time.perf_counter()
    n = 0
    with open(path, "rb") as f:
        for _ in make_reader(f).iter_messages():
            n += 1
    queue.put((time.perf_counter() - start, n))


def _in_child(target, *args):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=target, args=(*args, queue))
    proc.start()
    result = queue.get(timeout=1800)
    proc.join(timeout=60)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[15.0, 60.0], help="lengths of the synthetic runs (default 15 60)")
    parser.add_argument("--calls", type=int, default=200_000, help="frames for the recording rate (default 200000)")
    parser.add_argument("--keep", help="write the logs here and keep them (default: a temporary folder)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        bench_recording(args.calls, folder)
        baseline_done = False
        for minutes in args.minutes:
            path = folder / f"run-{minutes:g}min.mcap"
            info = write_long_run(path, minutes)
            elapsed, peak_mb, replans, samples = _in_child(_analyse_child, str(path))
            target = f" = {elapsed / TARGET_ANALYSE_S:.2f} x the {TARGET_ANALYSE_S:g} s target" if minutes >= 60 else ""
            print(f"{minutes:g}-minute run: {info['messages']:,} messages, {info['mb']:.0f} MB, written in {info['write_s']:.1f} s "
                  f"({info['messages'] / info['write_s']:,.0f} messages/s with the synthesis); analysed in {elapsed:.2f} s{target}, "
                  f"peak memory {peak_mb:.0f} MB (RFRQ {replans}, {samples:,} AUV truth samples)")  # fmt: skip
            if not baseline_done:
                base_s, n = _in_child(_iterate_child, str(path))
                print(f"baseline, the mcap reader iterating all {n:,} messages of the {minutes:g}-minute run: {base_s:.2f} s "
                      f"(the analysis takes {elapsed / base_s:.2f} x that)")  # fmt: skip
                baseline_done = True


if __name__ == "__main__":
    main()
