"""How fast one link (and two at once) turns telemetry into VehicleState snapshots.

Baseline, measured in the same run: pymavlink's own parser on the same bytes, in this
process (``MAVLink.parse_buffer``). Then a feeder process streams those bytes over loopback
TCP as fast as the socket takes them to ``MavlinkLink`` + ``TelemetryDecoder`` (the adapter's
path: parse, sequence accounting, subscriptions, decoding); the figure is messages decoded
per second and its ratio to the bare parser. Latency: a second feeder sends SYSTEM_TIME
stamped with its wall clock at 200 Hz among 2 kHz of other telemetry; the time from that
stamp to the snapshot showing it is the receive-to-snapshot latency (p50, p99).

    python bench/link_ingest.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import socket
import sys
import threading
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from hardware.link import MavlinkLink  # noqa: E402
from hardware.telemetry import TelemetryDecoder  # noqa: E402


def telemetry_frames(count: int) -> list[bytes]:
    """A realistic mix of one vehicle's telemetry, packed as MAVLink2 frames."""
    mav = mavlink2.MAVLink(None, 1, 1)
    out = []
    for i in range(count):
        t = i * 10
        kind = i % 8
        if kind == 0:
            msg = mavlink2.MAVLink_heartbeat_message(12, 3, 217, 4, 4, 3)
        elif kind in (1, 5):
            msg = mavlink2.MAVLink_attitude_message(t, 0.01, -0.02, 1.0, 0.0, 0.0, 0.1)
        elif kind in (2, 6):
            msg = mavlink2.MAVLink_local_position_ned_message(t, 1.0, 2.0, 7.5, 0.1, 0.0, 0.0)
        elif kind == 3:
            msg = mavlink2.MAVLink_global_position_int_message(t, 565500000, 22500000, -7500, -7500, 10, 0, 0, 4500)
        elif kind == 4:
            msg = mavlink2.MAVLink_vfr_hud_message(0.0, 0.1, 45, 50, -7.5, 0.0)
        else:
            msg = mavlink2.MAVLink_sys_status_message(0, 0, 0, 200, 16000, 500, 90, 0, 0, 0, 0, 0, 0)
        out.append(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return out


def baseline_rate(frames: list[bytes], count: int, repeats: int = 3) -> float:
    stream = b"".join(frames)
    best = 0.0
    for _ in range(repeats):
        parser = mavlink2.MAVLink(None, 0, 0)
        parser.robust_parsing = True
        started = time.perf_counter()
        n = 0
        for i in range(0, len(stream), 4096):
            n += len(parser.parse_buffer(stream[i:i + 4096]) or [])
        best = max(best, n / (time.perf_counter() - started))
    assert n == count
    return best


def _feeder(port_pipe, frames: list[bytes], seconds: float, stamped: bool) -> None:
    stream = b"".join(frames)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port_pipe.send(server.getsockname()[1])
    conn, _ = server.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    deadline = time.monotonic() + seconds
    mav = mavlink2.MAVLink(None, 1, 1)
    try:
        if not stamped:
            while time.monotonic() < deadline:
                conn.sendall(stream)
            return
        index = 0
        next_send = time.monotonic()
        while time.monotonic() < deadline:
            part = b"".join(frames[index:index + 10])  # 10 frames (2 kHz) between stamps (200 Hz)
            index = (index + 10) % (len(frames) - 10)
            stamp = mavlink2.MAVLink_system_time_message(int(time.time() * 1e6), index * 10).pack(mav)
            mav.seq = (mav.seq + 1) % 256
            conn.sendall(part + stamp)
            next_send += 0.005
            time.sleep(max(0.0, next_send - time.monotonic()))
    except OSError:
        pass
    finally:
        conn.close()
        server.close()


def _start_feeder(stream: list[bytes], seconds: float, stamped: bool) -> tuple[mp.Process, int]:
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_feeder, args=(child, stream, seconds, stamped), daemon=True)
    proc.start()
    return proc, parent.recv()


def ingest_rate(links: int, stream: list[bytes], seconds: float) -> float:
    feeders = [_start_feeder(stream, seconds + 2.0, False) for _ in range(links)]
    counted = [0] * links
    opened = []
    for i, (_, port) in enumerate(feeders):
        link = MavlinkLink(f"tcp:127.0.0.1:{port}", name=f"bench{i}")
        decoder = TelemetryDecoder(link, mode_names={4: "GUIDED"}, position_source="local")
        decoder.on_update(lambda _t, i=i: counted.__setitem__(i, counted[i] + 1))
        opened.append(link.start())
    time.sleep(1.0)  # connect and warm up
    start_counts, started = sum(counted), time.perf_counter()
    time.sleep(seconds)
    rate = (sum(counted) - start_counts) / (time.perf_counter() - started)
    for link in opened:
        link.close()
    for proc, _ in feeders:
        proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()
    return rate


def latency(stream: list[bytes], seconds: float) -> np.ndarray:
    proc, port = _start_feeder(stream, seconds + 1.5, True)
    link = MavlinkLink(f"tcp:127.0.0.1:{port}", name="latency")
    decoder = TelemetryDecoder(link, mode_names={4: "GUIDED"})
    samples: list[float] = []
    lock = threading.Lock()

    def on_update(kind: str) -> None:
        if kind == "SYSTEM_TIME":
            stamp = decoder.snapshot().unix_time_us
            if stamp:
                with lock:
                    samples.append(time.time() - stamp / 1e6)

    decoder.on_update(on_update)
    link.start()
    time.sleep(seconds + 1.0)
    link.close()
    proc.join(timeout=5)
    return np.array(samples[50:]) * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    count = 20_000
    stream = telemetry_frames(count)
    base = baseline_rate(stream, count)
    print(f"pymavlink parse_buffer alone: {base / 1000:.0f} k msg/s (baseline, this process)")
    for links in (1, 2):
        rate = ingest_rate(links, stream, args.seconds)
        print(f"{links} link{'s' if links > 1 else ''} (MavlinkLink + TelemetryDecoder over loopback TCP): "
              f"{rate / 1000:.0f} k msg/s decoded in all = {rate / base:.2f} x the bare parser")
    lat = latency(stream, args.seconds)
    print(f"receive-to-snapshot latency over loopback TCP, {len(lat)} samples at 2 kHz of telemetry: "
          f"p50 {np.percentile(lat, 50):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms")


if __name__ == "__main__":
    main()
