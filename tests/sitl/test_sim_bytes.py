"""The built-in simulator sends the same bytes for the same seed and the same ground station.

A scripted ground station (``scripted_gcs``) flies both vehicles of ``bop`` with every model on
(estimation error, sea state 3, faults) for 60 simulated seconds on in-process pipes; the bytes
each vehicle writes, where its writes begin and end, and the messages they carry must match the
record in ``data/sim_bytes_bop_seed1.json``, made before the simulator was optimised for speed,
so a speed-up cannot change what a ground station sees. A difference names the vehicle and the
first simulated second whose bytes differ.

A change that means to alter the telemetry re-records it (and says so in its commit):

    PYTHONPATH=. python tests/sitl/test_sim_bytes.py --record
"""

from __future__ import annotations

import collections
import hashlib
import json
import sys
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

sys.path.insert(0, str(Path(__file__).parent))
from scripted_gcs import GUIDED, scripted_flight

RECORD = Path(__file__).parent / "data" / "sim_bytes_bop_seed1.json"
SIM_S = 60.0
TICKS_PER_S = 50  # SimulatorConfig.control_rate_hz's default


def digest(writes: list[tuple[int, bytes]]) -> dict[str, object]:
    """What a vehicle sent, in short: hashes of the whole byte stream, of its write boundaries
    and of each simulated second, and the count of each message type."""
    stream = b"".join(data for _tick, data in writes)
    boundaries = ",".join(f"{tick}:{len(data)}" for tick, data in writes).encode()
    seconds: dict[int, hashlib._Hash] = collections.defaultdict(hashlib.sha256)
    for tick, data in writes:
        seconds[max(0, tick - 1) // TICKS_PER_S].update(data)
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    messages = parser.parse_buffer(stream) or []
    counts = collections.Counter(m.get_type() for m in messages)
    last = next(m for m in reversed(messages) if m.get_type() == "HEARTBEAT")
    return {
        "bytes": len(stream),
        "sha256": hashlib.sha256(stream).hexdigest(),
        "writes_sha256": hashlib.sha256(boundaries).hexdigest(),
        "per_second_sha256": [seconds[s].hexdigest()[:16] for s in sorted(seconds)],
        "counts": dict(sorted(counts.items())),
        "last_heartbeat": {"custom_mode": last.custom_mode, "armed": bool(last.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)},
    }


def flown() -> dict[str, dict[str, object]]:
    return {vehicle: digest(writes) for vehicle, writes in scripted_flight(SIM_S).items()}


def test_same_seed_same_bytes_as_recorded() -> None:
    recorded = json.loads(RECORD.read_text())
    now = flown()
    for vehicle, want in recorded.items():
        got = now[vehicle]
        if got == want:
            continue
        first = next((s for s, (a, b) in enumerate(zip(got["per_second_sha256"], want["per_second_sha256"])) if a != b), None)
        counts = {k: (got["counts"].get(k), n) for k, n in want["counts"].items() if got["counts"].get(k) != n}
        raise AssertionError(
            f"{vehicle}: the simulator's bytes differ from {RECORD.name}: first in simulated second {first}, "
            f"{got['bytes']} bytes against {want['bytes']}, message counts (now, recorded) {counts or 'equal'}; "
            f"if the change means to alter the telemetry, re-record (see this module's docstring)"
        )
    # The script is not idle: both vehicles armed and flew guided, and every stream arrived.
    for vehicle in recorded:
        assert now[vehicle]["last_heartbeat"] == {"custom_mode": GUIDED[vehicle], "armed": True}
        assert {"HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT", "PARAM_VALUE", "HOME_POSITION",
                "POSITION_TARGET_LOCAL_NED", "AUTOPILOT_VERSION"} <= set(now[vehicle]["counts"])


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit(f"usage: {sys.argv[0]} --record   (rewrites {RECORD})")
    RECORD.parent.mkdir(exist_ok=True)
    RECORD.write_text(json.dumps(flown(), indent=1) + "\n")
    print(f"recorded {RECORD}")
